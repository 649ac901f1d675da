"""The gains that hold an arm: its segments' own, or scaled down until the coupled arm holds (coupled.py).

:func:`stabilise` keeps the segments' own gains when two things hold. With every segment on its tracking
set, the arm's radius is below 1. Every combination with a windup set grows, if at all, slower than e per
WINDUP_HORIZON = 1 s: ρ ≤ exp(dt / 1 s). Each axis switches on its own, at its error's first zero crossing,
so the windup set is a startup transient. Straight, arm3's windup arm grows at 0.12/s (ρ = 1.000124 at 1 kHz,
a 0.34 Hz mode), and arm3 tracks the circle with its own gains to 0.46 mm.

Otherwise it searches one scale per segment on C1's pole, s_k (k_p s², k_i s³, k_d s), and one on k_ps, κ_k.
Both are ≤ 1, so the gains only come down; the noise and large-signal criteria of tuning.py, which the
segment's own gains meet, are not checked again. Nelder-Mead from fixed starts minimises the radius of the
all-tracking arm (the operating one) while the all-windup arm stays within the bound. The best result that
passes in every combination is taken. An arm whose segments cannot hold together is refused, with the mode
that is left.

The segment's own fixed-base robust radius (tuning.py's criterion 2, over its grid and the ±20 % corners) is
reported beside it, not required. It certifies a base that does not exist in the arm, and it can conflict
with the coupled one. On arm_1_4 of seed 1, segment 3 holds alone at ±20 % only with C1's pole at ≥ 0.5 of
its synthesized value, while the arm holds only with it at about 0.2 or less.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import scipy.optimize

from .certificate import gain_sets
from .closed_loop import ClosedLoopModel
from .coupled import CoupledArm, SegmentGains
from .criteria import Evaluator, SynthesisConfig
from .loop_types import GainSet
from .operating import grid

SCALE_FLOOR = (0.05, 0.1)  # the search's bounds on s_k and κ_k: down only, so that the noise
SCALE_CEILING = (1.0, 1.0)  # and large-signal criteria the segment's own gains meet still hold
STARTS = (0.0, np.log(0.5), np.log(0.25))  # log s_k of the search's deterministic starts (κ_k = 1)
WINDUP_HORIZON = 1.0  # s: a combination with a windup set may grow by e per this, no faster
MAX_EVALUATIONS = 400  # per start


def scaled(g: GainSet, s: float, kappa: float) -> GainSet:
    """C1's pole times s (k_p s², k_i s³, k_d s), k_ps times κ; k_ω unchanged."""
    return replace(g, kps=g.kps * kappa, kp=g.kp * s * s, ki=g.ki * s**3, kd=g.kd * s)


@dataclass(frozen=True)
class Stabilised:
    """stabilise()'s answer: the gains to generate, the coupled radii of the segments' own gains and of
    these."""

    sets: tuple[SegmentGains, ...]
    tracking_alone: float  # the segments' own synthesized gains: the all-tracking arm ...
    windup_alone: float  # ... and every combination with a windup set
    tracking: float  # the gains returned, likewise
    windup: float
    scales: tuple[tuple[float, float], ...]  # (s_k, κ_k) per segment
    searched: int
    holds: bool
    mode: tuple = ()  # the least stable mode of the best found (CoupledArm.mode)
    fixed_base: tuple[float, ...] = ()  # each segment's own robust radius for the gains returned


def fixed_base_radius(
    model: ClosedLoopModel, sets: SegmentGains, cfg: SynthesisConfig = SynthesisConfig()
) -> float:
    """The segment's own robust radius (tuning.py's criterion 2) for both of its sets."""
    ev = Evaluator(model, grid(model, cfg), cfg)
    return max(ev.radius(sets.windup), ev.radius(sets.tracking))


def windup_bound(dt: float) -> float:
    """The radius a combination with a windup set may reach: growth slower than e per WINDUP_HORIZON."""
    return math.exp(dt / WINDUP_HORIZON)


def stabilise(arm: CoupledArm) -> Stabilised:
    """The arm's gains: its segments' own when they hold together, else the search of the module docstring."""
    own = tuple(SegmentGains(**gain_sets(p)) for p in arm.bundles)
    ones = tuple((1.0, 1.0) for _ in own)
    bound = windup_bound(arm.dt)
    t0, w0 = arm.radii(own)
    if t0 < 1 and w0 <= bound:
        return Stabilised(own, t0, w0, t0, w0, ones, 0, True, fixed_base=_fixed_base(arm, own))
    lo = np.log(np.array(SCALE_FLOOR * arm.n))
    bounds = list(zip(lo, np.log(np.array(SCALE_CEILING * arm.n)), strict=True))

    def sets_of(v: np.ndarray) -> tuple[SegmentGains, ...]:
        s, kappa = np.exp(v[0::2]), np.exp(v[1::2])
        return tuple(
            SegmentGains(scaled(o.windup, a, b), scaled(o.tracking, a, b))
            for o, a, b in zip(own, s, kappa, strict=True)
        )

    def objective(v: np.ndarray) -> float:
        sets = sets_of(v)
        try:
            windup, tracking = arm.radius([s.windup for s in sets]), arm.radius([s.tracking for s in sets])
        except (ValueError, np.linalg.LinAlgError):  # no rest state for these gains
            return np.inf
        return tracking if windup <= bound else max(windup - bound + 1, tracking)

    searched, found = 0, []
    for start in STARTS:
        v0 = np.zeros(2 * arm.n)
        v0[0::2] = start
        res = scipy.optimize.minimize(
            objective,
            v0,
            method="Nelder-Mead",
            bounds=bounds,
            options={"maxfev": MAX_EVALUATIONS, "xatol": 1e-3, "fatol": 1e-7},
        )
        searched += int(res.nfev)
        found.append((float(res.fun), tuple(res.x)))
    for _, v in sorted(found):
        sets = sets_of(np.array(v))
        t, w = arm.radii(sets)
        if t < 1 and w <= bound:
            scales = tuple((float(np.exp(v[2 * k])), float(np.exp(v[2 * k + 1]))) for k in range(arm.n))
            return Stabilised(sets, t0, w0, t, w, scales, searched, True, fixed_base=_fixed_base(arm, sets))
    best = sets_of(np.array(sorted(found)[0][1]))
    t, w = arm.radii(best)
    return Stabilised(own, t0, w0, t, w, ones, searched, False, arm.mode([s.tracking for s in best]))


def _fixed_base(arm: CoupledArm, sets: Sequence[SegmentGains]) -> tuple[float, ...]:
    return tuple(fixed_base_radius(m, g) for m, g in zip(arm.models, sets, strict=True))
