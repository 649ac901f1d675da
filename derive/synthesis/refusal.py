"""Why the synthesis (tuning.py) refused a design, in the user's terms: the binding constraint and which key
to move which way, one line.

A trial of the search is (k_ps, ω, robust radius or inf, the criterion that rejected it — "noise",
"transient", "equilibrium", "pretension" or "" —, windup ratio, ζ_m, C1's ζ): the candidate and its
configuration, so that each diagnosis below re-evaluates it exactly as the search did. The diagnoses:

- binding(): where the best refused candidate's largest eigenvalue sits (grid point, gain set, plant);
- small_signal(): whether the large-signal rule (criterion 4) excluded the candidates stable in the small;
- beyond_noise(): whether the noise bound (criterion 3) excluded the candidates that hold: the least command
  noise, as a multiple of the bound, among noise-rejected candidates whose robust spectral radius is below 1
  and that pass the large-signal rule. When one exists the joint is holdable and the noise bound is what
  binds, and the line says how to widen the bound (a faster drive, a larger current) or to need a smaller k_ps
  (stiffer strings), instead of blaming the follower. Such gains are admitted by the noise bound's second tier
  (tuning.py, criterion 3) up to 10 x the bound when the loop also holds with the drive at its
  noise-equivalent gain; a refusal that remains says which of the two stopped them."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ..model.plant_numbers import motor_angles_for_lengths
from ..params import Params
from .closed_loop import ClosedLoopModel
from .criteria import Evaluator, SynthesisConfig, command_noise, drive_capability, gain_sets, noise_limit

if TYPE_CHECKING:
    from .loop_types import AutoGains

Trial = tuple  # (kps, omega, radius, why, windup_ratio, motor_damping, c1_damping)
NOISE_TIERS = (10.0, 100.0)  # x the noise bound: the bands, nearest first, where beyond_noise() looks


def trial_cfg(cfg: SynthesisConfig, t: Trial) -> SynthesisConfig:
    """The configuration trial t was evaluated under."""
    return replace(cfg, windup_ratio=t[4], motor_damping=t[5], c1_damping=t[6])


def auto_cfg(cfg: SynthesisConfig, auto: AutoGains) -> SynthesisConfig:
    """The configuration of the search that found ``auto`` (an AutoGains)."""
    return replace(
        cfg, windup_ratio=auto.windup_ratio, motor_damping=auto.motor_damping, c1_damping=auto.c1_damping
    )


def no_operating_point(model: ClosedLoopModel, cfg: SynthesisConfig) -> str:
    """Why the joint cannot rest even at θ = 0, in the user's terms: the string and the stroke limit it
    breaks."""
    p = model.p
    s, lim = p.string, p.limits
    col = model.column_candidates(np.zeros(2))[0]
    f = model.rest_tensions(np.zeros(2), col)
    ls = (p.geometry.l1 + p.geometry.l2) - f / s.stiffness
    ts = motor_angles_for_lengths(p, ls)
    names = ("top", "left", "right")
    high = [n for n in range(3) if ts[n] > lim.motor_angle_max or ls[n] <= 0]
    if high:
        n = max(high, key=lambda k: f[k])
        return (
            f"the joint cannot hold its follower at theta = 0: the {names[n]} string needs {f[n]:.3g} N, "
            f"more than it reaches wound to limits.motor_angle_max = {lim.motor_angle_max:.4g} rad; raise "
            "string.stiffness or geometry.r, or lighten the follower or lower its centre of mass"
        )
    torque, hold = model.holding_torques(ts, f), p.motor.torque_constant * p.motor.max_current
    if np.all(ts >= lim.motor_angle_min) and np.any(torque > hold):
        n = int(np.argmax(torque))
        return (
            f"the joint cannot hold its follower at theta = 0: the {names[n]} string's {f[n]:.3g} N "
            f"back-drives its motor with {1e3 * torque[n]:.3g} mN m, more than motor.torque_constant x "
            f"motor.max_current = {1e3 * hold:.3g} mN m; raise motor.max_current, or lighten the follower or "
            "lower its centre of mass"
        )
    n = int(np.argmin(ts))
    return (
        f"the joint cannot rest at theta = 0: the {names[n]} string at {f[n]:.3g} N sits at a motor angle of "
        f"{ts[n]:.3g} rad, below limits.motor_angle_min = {lim.motor_angle_min:g} rad; lengthen "
        "string.unwound_length, or lower limits.motor_angle_min"
    )


def binding(model: ClosedLoopModel, points: list[np.ndarray], auto: AutoGains, cfg: SynthesisConfig) -> str:
    """Where the best refused candidate's largest eigenvalue sits: grid point, gain set, mismatch corner."""
    c = auto_cfg(cfg, auto)
    ev = Evaluator(model, points, c)
    sets = dict(zip(("windup", "tracking"), gain_sets(model.p, auto.kps, auto.omega, c), strict=True))
    worst, where = -1.0, ""
    for i, th in enumerate(points):
        for m in ev.mismatches:
            if not ev.feasible[(i, m)]:
                continue
            for name, g in sets.items():
                try:
                    r = model.spectral_radius(th, g, m)
                except (ValueError, np.linalg.LinAlgError):
                    continue
                if r > worst:
                    plant = (
                        f"payload x {m.payload:g}"
                        if m.mass is None
                        else f"follower {1e3 * m.mass:.4g} g"
                        + ("" if m.com_z is None else f" with its centre of mass at {1e3 * m.com_z:.3g} mm")
                    )
                    worst, where = (
                        r,
                        (
                            f"at theta = ({th[0]:.3g}, {th[1]:.3g}) rad, {name} gains, K_L x "
                            f"{m.stiffness:g}, {plant}"
                        ),
                    )
    return where


def _radius(ev: Evaluator, p: Params, t: Trial, cfg: SynthesisConfig, large_signal: bool = False) -> float:
    """Robust spectral radius of trial t's gain sets on ev's grid (inf without an equilibrium, or when
    ``large_signal`` and either set loses the release of criterion 4)."""
    sets = gain_sets(p, t[0], t[1], trial_cfg(cfg, t))
    try:
        if large_signal and not ev.large_signal_ok(*sets):
            return math.inf
        return max(ev.radius(g) for g in sets)
    except (ValueError, np.linalg.LinAlgError):
        return math.inf


def small_signal(
    model: ClosedLoopModel, points: list[np.ndarray], trials: list[Trial], cfg: SynthesisConfig, n: int = 12
) -> float:
    """The least robust spectral radius among (up to n) candidates the large-signal rule rejected: below 1
    when that rule binds, 1 or more when no candidate within the noise bound is stable even in the small."""
    ev = Evaluator(model, points, cfg)
    rejected = [t for t in trials if t[3] == "transient"]
    return min(
        (_radius(ev, model.p, t, cfg) for t in rejected[:: max(1, len(rejected) // n)][:n]), default=math.inf
    )


def beyond_noise(
    model: ClosedLoopModel,
    points: list[np.ndarray],
    coarse: list[np.ndarray],
    trials: list[Trial],
    cfg: SynthesisConfig,
    n: int = 24,
) -> tuple[float, Trial, float, bool] | None:
    """(command noise / bound, the trial, its robust spectral radius, whether it keeps the large-signal
    release) of the least-noise candidate the noise bound rejected that is stable in the small (robust radius
    < 1 on the grid), preferring one that also keeps the release (criterion 4); None when none is. Searched
    among the noise-rejected trials in the bands of NOISE_TIERS x the bound (the nearer first), ordered by
    their noise on the coarse grid (where the search evaluated it): in a band up to n evenly spread, then
    bisection between the first that holds and the pick before it; the noise reported is the full grid's."""
    p = model.p
    limit = noise_limit(p, cfg)

    def noise(t: Trial, pts: list[np.ndarray]) -> float:
        try:
            return command_noise(model, pts, gain_sets(p, t[0], t[1], trial_cfg(cfg, t))[1], cfg) / limit
        except (ValueError, np.linalg.LinAlgError):
            return math.inf

    scored = sorted(((noise(t, coarse), t) for t in trials if t[3] == "noise"), key=lambda a: (a[0], a[1][0]))
    ev = Evaluator(model, points, cfg)
    low = 0.0
    for tier in NOISE_TIERS:  # the nearer band first: the gain sets that hold lie in a narrow one
        found = _least_noise(ev, p, [t for r, t in scored if low < r <= tier], cfg, n)
        if found is not None:
            t, r, release = found
            return noise(t, points), t, r, release
        low = tier
    return None


def _least_noise(
    ev: Evaluator, p: Params, ranked: list[Trial], cfg: SynthesisConfig, n: int
) -> tuple[Trial, float, bool] | None:
    """beyond_noise()'s search in one band of noise: ranked in ascending noise."""
    if not ranked:
        return None
    seen: dict[int, tuple[float, bool]] = {}

    def check(k: int) -> tuple[float, bool]:
        if k not in seen:
            r = _radius(ev, p, ranked[k], cfg)
            seen[k] = (r, r < 1 and _radius(ev, p, ranked[k], cfg, large_signal=True) < 1)
        return seen[k]

    picks = sorted({round(k) for k in np.linspace(0, len(ranked) - 1, min(n, len(ranked)))})
    found = None
    for want_release in (True, False):
        prev = -1
        for k in picks:
            r, release = check(k)
            if r < 1 and (release or not want_release):
                lo, hi = prev, k  # the first pick that holds; bisect below it
                while hi - lo > 1:
                    mid = (lo + hi) // 2
                    r_mid, rel_mid = check(mid)
                    lo, hi = (lo, mid) if r_mid < 1 and (rel_mid or not want_release) else (mid, hi)
                found = hi
                break
            prev = k
        if found is not None:
            r, release = check(found)
            return ranked[found], r, release
    return None


def _shape(t: Trial) -> str:
    """The fallback's configuration of trial t, where it is not the two-parameter search's."""
    return (f", C1's zeta {t[6]:g}" if t[6] != 1 else "") + (f", zeta_m {t[5]:g}" if t[5] != 0.7 else "")


def _auto_trial(auto: AutoGains) -> Trial:
    return (
        auto.kps,
        auto.omega,
        auto.robust_radius,
        "",
        auto.windup_ratio,
        auto.motor_damping,
        auto.c1_damping,
    )


def noise_remedy(p: Params) -> str:
    """The keys that widen the noise bound (criterion 3), or that let a smaller k_ps hold the force loop."""
    mo = p.motor
    stiffer = (
        f"or declare a quieter joint-angle sensor (sensors.angle_noise, now {p.sensors.angle_noise:g} rad), "
        "or raise string.stiffness (the force loop then holds at a smaller k_ps)"
    )
    if p.control.output == "current":
        return f"raise motor.max_current (now {mo.max_current:g} A; the bound is a quarter of it), {stiffer}"
    drive = (
        "raise motor.max_current or lower motor.inertia"
        if mo.torque_constant * mo.max_current / mo.inertia < mo.max_acceleration
        else "raise motor.max_acceleration"
    )
    return (
        f"{drive} (a drive that follows a larger speed change per period), or lower control.rate, {stiffer}"
    )


def refusal(
    p: Params,
    auto: AutoGains,
    cfg: SynthesisConfig,
    where: str = "",
    small: float = math.inf,
    trials: list[Trial] | None = None,
    noisy: tuple[float, Trial, float, bool] | None = None,
    saturated: tuple | None = None,
) -> str:
    """The binding constraint of a refused design, in the user's terms (one line). trials: every trial of
    the search (auto.trials when None); noisy: beyond_noise()'s finding; saturated: the second tier's
    (AutoGains, N, robust radius with the drive at N) whose loop does not hold with the drive saturated."""
    trials = list(auto.trials if trials is None else trials)
    finite = [t for t in trials if math.isfinite(t[2])]
    why = {k: sum(t[3] == k for t in trials) for k in ("noise", "transient", "equilibrium")}
    unit = "rad/s" if p.control.output == "velocity" else "A"
    mo = p.motor
    held = ""
    second = (
        f"within {cfg.relaxed_noise_margin:g} x the bound, k_ps = {saturated[0].kps:.4g}, pole "
        f"{saturated[0].omega:.4g} rad/s{_shape(_auto_trial(saturated[0]))} saturate the drive on noise, and "
        f"at its noise-equivalent gain {saturated[1]:.3g} the loop does not hold (robust spectral radius "
        f"{saturated[2]:.5g})"
        if saturated
        else ""
    )
    if noisy is not None:
        ratio, t, r, release = noisy
        c_max, a_max = drive_capability(p)
        held = (
            f"gain sets {'that hold it' if release else 'stable in the small'} exist beyond the sensor-noise "
            f"bound (k_ps = {t[0]:.4g}, pole {t[1]:.4g} rad/s{_shape(t)}: robust spectral radius {r:.5g}, "
            f"but a motor-command noise {ratio:.3g} x the {noise_limit(p, cfg):.3g} {unit} the drive follows"
            + (
                ""
                if release
                else f", and they lose the startup hand-off: the drive's {c_max:g} {unit}"
                + (f", {a_max:.3g} {unit}/s" if a_max else "")
                + " are exceeded"
            )
            + (
                f"; beyond {cfg.relaxed_noise_margin:g} x it no gains are admitted"
                if ratio > cfg.relaxed_noise_margin
                else ""
            )
            + ")"
            + (f"; {second}" if second else "")
            + f"; {noise_remedy(p)}"
        )
    if finite:
        reach_ = min(t[2] for t in finite)
        growth = math.log(reach_) * p.control.rate
        head = (
            f"best robust spectral radius {reach_:.6g} >= 1, a mode growing at {growth:.3g} 1/s {where} "
            f"(k_ps = {auto.kps:g}, pole {auto.omega:g} rad/s{_shape(_auto_trial(auto))}, windup at "
            f"{auto.windup_ratio:g} x): no gain set within the sensor-noise bound holds "
        )
        if held:
            return (
                head
                + ("every corner of [envelope]" if p.envelope else f"the ±{cfg.mismatch:.0%} mismatch")
                + "; "
                + held
            )
        if second:
            return (
                head
                + ("every corner of [envelope]" if p.envelope else f"the ±{cfg.mismatch:.0%} mismatch")
                + "; "
                + second
                + f"; {noise_remedy(p)}"
            )
        return head + (
            (
                "every corner of [envelope]; narrow envelope.mass or envelope.com_z"
                + (
                    ""
                    if p.control.adapt
                    else ", or set control.adapt = true (the synthesis then holds each corner "
                    "with the adaptation's estimate converged to it)"
                )
            )
            if p.envelope
            else f"the ±{cfg.mismatch:.0%} stiffness x payload mismatch; lighten the follower or "
            "lower its centre of mass, or raise string.stiffness"
        )
    if why["noise"] == len(trials):
        return (
            "no candidate within the sensor-noise bound: the motor command's noise exceeds "
            f"{noise_limit(p, cfg):.3g} {unit} (what the drive follows in one period) for every gain set; "
            + (second if second else f"none within {cfg.relaxed_noise_margin:g} x it is stable")
            + f"; {noise_remedy(p)}"
        )
    if why["equilibrium"] >= max(why["noise"], why["transient"]):
        return (
            "the loop cannot hold the joint at rest on the grid under "
            + ("the [envelope]" if p.envelope else f"the ±{cfg.mismatch:.0%} mismatch")
            + " (tensions outside the stroke window); lengthen string.unwound_length or lower string.f_min"
        )
    if not small < 1:
        head = (
            "no gain set within the sensor-noise bound is stable even in the small (least robust spectral "
            f"radius {small:.4g}, a mode growing at {math.log(small) * p.control.rate:.3g} 1/s)"
        )
        if held:
            return head + "; " + held
        return (
            head
            + ": the "
            + (
                "force loop of C4 on a current-driven motor cannot hold this follower with these motors; use "
                'control.output = "velocity"'
                if p.control.output == "current"
                else f"velocity drive at {p.drive.velocity_bandwidth_hz:g} Hz cannot hold this "
                "follower; raise [drive] velocity_bandwidth_hz or control.rate"
            )
        )
    c_max, a_max = drive_capability(p)
    return (
        "every gain set within the noise bound loses the startup hand-off (criterion 4: the drive's "
        f"{c_max:g} {unit}"
        + (f", {a_max:.3g} {unit}/s" if a_max else "")
        + " are exceeded); "
        + (
            "raise motor.max_velocity or motor.max_current"
            if p.control.output == "velocity"
            else f"raise motor.max_current (now {mo.max_current:g} A)"
        )
    )
