"""Online adaptation (control.adapt; bundle README "Adaptation"): the C against the Python reference,
the estimate converging to the plant's base parameters, the fault bit, and the closed-loop goal."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from derive.constants import FAULT_BIT
from derive.model.regressor import base_parameters_of
from derive.params import load
from derive.synthesis.resolve import resolve
from validate.experiments import runner
from validate.experiments.scenarios import SCENARIOS
from validate.loop.binding import CController

from .conftest import PARAMS, ROOT

GEN = ROOT / "generated"
P = resolve(load(PARAMS / "paper_auto.toml"))


def smooth_run(rng, steps, dt=1e-3):
    """A smooth, healthy input sequence: sinusoidal joint motion with its exact rate, tensions and motor
    angles varying smoothly (the adaptation's least squares sees data like a real run's)."""
    f = rng.uniform(0.3, 1.5, 2)
    ph = rng.uniform(0, 2 * np.pi, 5)
    amp = rng.uniform(0.05, 0.15, 2)
    for k in range(steps):
        t = k * dt
        theta = amp * np.sin(2 * np.pi * f * t + ph[:2])
        rate = amp * 2 * np.pi * f * np.cos(2 * np.pi * f * t + ph[:2])
        force = 3.2 + 0.8 * np.sin(2 * np.pi * np.array([0.7, 0.9, 1.1]) * t + ph[2:])
        yield dict(q=theta + 0.002 * np.sin(2 * np.pi * 3.0 * t), qd=rate, qdd=-(2 * np.pi * f) ** 2 * theta, theta=theta, theta_dot=rate,
                   force=force, motor_angle=78.0 + 5 * np.sin(2 * np.pi * 0.5 * t + ph[2:]))


def _args(x):
    return (x["q"], x["qd"], x["qdd"], x["theta"], x["theta_dot"], x["force"], x["motor_angle"])


def test_c_matches_reference_with_adaptation_in_closed_loop():
    """The C bundle and the Python reference, each adapting while it drives the +300 g plant with the light
    follower's model (feedforward on): the same trajectory (the data are the plant's, so consistent)."""
    sc = replace(SCENARIOS["adapt_mass"], sensors=SCENARIOS["both"].sensors)      # noise-free: one trajectory
    q, qd, qdd = (a[:2500] for a in sc.setpoints(1000.0))
    c = runner.run(sc, setpoints=(q, qd, qdd))
    r = runner.run(sc, setpoints=(q, qd, qdd), python_controller=True)
    assert c.metrics["faults"] == r.metrics["faults"] == 0
    diff = np.max(np.abs(c.log.stack("theta", 2) - r.log.stack("theta", 2)))
    assert diff < 1e-9, diff
    # the adaptation is what holds this loop: without it the same bundle falls (test below)


def test_estimate_converges_to_the_plant_and_the_loop_holds():
    """Issue goal: the light follower's bundle (mass_none, feedforward, adaptation) on the +300 g plant with
    noisy sensors: fault-free, <= 0.15 deg after 4 s, >= 3x better than without the adaptation (which faults),
    and the estimate close to the plant's base parameters where the motion excites them."""
    on, off = runner.run(SCENARIOS["adapt_mass"]), runner.run(SCENARIOS["adapt_mass_fixed"])
    assert on.metrics["faults"] == 0 and on.metrics["max_error_after_deg"] <= 0.15
    assert off.metrics["faults"] != 0 or max(off.metrics["max_abs_error_deg"]) >= 3 * max(on.metrics["max_abs_error_deg"])
    # the estimate the C ends with: the +300 g follower's first moment and the rolling and pitching inertias
    # about the pivot within 20 % (the motion barely excites the others)
    est, plant = np.array(on.metrics["adapt_estimate"]), base_parameters_of(load(PARAMS / "mass_plus300.toml"))
    for j in (2, 3, 4):
        assert abs(est[j] - plant[j]) <= 0.2 * abs(plant[j]), (j, est[j], plant[j])


def test_adaptation_fault_when_the_estimate_runs_away():
    """Measured torques far beyond what any follower within the bounds explains: the raw estimate leaves
    ADAPT_FAULT_RANGE sigma and the fault bit latches, motors stopped."""
    c = CController(GEN / "c", overrides={"TSA_ADAPT": True})
    c.init()
    bit = FAULT_BIT["adapt"]
    faulted = None
    for k in range(3000):
        t = k * 1e-3
        th = 0.1 * np.sin(2 * np.pi * 1.0 * t)
        theta = [th, -th]
        thd = [0.2 * np.pi * np.cos(2 * np.pi * t), -0.2 * np.pi * np.cos(2 * np.pi * t)]
        base = np.array([3.0, 3.0, 3.0]) + 200.0 * np.array([1.0 + th, 1.0 - th, 1.0]) + 1e-3 * (-1) ** k  # a live load cell
        r = c.step(theta, thd, [0.0, 0.0], theta, thd, base, [78.0, 78.0, 78.0])
        if r.faults:
            faulted = r
            break
    assert faulted is not None and faulted.faults & bit
    assert np.all(faulted.motor_command == 0)
