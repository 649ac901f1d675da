"""The contact flag's false-flag study (issue 31): the tracking scenarios as they are, with the observer
compiled in and no external torque at all; the flag must never rise."""

from __future__ import annotations

import numpy as np

from derive.model.observer import observer_constants
from derive.params import Params


def false_flags(keys, short: bool = False, changes: tuple = ()) -> dict[str, dict]:
    """Each scenario of ``keys`` as it is, with the observer compiled in (and ``changes``, e.g.
    control.reject) and no external torque at all: whether the contact flag rose (a false flag) and the
    residual's largest magnitude (N m). A scenario whose own gains are the paper's printed ones runs with its
    auto twin's (the gains that hold)."""
    from dataclasses import replace

    from derive.params import load

    from . import runner
    from .scenarios import OBSERVER_ON, SCENARIOS

    out = {}
    for key in keys:
        sc = SCENARIOS[key]
        pf = runner.ROOT / sc.params
        if load(pf).control.gains == "manual" and sc.gains_from is None:
            pf = runner.auto_params_file(pf)
        run_changes = tuple(sc.param_changes) + OBSERVER_ON + tuple(changes)
        if sc.imu_estimator:  # the rate the controller gets is the estimator's: its noise, declared
            run_changes += (("observer.rate_noise", estimator_rate_noise(load(pf), sc.sensors)),)
        r = runner.run(replace(sc, param_changes=run_changes, external=()), pf, short=short)
        log = r.log
        out[key] = {
            "contact": bool(np.any(log["contact"] > 0)),
            "max_residual_Nm": float(np.max(np.abs(log.stack("external_torque_estimate", 2)))),
            "threshold_Nm": observer_constants(r.params)["threshold"],
            "faults": int(r.metrics["faults"]),
        }
    return out


def estimator_rate_noise(p: Params, sensors) -> float:
    """The std (rad/s) of the bundle's IMU estimator's rate for white angle noise and uniform quantization
    (the harness's SensorOptions): sqrt(σ² + q²/12) times the norm of the estimator's rate weights."""
    from derive.model.imu_estimator import weights_of

    sigma = float(np.hypot(sensors.angle_noise, sensors.angle_quantum / np.sqrt(12.0)))
    return sigma * float(np.linalg.norm(weights_of(p)[1]))
