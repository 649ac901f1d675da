"""Online f_min (Section V-C, Fig. 24; bundle README "Online f_min"): the generated C3 at a
run-time f_min against the allocation's algebra, the C API's accept/refuse and ramp, C against
the Python reference through a change of f_min, and the closed loop's range gain against the
sweep of fixed f_min."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from derive.constants import DET_MIN
from derive.model.allocation import force_matrix_entries
from derive.params import load
from derive.synthesis.resolve import resolve
from validate.experiments import fmin_study, runner
from validate.experiments.scenarios import FMIN_ONLINE_TO, SCENARIOS
from validate.loop.binding import CController
from validate.loop.reference import ReferenceController
from validate.loop.sil import load_python_model

from .conftest import PARAMS, ROOT

GEN = ROOT / "generated"
P = resolve(load(PARAMS / "paper_auto.toml"))


@pytest.fixture(scope="module")
def py():
    return load_python_model(GEN)


@pytest.fixture()
def ctl():
    return CController(GEN / "c")


def test_cascade_at_any_f_min_is_the_allocation_algebra(py, rng):
    """triad_cascade's F for a run-time f_min equals eq. 6 solved in NumPy on J_Lambda and tau;
    at the file's f_min it is the constant-f_min triad_controller_model's F."""
    cascade, fixed, jac = (
        py.load("triad_cascade"),
        py.load("triad_controller_model"),
        py.load("triad_jacobian"),
    )
    for _ in range(30):
        theta, theta_dot, u = rng.uniform(-0.3, 0.3, 2), rng.normal(0, 0.5, 2), rng.normal(0, 20, 2)
        ma = rng.uniform(30, 140, 3)
        tau_f, F_f, _ = (np.array(v) for v in fixed(theta, theta_dot, u))
        tau, F, det, _ = (np.array(v) for v in cascade(theta, theta_dot, u, ma, P.string.f_min, np.zeros(2)))
        np.testing.assert_allclose(F, F_f, rtol=1e-13, atol=1e-13)
        for f_min in rng.uniform(P.limits.f_min_min, P.limits.f_min_max, 3):
            _, F, _, _ = (np.array(v) for v in cascade(theta, theta_dot, u, ma, f_min, np.zeros(2)))
            want = np.array(
                force_matrix_entries(
                    np.array(jac(theta)), tau.ravel(), f_min, lambda d: 1 / d if abs(d) > DET_MIN else 0.0
                ),
                float,
            )
            np.testing.assert_allclose(F, want, rtol=1e-10, atol=1e-10)
            assert np.allclose(np.diag(F), f_min)  # column i holds string i at f_min
            # the torque is still produced: -J_Lambda f = tau for every column
            np.testing.assert_allclose(
                -np.array(jac(theta)) @ F, np.repeat(tau.reshape(2, 1), 3, 1), atol=1e-9
            )


@pytest.mark.parametrize(
    "value,accepted",
    [
        (3.5, True),
        (P.limits.f_min_min, True),
        (P.limits.f_min_max, True),
        (P.limits.f_min_min - 1e-3, False),
        (P.limits.f_min_max + 1e-3, False),
        (math.nan, False),
        (math.inf, False),
        (-3.0, False),
    ],
)
def test_set_f_min_accepts_its_range_only(ctl, value, accepted):
    assert ctl.f_min() == P.string.f_min  # after init: the file's f_min
    assert ctl.set_f_min(value) == (0 if accepted else -1)
    ctl.step(*_wound_step())
    moved = ctl.f_min() != P.string.f_min
    assert moved == accepted  # a refused value changes nothing


def _wound_step(theta=(0.0, 0.0), force=(3.0, 3.0, 3.0)):
    return ((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), theta, (0.0, 0.0), force, (78.0, 78.0, 78.0))


def test_ramp_is_rate_limited_and_the_setpoints_follow_it(ctl):
    """f_min moves by f_min_rate dt per step to the target and stays there; at rest the force
    setpoint's smallest tension is f_min: no tension step on the way."""
    step = P.limits.f_min_rate * P.control.dt
    target = FMIN_ONLINE_TO
    n = math.ceil((target - P.string.f_min) / step) + 20
    ctl.step(*_wound_step())
    assert ctl.set_f_min(target) == 0
    values, lowest = [], []
    for _ in range(n):
        r = ctl.step(*_wound_step())
        assert r.faults == 0
        values.append(ctl.f_min())
        lowest.append(float(np.min(r.force_setpoint)))
    values = np.array(values)
    assert values[-1] == target and np.all(np.diff(values) >= 0)
    assert np.max(np.diff(values)) == pytest.approx(step, rel=1e-9)
    k_reach = int(np.argmax(values == target))
    exact = round((target - P.string.f_min) / step)  # steps in exact arithmetic
    assert k_reach + 1 in (exact, exact + 1)  # (+1: the sum's rounding leaves a last sliver)
    np.testing.assert_allclose(lowest, values, rtol=1e-12)  # C3 at rest: the least tension is f_min
    assert ctl.set_f_min(P.string.f_min) == 0  # and back down, at the same rate
    ctl.step(*_wound_step())
    assert ctl.f_min() == pytest.approx(target - step, rel=1e-12)


def test_c_matches_reference_through_a_change_of_f_min(py, rng):
    """The C bundle and the Python reference (F from the NumPy allocation away from the file's
    f_min) through the same healthy sequences, with set_f_min mid-way up and down."""
    from .test_controller import _args, assert_outputs_close, healthy_run

    c, ref = CController(GEN / "c"), ReferenceController(P, py)
    compared = 0
    for _ in range(20):
        c.init()
        ref.init()
        target = rng.uniform(P.limits.f_min_min, P.limits.f_min_max)
        for k, x in enumerate(healthy_run(rng, 60)):
            if k == 10:
                assert c.set_f_min(target) == ref.set_f_min(target) == 0
            a, b = c.step(*_args(x)), ref.step(*_args(x))
            assert a.faults == b.faults and a.tracking == b.tracking
            assert c.f_min() == pytest.approx(ref.f_min, rel=1e-15)
            if a.faults:
                continue
            assert_outputs_close(a, b)
            compared += 1
    assert compared > 1000


def test_fmin_online_widens_the_range_as_the_sweep_predicts(tmp_path):
    """Issue goal: f_min 3.0 -> 3.5 N mid-ramp, fault-free, and the roll limit moves within 25 %
    of what the fixed-f_min sweep's slope predicts (auto gains for both)."""
    af = runner.auto_params_file(PARAMS / "paper.toml", tmp_path)
    online = runner.run(SCENARIOS["fmin_online"], af).metrics
    assert online["faults"] == 0 and online["stopped_by_rule"] and online["f_min_final_N"] == FMIN_ONLINE_TO
    sweep = fmin_study.fmin_sweep(
        af, tmp_path / "fmin", values=(P.string.f_min, FMIN_ONLINE_TO), duration=30.0
    )
    s = fmin_study.fmin_online_summary(online, sweep, P.string.f_min)
    assert s["predicted_change_deg"] > 1.0  # the sweep sees a real range gain
    assert s["relative_deviation"] <= 0.25 and s["met"]
    # without the change, the run is the sweep's fixed-f_min run: the change is the online f_min's doing
    fixed = runner.run(replace(SCENARIOS["fmin_online"], f_min_online=None), af).metrics
    assert fixed["roll_at_stop_deg"] == pytest.approx(s["fixed_roll_at_stop_deg"], abs=0.05)
