"""The scenarios as typed data (validate/experiments/scenarios.py): every field checked on
construction with a one-line error naming the allowed values, the trajectory registry's
generators consistent (qd and qdd the derivatives of q), and the two selections made from the
scenarios' declarations equal to what the code selected before they were declared: the
feedforward study's scenarios and the report's paper-comparison rows."""

from __future__ import annotations

from dataclasses import replace
from typing import get_args

import numpy as np
import pytest

from validate.experiments.feedforward_study import tracking_scenarios
from validate.experiments.scenario_type import TRAJECTORIES, PaperRow, Scenario
from validate.experiments.scenarios import SCENARIOS
from validate.report.page import ROW_BUILDERS, comparison_rows

RATE = 1000.0

# The contract (metrics.json keys, validate run --scenario KEY), in order.
KEYS = [
    "startup",
    "startup_offset",
    "startup_supported",
    "roll",
    "pitch",
    "both",
    "both_noisy_imu",
    "both_noisy_imu_filtered",
    "chirp_roll",
    "chirp_pitch",
    "mass_none",
    "mass_plus100",
    "mass_plus200",
    "mass_plus300",
    "sim_current",
    "fmin_online",
    "adapt_mass",
    "adapt_mass_fixed",
    "load_step",
    "load_step_reject",
    "push",
    "push_stop",
    "excite",
    "wall",
    "wall_comply",
    "wall_stop",
]
# feedforward_study.tracking_scenarios() as the OWN_SETUP exclusion rule selected them (recorded before the
# change).
FEEDFORWARD_KEYS = [
    "roll",
    "pitch",
    "both",
    "both_noisy_imu",
    "both_noisy_imu_filtered",
    "chirp_roll",
    "chirp_pitch",
    "mass_none",
    "mass_plus100",
    "mass_plus200",
    "mass_plus300",
    "sim_current",
    "excite",
]
# comparison_rows' "what" column from the hard-coded keys (recorded before the change), for metrics with every
# scenario, its _auto run, the f_min sweep and the online f_min.
ROWS = [
    "tracking error, experiment [roll]",
    "tracking error, experiment [roll_auto]",
    "tracking error, experiment [pitch]",
    "tracking error, experiment [pitch_auto]",
    "tracking error, experiment [both]",
    "tracking error, experiment [both_auto]",
    "windup -> tracking transition [startup]",
    "windup -> tracking transition [startup_auto]",
    "windup -> tracking transition [startup_offset]",
    "windup -> tracking transition [startup_offset_auto]",
    "error per Table III cycle [chirp_roll]",
    "error per Table III cycle [chirp_roll_auto]",
    "error per Table III cycle [chirp_pitch]",
    "error per Table III cycle [chirp_pitch_auto]",
    "follower mass [mass_none]",
    "follower mass [mass_none_auto]",
    "follower mass [mass_plus100]",
    "follower mass [mass_plus100_auto]",
    "follower mass [mass_plus200]",
    "follower mass [mass_plus200_auto]",
    "follower mass [mass_plus300]",
    "follower mass [mass_plus300_auto]",
    "paper's simulation configuration [sim_current]",
    "paper's simulation configuration [sim_current_auto]",
    "f_min effect on the upper roll limit",
    "f_min effect on the lower roll limit",
    "online f_min 3 → 3.5 N mid-ramp [fmin_online_auto]",
]


def synthetic_metrics() -> dict:
    """Metrics with every scenario and its _auto run (varied errors, faults and switch times)."""

    def one(key: str, i: int) -> dict:
        m = {
            "max_abs_error_deg": [0.1 * i, 0.2 + i],
            "faults": 8 if i % 3 == 0 else 0,
            "first_fault_s": 1.5 * i,
            "tracking_switch_s": [0.01 * i, None if i % 2 else 0.3],
            "gains_text": f"g{i}",
        }
        if key.startswith("chirp"):
            m["cycle_max_error_deg"] = [0.1, 0.2 + i % 2, 0.3, 0.4]
        return m

    S = {}
    for i, k in enumerate(SCENARIOS):
        S[k], S[k + "_auto"] = one(k, i), one(k, i + 1)
    return {
        "scenarios": S,
        "fmin_sweep": {"upper_slope_deg_per_N": 3.0, "lower_slope_deg_per_N": None, "gains": "auto"},
        "fmin_online": {
            "range_change_deg": 1.2,
            "f_min_from_N": 3.0,
            "f_min_to_N": 3.5,
            "faults": 0,
            "predicted_change_deg": 1.1,
            "relative_deviation": 0.05,
            "met": True,
        },
    }


def test_scenario_keys_are_the_contract():
    assert list(SCENARIOS) == KEYS and all(SCENARIOS[k].key == k for k in KEYS)


def test_the_feedforward_study_is_the_declared_set_and_the_old_one():
    assert tracking_scenarios() == FEEDFORWARD_KEYS


def test_comparison_rows_come_from_the_declarations_as_before():
    rows = comparison_rows(synthetic_metrics())
    assert [r["what"] for r in rows] == ROWS
    assert all(set(r) == {"what", "paper", "sim", "note"} for r in rows)
    mass = [r["paper"] for r in rows if r["what"].startswith("follower mass")]
    assert mass == [
        SCENARIOS[k].paper
        for k in ("mass_none", "mass_plus100", "mass_plus200", "mass_plus300")
        for _ in range(2)
    ]
    assert set(ROW_BUILDERS) == set(get_args(PaperRow))


def test_a_missing_run_has_no_row_and_a_run_without_cycles_no_chirp_row():
    S = synthetic_metrics()["scenarios"]
    del S["chirp_roll"]["cycle_max_error_deg"]
    rows = comparison_rows({"scenarios": {k: S[k] for k in ("both_auto", "chirp_roll", "chirp_pitch_auto")}})
    assert [r["what"] for r in rows] == [
        "tracking error, experiment [both_auto]",
        "error per Table III cycle [chirp_pitch_auto]",
    ]


@pytest.mark.parametrize(
    "field, value, expected",
    [
        (
            "trajectory",
            "bth",
            "trajectory = 'bth': expected one of both, chirp_pitch, chirp_roll, excite, fmin_ramp, hold, "
            "pitch, roll",
        ),
        ("start", "wond", "start = 'wond': expected one of unwound, wound"),
        ("figure", "fig15", "figure = 'fig15': expected one of startup, tracking"),
        (
            "compare",
            "mass",
            "compare = 'mass': expected one of chirp_cycles, follower_mass, paper_simulation, "
            "tracking_error, windup_transition",
        ),
        ("studies", frozenset({"feedfwd"}), "studies = 'feedfwd': expected one of feedforward"),
        ("duration", -1.0, "duration = -1.0: expected a finite number > 0 or None"),
        ("settle", float("nan"), "settle = nan: expected a finite number >= 0"),
        ("stop_motor_angle", "2 pi", "stop_motor_angle = '2 pi': expected a finite number >= 0 or None"),
        ("error_after_s", -4.0, "error_after_s = -4.0: expected a finite number >= 0 or None"),
        ("imu_estimator", 1, "imu_estimator = 1: expected True or False"),
        ("f_min_online", (7.0,), "f_min_online = (7.0,): expected (s after the settle, N) or None"),
        ("f_min_online", (7.0, 0.0), "f_min_online[1] = 0.0: expected a finite number > 0"),
        ("initial_theta", (0.0,), "initial_theta = (0.0,): expected 2 angles (rad)"),
        ("time_scale", 0.0, "time_scale = 0.0: expected a finite number > 0"),
    ],
)
def test_a_bad_field_is_one_line_naming_it_and_the_allowed_values(field, value, expected):
    with pytest.raises(ValueError) as e:
        replace(SCENARIOS["both"], key="x", **{field: value})
    message = str(e.value)
    assert message == f"scenario 'x': {expected}" and "\n" not in message


def test_a_scenario_built_directly_is_checked_too():
    with pytest.raises(ValueError, match=r"^scenario 'y': start = 'Wound': expected one of unwound, wound$"):
        Scenario("y", "a typo", start="Wound")
    assert Scenario("y", "defaults").studies == frozenset() and Scenario(
        "y", "set", studies={"feedforward"}
    ).studies == frozenset({"feedforward"})


@pytest.mark.parametrize("time_scale", [1.0, 2.5])
@pytest.mark.parametrize("short", [False, True])
@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
def test_every_registered_trajectory_is_finite_and_consistent(name, short, time_scale):
    """(q, qd, qdd) n x 2 and finite; qd the central difference of q everywhere inside; qdd that of
    qd except at the few samples where a trapezoid's acceleration jumps; slowed (time_scale) as well."""
    q, qd, qdd = replace(SCENARIOS["both"], trajectory=name, time_scale=time_scale).setpoints(RATE, short)
    assert q.shape == qd.shape == qdd.shape and q.shape[1] == 2 and len(q) > RATE
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))
    dt = 1.0 / RATE

    def central(x):
        return (x[2:] - x[:-2]) / (2 * dt)

    scale_v, scale_a = max(np.abs(qd).max(), 1e-3), max(np.abs(qdd).max(), 1e-3)
    assert np.abs(central(q) - qd[1:-1]).max() <= 1e-3 * scale_v
    off = np.abs(central(qd) - qdd[1:-1]) > 2e-2 * scale_a
    assert off.mean() <= 1e-3


def test_a_slowed_excitation_is_the_same_path_at_k_times_the_time():
    """time_scale k: q_k(t) = q(t / k), sample for sample (every k-th sample of the slowed body is the
    original's), its rates divided by k and its accelerations by k^2, the settle unchanged."""
    sc, k = SCENARIOS["excite"], 2
    q, qd, qdd = sc.setpoints(RATE)
    qs, qds, qdds = replace(sc, time_scale=float(k)).setpoints(RATE)
    n0 = int(round(sc.settle * RATE))
    assert len(qs) - n0 == k * (len(q) - n0) and not np.any(qs[:n0])
    for slow, fast, power in ((qs, q, 0), (qds, qd, 1), (qdds, qdd, 2)):
        np.testing.assert_allclose(slow[n0 + k - 1 :: k] * k**power, fast[n0:], rtol=1e-12, atol=1e-15)
    assert np.abs(qs).max() == pytest.approx(np.abs(q).max(), rel=1e-3)
