"""The joint's operating points, where the synthesis and its certificate evaluate the linear model
(tuning.py's criterion 2): a grid of joint angles inside the joint's own reach, the rest tensions of each
held inside the stroke window, and the coarse subgrid the first pass of the search uses."""

from __future__ import annotations

import numpy as np

from .closed_loop import ClosedLoopModel
from .criteria import SynthesisConfig
from .loop_types import Mismatch

MIN_REACH = 1e-3  # rad: a joint that cannot rest 1 mrad off centre has no operating range to tune for


def reach(model: ClosedLoopModel, cfg: SynthesisConfig) -> float:
    """The grid's half-width w: cfg.grid_half_width, or less when the joint cannot rest that far along
    an axis. The largest w ≤ cfg.grid_half_width (bisection to 1 mrad) at which the nominal plant (and every
    corner of an [envelope]) holds its rest tensions inside the stroke window at (±w, 0) and (0, ±w): the
    joint's own reachable range."""
    # With an [envelope] the range is where every declared payload can rest (each corner is a real plant).
    plants = cfg.mismatches(model.p) if model.p.envelope is not None else [Mismatch()]

    def ok(w: float) -> bool:
        return all(
            model.feasible(np.array(th), m)
            for th in ((w, 0.0), (-w, 0.0), (0.0, w), (0.0, -w))
            for m in plants
        )

    if ok(cfg.grid_half_width):
        return cfg.grid_half_width
    lo, hi = 0.0, cfg.grid_half_width
    while hi - lo > 1e-3:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return float(f"{lo:.3g}")


def reach_limit(model: ClosedLoopModel, cfg: SynthesisConfig, w: float) -> dict | None:
    """Why the joint's reach w = reach(model, cfg) stops short of cfg.grid_half_width, or None when it does
    not: the first of (±w, 0), (0, ±w) just beyond w (by the bisection's 1 mrad) where a plant of reach()
    cannot rest, {"theta": [θ₁, θ₂] rad, "reason": in the user's terms}."""
    if w >= cfg.grid_half_width:
        return None
    plants = cfg.mismatches(model.p) if model.p.envelope is not None else [Mismatch()]
    beyond = min(w + 1e-3, cfg.grid_half_width)
    for th in ((beyond, 0.0), (-beyond, 0.0), (0.0, beyond), (0.0, -beyond)):
        for m in plants:
            for col in model.column_candidates(np.array(th)):
                ts, why = model.rest_check(np.array(th), col, m)
                if ts is None:
                    return {"theta": [round(v, 6) for v in th], "reason": why}
    return None


def grid(model: ClosedLoopModel, cfg: SynthesisConfig) -> list[np.ndarray]:
    """The joint grid: cfg.grid_points² angles on [-w, w]² (w = reach()), without those where the rest
    tensions cannot be held inside the stroke window (they are not operating points)."""
    w = reach(model, cfg)
    axis = np.linspace(-w, w, cfg.grid_points)
    return [np.array([a, b]) for a in axis for b in axis if model.feasible(np.array([a, b]))]


def _on_subgrid(v: float, w: float, cfg: SynthesisConfig) -> bool:
    step = 2 * w / (cfg.grid_points - 1)
    k = round((v + w) / step)
    return k % 2 == 0


def coarse_points(points: list[np.ndarray], w: float, cfg: SynthesisConfig) -> list[np.ndarray]:
    """The points of grid() on every other line of it (half-width w): the search's first, coarse pass."""
    return [th for th in points if all(_on_subgrid(v, w, cfg) for v in th)]
