"""Fault injection in closed loop (validate.faults): the required outcomes."""

from __future__ import annotations

import pytest

from validate.experiments import faults


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    res, gains = faults.run_all(tmp_path_factory.mktemp("faults"))
    return res


@pytest.mark.parametrize(
    "key", ["string_break", "load_cell_stuck", "load_cell_nan", "imu_dropout", "encoder_jump", "overtwist"]
)
def test_fault_detected_in_time_with_motors_stopped(results, key):
    r = results[key]
    bit = 1 << faults.BIT[r["expected_bit"]]
    assert r["detected"], r
    assert r["faults"] & bit
    assert r["other_bits_first"] == 0, "another fault bit rose first"
    assert r["within_deadline"], (r["latency_s"], r["allowed_latency_s"])
    assert r["commands_zero_after"]
    assert r["log_finite"]


def test_non_finite_inputs_detected_in_one_period(results):
    for key in ("load_cell_nan", "imu_dropout"):
        assert results[key]["allowed_latency_s"] == pytest.approx(0.001)
        assert results[key]["latency_s"] <= 0.001


def test_payload_step_no_fault_bounded_error(results):
    """Doubling the follower's mass and inertia unannounced: no fault, and the maximum error after
    the step stays below 4 deg (measured: 2.8 / 3.1 deg roll / pitch, about as before the step)."""
    r = results["payload_step"]
    assert r["faults"] == 0 and r["log_finite"]
    assert max(r["max_abs_error_deg_after"]) < 4.0
    assert max(r["max_abs_error_deg_after"]) < 1.5 * max(r["max_abs_error_deg_before"])


def test_overtwist_trips_the_maximum_not_the_floor(results):
    r = results["overtwist"]
    assert r["motor_angle_max_rad"] > faults.OVERTWIST_MOTOR_MAX
