"""The follower's inertial regressor: tau = Y(theta, theta_dot, theta_ddot) pi, derived from the same
Lagrangian as D, C, G (eq. 5) but written in the parameters it is linear in.

The follower turns about the fixed pivot, so with its frame at the pivot (after both rotations; the
triangle's centroid at (0, 0, l_2)) the Lagrangian is

    L = 1/2 w_b^T J_O w_b + g^T R h,    w_b = R^T J_omega theta_dot,

linear in pi = (m, h, J_O): the mass m, the first moments h = m c (c = (0, 0, l_2) + rho, the centre
of mass) and the six entries of the inertia about the pivot J_O = I_c + m (|c|^2 E - c c^T).
m does not enter (a fixed pivot): its column of Y is zero. The base parameters, the identifiable
combinations, were found by a QR decomposition with column pivoting of Y stacked at random states
(``base_parameter_rank``): rank 9 under any non-zero gravity, and no combination of columns is
needed, so pi_b = (h_1, h_2, h_3, J_xx, J_yy, J_zz, J_xy, J_xz, J_yz): the first moments and the
pivot inertia, each a physical quantity on its own. With zero gravity h drops out (rank 6).

Cross-check (tests/test_regressor.py): Y pi_b equals D theta_ddot + C theta_dot + G of the model,
which is derived differently (m J_v^T J_v + J_omega^T R I_c R^T J_omega about the centre of mass).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from . import symbols as S
from .dynamics import follower_kinematics

if TYPE_CHECKING:
    from ..params import Params

h = sp.Matrix(sp.symbols("h_1 h_2 h_3", real=True))
J_xx, J_yy, J_zz, J_xy, J_xz, J_yz = sp.symbols("J_xx J_yy J_zz J_xy J_xz J_yz", real=True)
BASE_SYMBOLS = (*h, J_xx, J_yy, J_zz, J_xy, J_xz, J_yz)
BASE_NAMES = ("h_1", "h_2", "h_3", "J_xx", "J_yy", "J_zz", "J_xy", "J_xz", "J_yz")
BASE_UNITS = ("kg m",) * 3 + ("kg m^2",) * 6


def pivot_inertia_matrix() -> sp.Matrix:
    return sp.Matrix([[J_xx, J_xy, J_xz], [J_xy, J_yy, J_yz], [J_xz, J_yz, J_zz]])


@lru_cache(maxsize=1)
def inverse_dynamics_in_base_parameters() -> sp.Matrix:
    """tau (2x1) from the Lagrangian in pi_b, by Euler-Lagrange: d/dt dL/d theta_dot - dL/d theta."""
    fk = follower_kinematics(S.theta)
    R = fk.rotation
    w_b = R.T * fk.J_omega * S.theta_dot
    L = sp.Rational(1, 2) * (w_b.T * pivot_inertia_matrix() * w_b)[0, 0] + (S.gravity.T * R * h)[0, 0]
    tau = []
    for i in range(2):
        dL = sp.diff(L, S.theta_dot[i])
        ddt = sum(
            sp.diff(dL, S.theta[j]) * S.theta_dot[j] + sp.diff(dL, S.theta_dot[j]) * S.u[j] for j in range(2)
        )
        tau.append(sp.expand(ddt - sp.diff(L, S.theta[i])))
    return sp.Matrix(tau)


@lru_cache(maxsize=1)
def regressor() -> sp.Matrix:
    """Y_b (2x9): tau = Y_b(theta, theta_dot, u = theta_ddot) pi_b; gravity symbolic."""
    tau = inverse_dynamics_in_base_parameters()
    return sp.Matrix(2, len(BASE_SYMBOLS), lambda i, k: sp.diff(tau[i], BASE_SYMBOLS[k]))


def adapt_signals() -> tuple[int, ...]:
    """The entries of Y_b (2 x 9, column-major: i + 2 k) that are not 0 in the derivation: the only ones the
    adaptation's low-pass has to follow (an entry that is 0 stays 0 in it, from its start at 0)."""
    Y = regressor()
    return tuple(i + 2 * k for k in range(Y.cols) for i in range(Y.rows) if Y[i, k] != 0)


def base_parameters(mass: float, com_follower: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """pi_b of a follower: mass (kg), centre of mass in the follower frame at the pivot (m), inertia about
    the centre of mass in follower axes (kg m^2)."""
    c = np.asarray(com_follower, float)
    J = np.asarray(inertia_com, float) + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([*(mass * c), J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]])


def base_parameters_of(p: Params) -> np.ndarray:
    """pi_b of a parameter file's follower (c = (0, 0, l_2) + rho)."""
    f = p.follower
    return base_parameters(f.mass, np.array([0.0, 0.0, p.geometry.l2]) + np.array(f.com), np.array(f.inertia))


def payload_base_parameters(p: Params, mass: float, com_z: float | None = None) -> np.ndarray:
    """pi_b of the parameter file's follower carrying another total mass (kg; its inertia scaled alike, a
    payload of the same shape) and, when given, another centre-of-mass height com_z (m, rho_z): an [envelope]
    corner."""
    f = p.follower
    scale = mass / f.mass
    rho_z = f.com[2] if com_z is None else com_z
    return base_parameters(
        mass, np.array([f.com[0], f.com[1], p.geometry.l2 + rho_z]), scale * np.array(f.inertia)
    )


def prior_scale(p: Params) -> tuple[float, float]:
    """The adaptation's prior standard deviations (sigma_h kg m, sigma_J kg m^2), from the joint: the largest
    payload it is declared to carry (the follower's mass, or [envelope]'s largest) placed at the follower's
    reach L, the farthest of its anchor points (sqrt(l_2^2 + r^2) from the pivot) and its centres of mass (the
    file's, and [envelope]'s com_z): sigma_h = m L, sigma_J = m L^2 plus the largest principal inertia about
    the pivot of the file's follower and of [envelope]'s corners. So a joint's prior scales with its own
    payload: constants sized for one joint let the estimate of a joint ten times lighter wander across every
    payload it could hold (docs/identification.md)."""
    f, g, env = p.follower, p.geometry, p.envelope
    mass = max(env.mass) if env is not None else f.mass
    heights = [f.com[2], *(env.com_z if env is not None else ())]
    reach = max(math.hypot(g.l2, g.r), *(math.hypot(f.com[0], f.com[1], g.l2 + z) for z in heights))
    pis = [base_parameters_of(p)]
    if env is not None:
        pis += [payload_base_parameters(p, m, c) for m in env.mass for c in env.com_z]
    inertia = max(float(np.max(np.linalg.eigvalsh(_pivot_inertia(pi)))) for pi in pis)
    return mass * reach, mass * reach**2 + inertia


def _pivot_inertia(pi_b: np.ndarray) -> np.ndarray:
    J = pi_b[3:]
    return np.array([[J[0], J[3], J[4]], [J[3], J[1], J[5]], [J[4], J[5], J[2]]])


def prior_sigma(p: Params) -> np.ndarray:
    """The adaptation's prior standard deviation of each component of pi_b (prior_scale)."""
    sigma_h, sigma_j = prior_scale(p)
    return np.array([sigma_h] * 3 + [sigma_j] * 6)


def envelope_bounds(p: Params, sigma: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The adaptation's projection box with an [envelope] (None without): per component of pi_b, the least and
    the largest over the envelope's corners (mass x com_z) and its design point, widened by margin x sigma
    (the prior standard deviations), so that the estimate C2 uses is always a payload the user declared."""
    env = p.envelope
    if env is None:
        return None
    pis = np.array(
        [payload_base_parameters(p, m, c) for m in env.mass for c in env.com_z]
        + [payload_base_parameters(p, env.design_mass, env.design_com_z)]
    )
    return pis.min(axis=0) - margin * sigma, pis.max(axis=0) + margin * sigma


def used_bounds(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """Where the adaptation's used estimate can be (the bundle clamps it there, a no-op: a bound on its state
    for make prove): it starts at the file's pi_b and moves towards targets in the projection box (the file's
    pi_b +- ADAPT_RANGE sigma, or the [envelope]'s), inertias at least ADAPT_J_MIN; the hull, widened by
    sigma."""
    from .. import constants as K

    pi_file = base_parameters_of(p.controller_view()).astype(float)
    sigma = prior_sigma(p)
    box = envelope_bounds(p, sigma, K.ADAPT_ENVELOPE_MARGIN)
    if box is None:
        box = (pi_file - K.ADAPT_RANGE * sigma, pi_file + K.ADAPT_RANGE * sigma)
    lo, hi = np.minimum(box[0], pi_file), np.maximum(box[1], pi_file)
    hi[3:6] = np.maximum(hi[3:6], K.ADAPT_J_MIN)
    return lo - sigma, hi + sigma


def follower_from_base(pi_b: np.ndarray, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """(centre of mass in the follower frame, inertia about it) that reproduce pi_b with ``mass``."""
    pi_b = np.asarray(pi_b, float)
    c = pi_b[:3] / mass
    return c, _pivot_inertia(pi_b) - mass * (c @ c * np.eye(3) - np.outer(c, c))


def base_parameter_rank(gravity: Sequence[float], samples: int = 60, seed: int = 0) -> tuple[int, list[str]]:
    """Rank of Y stacked at random states for a gravity vector (QR with column pivoting), and the
    parameters in pivot order: how the base set was found and when it shrinks."""
    import scipy.linalg

    f = sp.lambdify([*S.theta, *S.theta_dot, *S.u, *S.gravity], regressor(), "numpy")
    rng = np.random.default_rng(seed)
    W = np.vstack([np.array(f(*rng.uniform(-1, 1, 6), *gravity), float) for _ in range(samples)])
    _, r, piv = scipy.linalg.qr(W, pivoting=True)
    d = np.abs(np.diag(r))
    return int(np.sum(d > 1e-10 * d[0])), [BASE_NAMES[k] for k in piv]
