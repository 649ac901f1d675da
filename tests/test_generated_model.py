"""Generated C and Python model functions against the SymPy expressions and the
printed equations where the errata say they agree, at random points, across three
geometries and the Table IV mass configurations (double: <= 1e-12 relative)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from derive import model
from derive.errata import _printed_lambda_squares
from derive.model import allocation
from derive.model import symbols as S
from validate.loop import clib

CASES = ["paper", "offset", "general", "mass_none", "mass_plus100", "mass_plus200", "mass_plus300"]
RTOL = 1e-12


def _lambdified(p):
    M = model.build()
    vals = S.values(p)
    args = [*S.theta, *S.theta_dot, *S.u, *S.tau, S.theta_s]
    exprs = {
        "triad_lambda": M.string_lengths,
        "triad_jacobian": M.jacobian,
        "triad_mass": M.mass,
        "triad_coriolis": M.coriolis,
        "triad_gravity": M.gravity,
        "triad_inverse_dynamics": M.inverse_dynamics,
        "triad_force_matrix": M.force_matrix,
        "tsa_string_length": sp.Matrix([M.string_length]),
        "tsa_transmission": sp.Matrix([M.transmission]),
    }
    return {k: sp.lambdify(args, e.xreplace(vals), "numpy") for k, e in exprs.items()}, args


def _close(a, b, rtol=RTOL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(np.max(np.abs(b)), 1e-300)
    return np.max(np.abs(a - b)) <= rtol * scale + 1e-300


@pytest.mark.parametrize("case", CASES)
def test_c_and_python_match_sympy(case, model_cases, rng):
    p, out = model_cases[case]
    ref, _ = _lambdified(p)
    c = clib.load_model(out / "c")
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"gen_{case}", out / "python" / "__init__.py")
    py = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(py)
    for _ in range(40):
        th = rng.uniform(-0.6, 0.6, 2)
        thd = rng.uniform(-3, 3, 2)
        u = rng.uniform(-50, 50, 2)
        tau = rng.uniform(-0.05, 0.05, 2)
        ts = rng.uniform(1.0, 0.9 * p.limits.motor_angle_max)
        point = [*th, *thd, *u, *tau, ts]
        calls = {
            "triad_lambda": (th,),
            "triad_jacobian": (th,),
            "triad_mass": (th,),
            "triad_coriolis": (th, thd),
            "triad_gravity": (th,),
            "triad_inverse_dynamics": (th, thd, u),
            "triad_force_matrix": (th, tau),
            "tsa_string_length": (ts,),
            "tsa_transmission": (ts,),
        }
        for name, inputs in calls.items():
            expected = np.array(ref[name](*point), dtype=float)
            got_c = c[name](*inputs)[0]
            got_py = np.array(
                py.load(name)(*inputs)[0] if py.load(name).n_out() > 1 else py.load(name)(*inputs)
            )
            assert got_c.shape == expected.shape, name
            # F near a singular column: its entries are numerator / det, and two algebraically equal forms
            # (SymPy's expression order follows the hash seed) round apart by about their size over f_min
            # times the unit roundoff; the tolerance follows that conditioning
            rtol = (
                RTOL * max(1.0, np.max(np.abs(expected)) / p.string.f_min)
                if name == "triad_force_matrix"
                else RTOL
            )
            assert _close(got_c, expected, rtol), (case, name, got_c, expected)
            assert _close(got_py.reshape(expected.shape, order="F"), expected, rtol), (case, name)


@pytest.mark.parametrize("case", ["paper", "offset", "general"])
def test_lambda_matches_printed_lambda_1(case, model_cases, rng):
    """Errata: eq. 4's printed lambda_1 agrees; compare the generated C with it numerically."""
    p, out = model_cases[case]
    c = clib.load_model(out / "c")
    printed = sp.lambdify(list(S.theta), sp.sqrt(_printed_lambda_squares()[0]).xreplace(S.values(p)))
    for _ in range(50):
        th = rng.uniform(-1.2, 1.2, 2)
        assert _close(c["triad_lambda"](th)[0][0, 0], printed(*th))


def test_lambda_at_rest_and_symmetry(model_cases, rng):
    p, out = model_cases["offset"]
    c = clib.load_model(out / "c")
    lam0 = c["triad_lambda"]([0.0, 0.0])[0].ravel()
    assert np.allclose(lam0, p.geometry.l1 + p.geometry.l2, rtol=1e-14)
    # Fig. 5: lambda_2 and lambda_3 are mirror images under theta_1 -> -theta_1.
    for _ in range(20):
        a, b = rng.uniform(-1, 1, 2)
        l_pos = c["triad_lambda"]([a, b])[0].ravel()
        l_neg = c["triad_lambda"]([-a, b])[0].ravel()
        assert _close(l_pos[1], l_neg[2]) and _close(l_pos[0], l_neg[0])


@pytest.mark.parametrize("case", ["paper", "general"])
def test_jacobian_against_finite_differences(case, model_cases, rng):
    """Independent method: central differences of the generated lambda."""
    _, out = model_cases[case]
    c = clib.load_model(out / "c")
    for _ in range(20):
        th = rng.uniform(-0.8, 0.8, 2)
        J = c["triad_jacobian"](th)[0]
        for i in range(2):
            h = 1e-6
            e = np.zeros(2)
            e[i] = h
            fd = (c["triad_lambda"](th + e)[0] - c["triad_lambda"](th - e)[0]).ravel() / (2 * h)
            assert np.allclose(J[i, :], fd, rtol=1e-7, atol=1e-10)


@pytest.mark.parametrize("case", ["paper", "general", "mass_plus300"])
def test_force_matrix_columns_produce_the_torque(case, model_cases, rng):
    """Each column of F satisfies -J f = tau with f_ii = f_min; the fused controller model agrees."""
    p, out = model_cases[case]
    c = clib.load_model(out / "c")
    for _ in range(50):
        th = rng.uniform(-0.5, 0.5, 2)
        thd = rng.uniform(-2, 2, 2)
        u = rng.uniform(-100, 100, 2)
        J = c["triad_jacobian"](th)[0]
        tau = c["triad_inverse_dynamics"](th, thd, u)[0].ravel()
        F, det = c["triad_force_matrix"](th, tau)
        for i in range(3):
            assert np.allclose(-J @ F[:, i], tau, rtol=1e-9, atol=1e-12)
            assert F[i, i] == p.string.f_min
        tau2, F2, det2 = c["triad_controller_model"](th, thd, u)
        assert _close(tau2.ravel(), tau) and _close(F2, F) and _close(det2, det)


def test_forward_dynamics_inverts_inverse_dynamics(model_cases, rng):
    """theta_ddot from the plant function with tau = -J f reproduces u through the inverse dynamics."""
    _, out = model_cases["general"]
    c = clib.load_model(out / "c")
    for _ in range(30):
        th = rng.uniform(-0.5, 0.5, 2)
        thd = rng.uniform(-2, 2, 2)
        f = rng.uniform(0, 10, 3)
        acc = c["triad_forward_dynamics"](th, thd, f)[0].ravel()
        tau = c["triad_inverse_dynamics"](th, thd, acc)[0].ravel()
        J = c["triad_jacobian"](th)[0]
        assert np.allclose(tau, -J @ f, rtol=1e-9, atol=1e-12)


def test_selection_picks_minimum_total_admissible_column(rng):
    """Lines 1-7 against brute force: the chosen column is admissible and has the least total force."""
    from derive.functions import build_functions
    from derive.params import load

    from .conftest import PARAMS

    p = load(PARAMS / "paper.toml")
    fm = {s.name: s.function for s in build_functions(p)}["triad_force_matrix"]
    chosen: set[int] = set()
    for _ in range(2000):
        th = rng.uniform(-0.6, 0.6, 2)
        tau = rng.uniform(-0.3, 0.3, 2)
        F = np.array(fm(th, tau)[0])
        col = allocation.select_column(F, p.string.f_min)
        admissible = [i for i in range(3) if np.all(F[:, i] >= p.string.f_min - 1e-9)]
        assert admissible, "the triad always has an admissible column"
        best = min(admissible, key=lambda i: F[:, i].sum())
        assert col == best
        chosen.add(col)
    assert chosen == {0, 1, 2}  # every selection line's column was the answer somewhere


@pytest.mark.parametrize("case", MASS_CASES := ["paper", "mass_none", "mass_plus100", "mass_plus300"])
def test_generated_D_G_and_l_s_match_printed_forms(case, model_cases, rng):
    """Errata say the printed D, G (eq. 5) and l_s (eq. 1) agree under the paper's assumptions
    (diagonal inertia, rho = (0, 0, rho_3), gravity -z), which these files satisfy."""
    p, out = model_cases[case]
    c = clib.load_model(out / "c")
    inertia = p.follower.inertia
    L, m, g = p.geometry.l2 + p.follower.com[2], p.follower.mass, -p.follower.gravity[2]
    for _ in range(30):
        t1, t2 = rng.uniform(-0.8, 0.8, 2)
        c1, s1, c2, s2 = np.cos(t1), np.sin(t1), np.cos(t2), np.sin(t2)
        D = np.diag(
            [
                inertia[1][1] * c2**2 - inertia[2][2] * c2**2 + inertia[2][2] + m * L**2 * c2**2,
                inertia[0][0] + m * L**2,
            ]
        )
        G = np.array([-g * m * L * s1 * c2, -g * m * L * s2 * c1])
        assert _close(c["triad_mass"]([t1, t2])[0], D)
        assert np.allclose(c["triad_gravity"]([t1, t2])[0].ravel(), G, rtol=1e-12, atol=1e-15)
        ts = rng.uniform(0, p.limits.motor_angle_max)
        lu, rs = p.string.unwound_length, p.string.radius
        assert _close(c["tsa_string_length"]([ts])[0], np.sqrt(lu**2 - ts**2 * rs**2))


def test_generated_F_matches_printed_gamma(model_cases, rng):
    """Errata: eq. 6's gamma(i) = -J_{-i}^{-T} (J_i^T f_min + tau), rows read as strings, agrees."""
    p, out = model_cases["general"]
    c = clib.load_model(out / "c")
    for _ in range(50):
        th = rng.uniform(-0.5, 0.5, 2)
        tau = rng.uniform(-0.1, 0.1, 2)
        A = c["triad_jacobian"](th)[0].T  # rows: strings
        F = c["triad_force_matrix"](th, tau)[0]
        for i in range(3):
            keep = [n for n in range(3) if n != i]
            gamma = -np.linalg.inv(A[keep, :].T) @ (A[i, :] * p.string.f_min + tau)
            assert np.allclose(F[keep, i], gamma, rtol=1e-10)
