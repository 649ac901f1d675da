"""The stability certificate of a generated controller: ``OUT/stability.json``.

For the parameter file's gains (its own or synthesized), the discrete linearisation of plant +
controller (closed_loop.py) on the synthesis grid of joint angles, for both gain sets, for the
nominal plant; ``holds`` when every eigenvalue modulus is below 1. The same figure under ±20 %
K_L × payload mismatch is reported beside it (``robust``), as is the sensor-noise figure the
synthesis bounds. Numbers are rounded to 9 significant digits so that the file is a pure
function of the parameter file across machines.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import casadi as ca
import numpy as np

from ..cache_key import cache_key
from ..model.plant_numbers import drive_gains
from ..params import Params
from ..resources import BUILD
from ..staging import write_text_atomic
from .closed_loop import ClosedLoopModel, GainSet
from .criteria import Evaluator, SynthesisConfig, command_noise, drive_noise_gain, noise_limit
from .operating import grid, reach, reach_limit

CACHE = BUILD / "certificates"


def _r(x: float) -> float:
    return float(f"{x:.9g}")


def gain_sets(p: Params) -> dict[str, GainSet]:
    kps, windup, tracking, kw = p.control.resolved_gains()
    return {
        name: GainSet(kps, g.kp, g.ki, g.kd, kw) for name, g in (("windup", windup), ("tracking", tracking))
    }


def certify_cached(p: Params, functions: Mapping[str, ca.Function], cache: Path | None = CACHE) -> dict:
    """certify(p, functions) for p's own functions, cached under ``build/certificates/`` by
    Params.content_key and the generator (a pure function of both, like the gains: a bundle generated again,
    its float twin, whose certificate is the double model's, or a variant with other fault thresholds reads
    it instead of linearising the grid again)."""
    if cache is None:
        return certify(p, functions)
    path = cache / f"{cache_key('certificate', p.content_key())}.json"
    if path.exists():
        return json.loads(path.read_text())
    cert = certify(p, functions)
    write_text_atomic(path, json.dumps(cert))  # several processes may certify at once
    return json.loads(path.read_text())  # the same numbers whether computed or read


def certify(
    p: Params, functions: Mapping[str, ca.Function], cfg: SynthesisConfig = SynthesisConfig()
) -> dict:
    """The certificate as a JSON-ready dict (schema in the README, "Stability certificate")."""
    model = ClosedLoopModel(p, functions)
    points = grid(model, cfg)
    sets = gain_sets(p)
    rows, worst = [], 0.0
    for th in points:
        for name, g in sets.items():
            try:
                rho = model.spectral_radius(th, g)
            except (ValueError, np.linalg.LinAlgError):
                rho = math.inf
            worst = max(worst, rho)
            rows.append(
                {
                    "theta": [_r(v) for v in th],
                    "gain_set": name,
                    "spectral_radius": _r(rho) if math.isfinite(rho) else None,
                }
            )
    mismatched = Evaluator(model, points, cfg)  # the synthesis's own robust figure
    try:
        robust = max(mismatched.radius(g) for g in sets.values()) if points else math.inf
    except (ValueError, np.linalg.LinAlgError):
        robust = math.inf
    holds = bool(worst < 1) and bool(points)
    slowest = -p.control.dt / math.log(worst) if 0 < worst < 1 else None
    kpd, kid = drive_gains(p)
    c = p.control
    kps, windup, tracking, kw = c.resolved_gains()
    w = reach(model, cfg)
    axis = np.linspace(-w, w, cfg.grid_points)
    excluded = [
        [_r(a), _r(b)]
        for a in axis
        for b in axis
        if not any(abs(a - t[0]) < 1e-12 and abs(b - t[1]) < 1e-12 for t in points)
    ]
    try:
        noise = command_noise(model, points, sets["tracking"], cfg)
    except (ValueError, np.linalg.LinAlgError):
        noise = math.inf
    saturated: dict[str, object] = {}
    if math.isfinite(noise) and points:
        limit = noise_limit(p, cfg)
        try:  # beyond the bound (the second tier): the loop with the drive at its noise-equivalent gain
            n, r_n = (
                mismatched.saturated_radius(sets["windup"], sets["tracking"])
                if noise > limit
                else (drive_noise_gain(model, points, sets["tracking"], cfg), None)
            )
        except (ValueError, np.linalg.LinAlgError):
            n, r_n = None, (math.inf if noise > limit else None)
        saturated = {"ratio": _r(noise / limit), "drive_noise_gain": None if n is None else _r(n)}
        if r_n is not None:
            saturated["saturated_drive"] = {
                "spectral_radius_max": _r(r_n) if math.isfinite(r_n) else None,
                "holds": bool(r_n < 1),
            }
    return {
        "holds": holds,
        "spectral_radius_max": _r(worst) if math.isfinite(worst) else None,
        "gains": {
            "source": c.gains,
            "kps": _r(kps),
            "kw": _r(kw),
            "windup": {"kp": _r(windup.kp), "ki": _r(windup.ki), "kd": _r(windup.kd)},
            "tracking": {"kp": _r(tracking.kp), "ki": _r(tracking.ki), "kd": _r(tracking.kd)},
        },
        "grid": {
            "theta_max_rad": w,
            "reach_limit": reach_limit(model, cfg, w),  # None when the joint rests across the whole grid
            "points_per_axis": cfg.grid_points,
            "excluded_outside_stroke_window": excluded,
            "excluded_under_mismatch": [
                {
                    "theta": [_r(v) for v in mismatched.points[i]],
                    "stiffness": m.stiffness,
                    "payload": m.payload,
                    **({"mass": m.mass, "com_z": m.com_z} if m.mass is not None else {}),
                }
                for (i, m), ok in mismatched.feasible.items()
                if not ok
            ],
            "equilibrium": "q = theta held, rest tensions of the allocation (one string at f_min), "
            "motor angles from eq. 1; at ties every tied column",
        },
        "points": rows,
        "slowest_time_constant_s": _r(slowest) if slowest else None,
        "drive": {
            "mode": c.output,
            "velocity_bandwidth_hz": p.drive.velocity_bandwidth_hz,
            "integral_corner_hz": p.drive.integral_corner_hz,
            "kp_A_per_rad_s": _r(kpd),
            "ki_A_per_rad": _r(kid),
        },
        "rate_hz": c.rate,
        "discretisation": "exact zero-order hold of the linearised plant over 1/rate, no computation "
        "delay (as the harness)",
        "robust": {
            "mismatch": cfg.mismatch,
            "spectral_radius_max": _r(robust) if math.isfinite(robust) else None,
            "holds": bool(robust < 1),
            **(
                {
                    "envelope": {
                        "mass": list(p.envelope.mass),
                        "com_z": list(p.envelope.com_z),
                        "stiffness_scale": list(p.envelope.stiffness_scale),
                        "design_mass": _r(p.envelope.design_mass),
                        "design_com_z": _r(p.envelope.design_com_z),
                        "corners_adapted": bool(model.adaptive),
                    }
                }
                if p.envelope
                else {}
            ),
        },
        "command_noise": {
            "std": _r(noise) if math.isfinite(noise) else None,
            "limit": _r(noise_limit(p, cfg)),
            "unit": "rad/s" if c.output == "velocity" else "A",
            "sensors": {"angle_noise_rad": p.sensors.angle_noise, "force_noise_N": cfg.force_noise},
            **saturated,
        },
    }


def verdict(cert: dict) -> str:
    """One line for the terminal."""
    g = cert["gains"]
    r = cert["spectral_radius_max"]
    head = f"stability: {'holds' if cert['holds'] else 'DOES NOT HOLD'}"
    tail = (
        f"spectral radius max {r:.6f} over {len(cert['points'])} (angle, gain set) points"
        if r is not None
        else "no equilibrium at some grid point"
    )
    t = cert["slowest_time_constant_s"]
    noise = cert.get("command_noise", {})
    sat = noise.get("saturated_drive")
    n = noise.get("drive_noise_gain")
    beyond = (
        f"; command noise {noise['ratio']:.3g} x the drive's bound: the drive saturates on noise, and at its "
        f"noise-equivalent gain {'(not computed)' if n is None else f'{n:.3g}'} the loop "
        f"{'holds' if sat['holds'] else 'DOES NOT HOLD'} (robust spectral radius "
        f"{sat['spectral_radius_max']})"
        if sat
        else ""
    )
    return (
        f"{head}: {tail}"
        + (f", slowest time constant {t:.3g} s" if t else "")
        + f"; {g['source']} gains k_ps={g['kps']:g}, tracking k_p={g['tracking']['kp']:g}"
        + beyond
    )


def write(cert: dict, path: Path) -> None:
    path.write_text(json.dumps(cert, indent=1) + "\n")
