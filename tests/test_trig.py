"""The controller's model takes sin and cos of the measured joint angles as polynomials
(derive/model/trig.py): equal to libm's to rounding on the joint's range, and libm's where the range
is too wide for them."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from derive.functions.common import ModelSX
from derive.functions.controller import build as build_controller
from derive.model import plant_numbers as PN
from derive.model import trig
from derive.params import load

from .conftest import PARAMS, ROOT

EPS = np.finfo(float).eps


@pytest.mark.parametrize("reach", [1.05 * 0.7854, PN.TRIG_LIMIT])
@pytest.mark.parametrize("tol", [*trig.CASCADE_TOLERANCES.values(), trig.FEEDFORWARD_TOLERANCE])
def test_the_polynomials_hold_to_their_tolerance(reach, tol):
    """The cascade's to rounding (a few units in the last place), the feedforward's to 1e-8; cos =
    sqrt(1 - s^2) errs by the sin's error times tan, and the rounding of 1 - s^2 grows as tan^2."""
    x = ca.SX.sym("x")
    s, c = trig.taylor_sin_cos(x, trig.taylor_degree(reach, tol))
    f = ca.Function("f", [x], [s, c])
    grid = np.linspace(-reach, reach, 4001)
    sv, cv = (np.array(v).ravel() for v in f(grid[None, :]))
    sin_err, cos_err = np.abs(sv - np.sin(grid)), np.abs(cv - np.cos(grid))
    assert np.max(sin_err) < tol + 4 * EPS
    assert np.max(cos_err) < tol * math.tan(reach) + 4 * EPS * (1 + math.tan(reach) ** 2)
    if tol == trig.CASCADE_TOLERANCE:  # to rounding: relative to the value, near 0 too
        assert np.max(sin_err / np.maximum(np.abs(np.sin(grid)), 1e-300)) < 4 * EPS


def test_the_degree_is_the_least_whose_remainder_is_below_the_tolerance():
    for reach in (0.3, 0.8247, 1.4):
        n = trig.taylor_degree(reach, trig.CASCADE_TOLERANCE)
        assert reach ** (n + 2) / math.factorial(n + 2) < trig.CASCADE_TOLERANCE
        assert reach**n / math.factorial(n) >= trig.CASCADE_TOLERANCE  # two fewer would not do


def _cascades(p):
    """triad_cascade with the polynomials on the file's reach, and with libm's sin and cos."""
    reach = PN.cascade_trig_reach(p)
    poly = {s.name: s.function for s in build_controller(ModelSX.build(p, trig_reach=reach))}
    libm = {s.name: s.function for s in build_controller(ModelSX.build(p))}
    return reach, poly, libm


def _with_joint_limit(p, joint_angle):
    return dataclasses.replace(p, limits=dataclasses.replace(p.limits, joint_angle=joint_angle))


@pytest.mark.parametrize(
    "params",
    [
        PARAMS / "paper_auto.toml",
        ROOT
        / "tests"
        / "fixtures"
        / "zoo"
        / "current_top_heavy.toml",  # current mode, l2 > 0, heavy follower
        (
            ROOT / "tests" / "fixtures" / "zoo" / "tilted_gravity.toml",
            0.5,
        ),  # tilted gravity, a narrower reach
        (PARAMS / "paper_auto.toml", 1.3),  # the widest reach the polynomials take
    ],
    ids=["paper_auto", "current_top_heavy", "tilted_gravity_0.5rad", "paper_auto_1.3rad"],
)
def test_the_controllers_functions_equal_the_libm_model_on_the_joint_range(rng, params):
    path, limit = params if isinstance(params, tuple) else (params, None)
    p = load(path) if limit is None else _with_joint_limit(load(path), limit)
    reach, poly, libm = _cascades(p)
    assert reach == pytest.approx(1.05 * p.limits.joint_angle)
    for name in ("triad_cascade", "triad_cascade_adapt_observer", "triad_controller_model", "triad_observer"):
        fp, fl = poly[name], libm[name]
        for _ in range(40):
            args = [rng.uniform(-1, 1, fp.size1_in(k)) for k in range(fp.n_in())]
            args[0] = rng.uniform(-reach, reach, 2)  # theta
            if name.startswith("triad_cascade"):
                args[3] = rng.uniform(20.0, 120.0, 3)  # motor angles (rad) of wound strings
                args[4] = np.array([p.string.f_min])
            for a, b in zip(fp(*args), fl(*args), strict=True):
                a, b = np.array(a).ravel(), np.array(b).ravel()
                assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * max(1.0, np.max(np.abs(b)))), name


def _has_trig(f: ca.Function) -> bool:
    return any(f.instruction_id(k) in (ca.OP_SIN, ca.OP_COS) for k in range(f.n_instructions()))


def test_no_libm_trigonometry_on_a_range_the_polynomials_hold_and_libm_past_it():
    p = load(PARAMS / "paper_auto.toml")
    _, poly, libm = _cascades(p)
    assert not _has_trig(poly["triad_cascade"]) and _has_trig(libm["triad_cascade"])
    wide = _with_joint_limit(p, 1.4)
    assert PN.cascade_trig_reach(wide) is None  # 1.05 x 1.4 passes TRIG_LIMIT
    _, poly_wide, _ = _cascades(wide)
    assert _has_trig(poly_wide["triad_cascade"])


def test_an_angle_past_the_reach_gives_the_model_at_the_reach():
    """The step faults past the joint-angle limit; until it does, the model is the one at the range's edge
    (the polynomial is not evaluated far from where it holds, and 1 - s^2 stays positive)."""
    p = load(PARAMS / "paper_auto.toml")
    reach, poly, _ = _cascades(p)
    f = poly["triad_controller_model"]
    for sign in (1.0, -1.0):
        past = f(np.array([sign * 2.0 * reach, 0.1]), np.array([0.3, -0.2]), np.array([1.0, 2.0]))
        edge = f(np.array([sign * reach, 0.1]), np.array([0.3, -0.2]), np.array([1.0, 2.0]))
        for a, b in zip(past, edge, strict=True):
            assert np.array_equal(np.array(a), np.array(b))


def test_a_float_bundles_polynomials_equal_sinf_to_the_floats_rounding():
    """The float bundle's cascade (trig.CASCADE_TOLERANCES["float"], derive generate --precision float) on
    the paper's reach: its sin, evaluated in float arithmetic by Horner as the C does, within 2 float units in
    the last place of numpy's float32 sin (relative, near 0 too), with fewer terms than the double's."""
    reach = PN.cascade_trig_reach(load(PARAMS / "paper_auto.toml"))
    n_f = trig.taylor_degree(reach, trig.CASCADE_TOLERANCES["float"])
    assert n_f < trig.taylor_degree(reach, trig.CASCADE_TOLERANCE)
    x = np.linspace(-reach, reach, 20001, dtype=np.float32)
    x2, acc = x * x, np.float32((-1) ** (n_f // 2) / math.factorial(n_f))
    for k in range(n_f - 2, 0, -2):
        acc = np.float32((-1) ** (k // 2) / math.factorial(k)) + x2 * acc
    s = x * acc
    want = np.sin(x.astype(np.float64))
    ulp = np.spacing(np.abs(want).astype(np.float32)).astype(np.float64)
    assert np.max(np.abs(s.astype(np.float64) - want) / ulp) <= 2.0
