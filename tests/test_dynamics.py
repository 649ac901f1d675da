"""D, C, G against an independent derivation with sympy.physics.mechanics
(LagrangesMethod on a rigid body), plus structural properties."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from sympy.physics import mechanics as me

from derive import model
from derive.model import symbols as S


@pytest.fixture(scope="module")
def mechanics_model():
    """M(q) q'' = forcing(q, q') from sympy.physics.mechanics, in the model's symbols."""
    q1, q2 = me.dynamicsymbols("q1 q2")
    N = me.ReferenceFrame("N")
    A = N.orientnew("A", "Axis", (q1, N.y))  # roll about the base y axis
    B = A.orientnew("B", "Axis", (q2, A.x))  # pitch about the rotated x axis
    origin = me.Point("origin")
    origin.set_vel(N, 0)
    rho1, rho2, rho3 = S.rho
    P = origin.locatenew("P", rho1 * B.x + rho2 * B.y + (S.l2 + rho3) * B.z)
    P.v2pt_theory(origin, N, B)
    inertia_matrix = S.inertia
    dyadic = me.inertia(
        B,
        inertia_matrix[0, 0],
        inertia_matrix[1, 1],
        inertia_matrix[2, 2],
        inertia_matrix[0, 1],
        inertia_matrix[1, 2],
        inertia_matrix[0, 2],
    )
    body = me.RigidBody("follower", P, B, S.m, (dyadic, P))
    gvec = S.gravity[0] * N.x + S.gravity[1] * N.y + S.gravity[2] * N.z
    body.potential_energy = -S.m * gvec.dot(P.pos_from(origin))
    lm = me.LagrangesMethod(me.Lagrangian(N, body), [q1, q2])
    lm.form_lagranges_equations()
    qd = [sp.diff(q1), sp.diff(q2)]
    rep = {qd[0]: S.theta_dot[0], qd[1]: S.theta_dot[1]}
    rep2 = {q1: S.theta[0], q2: S.theta[1]}
    MM = lm.mass_matrix.subs(rep).subs(rep2)
    forcing = lm.forcing.subs(rep).subs(rep2)
    return MM, forcing


def _random_params(rng):
    vals = {S.l2: rng.uniform(0, 0.03), S.m: rng.uniform(0.05, 0.4), S.g: 9.81}
    vals.update({S.rho[i]: rng.uniform(-0.01, 0.05) for i in range(3)})
    A = rng.normal(size=(3, 3)) * 1e-3
    inertia_matrix = A @ A.T + np.eye(3) * 1e-5
    for i in range(3):
        for j in range(i, 3):
            vals[S.inertia[i, j]] = inertia_matrix[i, j]
    vals.update({S.gravity[i]: rng.normal() * 5 for i in range(3)})
    return vals


def test_mass_coriolis_gravity_match_lagranges_method(mechanics_model, rng):
    MM, forcing = mechanics_model
    M = model.build()
    for _ in range(8):
        vals = _random_params(rng)
        vals.update({S.theta[i]: rng.uniform(-1, 1) for i in range(2)})
        vals.update({S.theta_dot[i]: rng.uniform(-3, 3) for i in range(2)})
        D = np.array(M.mass.evalf(subs=vals), float)
        CG = np.array((M.coriolis * S.theta_dot + M.gravity).evalf(subs=vals), float).ravel()
        MM_n = np.array(MM.evalf(subs=vals), float)
        F_n = np.array(forcing.evalf(subs=vals), float).ravel()
        assert np.allclose(D, MM_n, rtol=1e-12, atol=1e-15)
        # Lagrange: M q'' = forcing, with forcing = -(C q' + G).
        assert np.allclose(CG, -F_n, rtol=1e-10, atol=1e-14)
        G = np.array(M.gravity.evalf(subs={**vals, S.theta_dot[0]: 0, S.theta_dot[1]: 0}), float).ravel()
        F0 = np.array(forcing.evalf(subs={**vals, S.theta_dot[0]: 0, S.theta_dot[1]: 0}), float).ravel()
        assert np.allclose(G, -F0, rtol=1e-10, atol=1e-14)


def test_mass_matrix_symmetric_positive_definite_and_skew_property(rng):
    """D = D^T > 0, and D_dot - 2C is skew-symmetric (the Christoffel choice of C)."""
    M = model.build()
    D_dot = sp.Matrix(
        2, 2, lambda i, j: sum(sp.diff(M.mass[i, j], S.theta[k]) * S.theta_dot[k] for k in range(2))
    )
    N = D_dot - 2 * M.coriolis
    for _ in range(10):
        vals = _random_params(rng)
        vals.update({S.theta[i]: rng.uniform(-1.5, 1.5) for i in range(2)})
        vals.update({S.theta_dot[i]: rng.uniform(-3, 3) for i in range(2)})
        D = np.array(M.mass.evalf(subs=vals), float)
        assert np.allclose(D, D.T) and np.all(np.linalg.eigvalsh(D) > 0)
        Nn = np.array(N.evalf(subs=vals), float)
        assert np.allclose(Nn, -Nn.T, atol=1e-14)
