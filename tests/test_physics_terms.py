"""One home per piece of physics (derive/model/README.md): a joint term added in derive/model/dynamics.py
alone, with its symbol and value, reaches every function whose physics holds it.

The dummy term is a viscous joint damping B theta_dot (B = b E, b in N m s/rad), which no shipped file has.
With it patched into ``dynamics.joint_torque`` and its value into ``symbols.values`` (what a parameter key
would give), the functions built again must change by exactly that torque, each in its own way: the inverse
dynamics and C2 by +B theta_dot, the plant's forward dynamics by -D^-1 B theta_dot, the momentum observer's
known drift by -B theta_dot, the adaptation's data by -B theta_dot, the regressor not at all (the term is
not the follower's inertia: it is the regressor's known torque), and the arm's Newton-Euler with it.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from derive.functions import build_by_kind
from derive.functions.chain import build as build_chain_functions
from derive.functions.chain import build_chain
from derive.functions.plant import plant_parameters
from derive.params import load

from .conftest import PARAMS

B = sp.Symbol("b_joint", nonnegative=True)
B_VALUE = 0.004  # N m s/rad
P = load(PARAMS / "paper_auto.toml")


def _functions(model=None) -> dict[str, ca.Function]:
    return {s.name: s.function for specs in build_by_kind(P, model, cache=None).values() for s in specs}


def _caches():
    from derive.model import assemble, regressor

    return (assemble.build, regressor._in_base_parameters, regressor.regressor, regressor.known_torque)


@pytest.fixture(scope="module")
def plain() -> dict[str, ca.Function]:
    return _functions()


@pytest.fixture(scope="module")
def damped(plain):
    """The model with the dummy damping, and its functions (built once for the module; every patch and cache
    undone after it)."""
    from derive.model import assemble, dynamics
    from derive.model import symbols as S

    values = S.values
    try:
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(dynamics, "joint_torque", lambda theta=S.theta, theta_dot=S.theta_dot: B * theta_dot)
            mp.setattr(S, "values", lambda p: {**values(p), B: B_VALUE})
            for c in _caches():
                c.cache_clear()
            model = assemble.build()
            yield model, _functions(model)
    finally:  # the patches are undone: the next build is the plain model's
        for c in _caches():
            c.cache_clear()


def _states(rng, n=8):
    for _ in range(n):
        yield rng.uniform(-0.2, 0.2, 2), rng.uniform(-2.0, 2.0, 2), rng.uniform(-20.0, 20.0, 2)


def _v(x) -> np.ndarray:
    return np.array(x, float).ravel()


def _out(fn: ca.Function, *args, k: int = 0) -> np.ndarray:
    """Output k of fn at args, flat."""
    return _v(fn.call([ca.DM(np.atleast_1d(np.asarray(a, float))) for a in args])[k])


def test_a_joint_damping_added_in_dynamics_reaches_every_function(damped, plain, rng):
    from derive.model import regressor as reg

    model, fns = damped
    assert model.joint_torque == B * sp.Matrix(sp.symbols("thetadot_1 thetadot_2", real=True))
    assert reg.known_torque() == model.joint_torque  # not the follower's: the regressor's known torque
    force, theta_s, intact = np.array([4.0, 5.0, 3.5]), np.array([70.0, 75.0, 80.0]), np.ones(3)
    for th, td, u in _states(rng):
        damping = B_VALUE * td
        D = np.array(fns["triad_mass"](th))
        for name in ("triad_inverse_dynamics", "triad_controller_model"):
            d = _out(fns[name], th, td, u) - _out(plain[name], th, td, u)
            np.testing.assert_allclose(d, damping, rtol=1e-9, atol=1e-15, err_msg=name)
        cascade = [th, td, u, theta_s, P.string.f_min, np.zeros(2)]
        d = _out(fns["triad_cascade"], *cascade) - _out(plain["triad_cascade"], *cascade)
        np.testing.assert_allclose(d, damping, rtol=1e-9, atol=1e-15, err_msg="C2 in the cascade")
        d = _v(fns["triad_forward_dynamics"](th, td, force)) - _v(
            plain["triad_forward_dynamics"](th, td, force)
        )
        np.testing.assert_allclose(D @ d, -damping, rtol=1e-9, atol=1e-15, err_msg="forward dynamics")
        plant = [th, td, theta_s, intact]
        d = _out(fns["triad_plant"], *plant) - _out(plain["triad_plant"], *plant)
        np.testing.assert_allclose(D @ d, -damping, rtol=1e-9, atol=1e-15, err_msg="the plant")
        par = [th, td, theta_s, intact, plant_parameters(P)]
        d = _out(fns["triad_plant_parametric"], *par) - _out(plain["triad_plant_parametric"], *par)
        np.testing.assert_allclose(D @ d, -damping, rtol=1e-9, atol=1e-15, err_msg="the parametric plant")
        d = _out(fns["triad_observer"], th, td, force, k=1) - _out(
            plain["triad_observer"], th, td, force, k=1
        )
        np.testing.assert_allclose(d, -damping, rtol=1e-9, atol=1e-15, err_msg="the observer's drift")
        Yd, yd = fns["triad_adapt_regression"](th, td, u, force)
        Yp, yp = plain["triad_adapt_regression"](th, td, u, force)
        np.testing.assert_array_equal(np.array(Yd), np.array(Yp))
        np.testing.assert_allclose(_v(yd) - _v(yp), -damping, rtol=1e-9, atol=1e-15, err_msg="adapt data")
        np.testing.assert_array_equal(
            np.array(fns["triad_regressor"](th, td, u)), plain["triad_regressor"](th, td, u)
        )
        # validate identify's torque beyond the follower's: tau - Y_b pi_b of the generated functions
        pi_b = _v(fns["triad_base_parameters"]()["pi_b"])
        known = (
            _v(fns["triad_inverse_dynamics"](th, td, u)) - np.array(fns["triad_regressor"](th, td, u)) @ pi_b
        )
        np.testing.assert_allclose(known, damping, rtol=1e-9, atol=1e-12, err_msg="identify's known torque")


def test_the_arm_takes_each_joints_damping_too(damped, rng):
    """A one-segment arm's Newton-Euler (derive/functions/chain.py, its own derivation of the bodies) with
    the segment's joint term equals the damped joint's forward dynamics."""
    _, fns = damped
    chain = {s.name: s.function for s in build_chain_functions(build_chain([P], [0.06]))}
    force = np.array([4.0, 5.0, 3.5])
    for th, td, _ in _states(rng):
        np.testing.assert_allclose(
            _v(chain["chain_forward_dynamics"](th, td, force)),
            _v(fns["triad_forward_dynamics"](th, td, force)),
            rtol=1e-9,
            atol=1e-12,
        )


def test_the_identification_takes_the_damping_as_known(damped):
    """validate identify on a log of the damped joint (the multi-sine's exact torques through the strings,
    f = -J_Lambda^+ tau): the follower's pi_b comes back and the fit's residual is the filter's alone,
    because the damping, the known torque, is subtracted from the measured torque before the fit (with it
    added instead: 2.4 sigma off and a residual 3,000 x larger, measured)."""
    import types

    from derive.model import regressor as reg
    from validate.experiments.identify import identify_follower

    _, fns = damped
    dt = 1e-3
    t = np.arange(0.0, 8.0, dt)
    amp = np.array([[0.25, 0.1], [0.2, 0.08]])
    w = 2 * np.pi * np.array([[0.7, 2.3], [1.1, 3.1]])
    phase = np.array([[0.0, 0.0], [0.4, 0.0]])
    arg = w[:, :, None] * t + phase[:, :, None]
    th = np.sum(amp[:, :, None] * np.sin(arg), axis=1).T
    td = np.sum((amp * w)[:, :, None] * np.cos(arg), axis=1).T
    tdd = -np.sum((amp * w**2)[:, :, None] * np.sin(arg), axis=1).T
    n = len(t)
    tau = np.array(fns["triad_inverse_dynamics"].map(n)(th.T, td.T, tdd.T)).T
    J = np.array(fns["triad_jacobian"].map(n)(th.T)).reshape(2, 3, n, order="F")
    force = np.stack([-np.linalg.pinv(J[:, :, k]) @ tau[k] for k in range(n)])
    fit = identify_follower(P, fns, types.SimpleNamespace(t=t, theta=th, force=force))
    pi_b = _v(fns["triad_base_parameters"]()["pi_b"])
    assert np.max(np.abs(fit["pi_b"] - pi_b) / reg.prior_sigma(P)) < 0.5
    assert fit["residual_rms_Nm"] < 1e-4


_KEY_PROBE = r"""
import importlib
from dataclasses import dataclass

from derive.params import ParamsError, keys, rules, schema, sections
from derive.params.toml_io import load
from derive.params.sections import NONNEG, Follower, key


@dataclass(frozen=True)
class DampedFollower(Follower):
    damping: float = key(NONNEG, "N m s/rad", "the joint's viscous damping B", 0.0)


sections.TABLES["follower"] = DampedFollower
for module in (schema, rules, keys):
    importlib.reload(module)
doc = load("params/paper_auto.toml").raw
assert rules.parse(doc).follower.damping == 0.0
doc["follower"]["damping"] = 0.004
assert rules.parse(doc).follower.damping == 0.004
doc["follower"]["damping"] = -1.0
try:
    rules.parse(doc)
    raise SystemExit("a negative damping was accepted")
except ParamsError as err:
    print(err)
print([line for line in keys.key_table_markdown().splitlines() if "follower.damping" in line][0])
"""


def test_the_terms_key_is_one_declaration():
    """The term's parameter key is one field in derive/params/sections.py (the README's list, item 3): with
    a ``damping`` field declared on the follower's table alone, the loader reads it, gives its default when
    it is absent, checks its kind with one line naming it, and docs/parameters.md's table has its row."""
    import subprocess
    import sys

    from .conftest import ROOT

    run = subprocess.run(
        [sys.executable, "-c", _KEY_PROBE], cwd=ROOT, capture_output=True, text=True, check=False
    )
    assert run.returncode == 0, run.stderr
    error, row = run.stdout.splitlines()
    assert error == "follower.damping = -1.0: expected a non-negative number in N m s/rad"
    assert row == "| `follower.damping` | N m s/rad | 0 | ≥ 0 | the joint's viscous damping B |"
