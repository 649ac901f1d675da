"""Gain synthesis for ``control.gains = "auto"``: k_ps, k_ω and both C1 gain sets from the model.

Criteria (the design, stated once; the certificate reports the result):

1. Structure. C1's gains place the ideal torque-controlled joint's poles, θ̈ = u (what C2
   makes of the joint when C3 and C4 deliver the torque), at a triple real pole −ω:
   s³ + k_d s² + k_p s + k_i = (s + ω)³, so k_d = 3ω, k_p = 3ω², k_i = ω³. The windup set
   uses ω/2 (gentler while the joint finds its first zero crossing); when no set holds, the search
   is repeated with the windup pole at 0.7 ω and ω (WINDUP_RATIOS) before refusing. In current mode C4's
   motor-rate term damps the motor on its string, about the rate the joint's motion asks for
   (ω_λ = −J_Λ θ̇ / h): k_ω = 2 ζ_m sqrt(k J) / K_t with ζ_m = 0.7 and k = K_L h (K_t k_ps + h)
   the stiffness the motor sees (h at f_min).
2. Robustness. For each candidate (k_ps, ω) the closed loop's discrete linearisation
   (closed_loop.py) is evaluated at every point of the joint grid (|θᵢ| ≤ reach(), the joint's own
   range up to 0.2 rad), for both gain sets, for the nominal plant and the four corners of ±20 % K_L
   × ±20 % payload (mass and inertia), or every corner of the file's [envelope]; (point, plant) pairs
   whose rest tensions lie outside the stroke window are excluded. Its robust spectral radius is the
   largest eigenvalue modulus over all of them.
3. Noise. The motor command's response to the harness's noisy sensors (joint angle 0.5 mrad,
   load cells 5 mN, std; combined as independent) must stay within what the drive can follow:
   in velocity mode the speed change it can make in one period at its current limit,
   min(α_s, K_t I_s / J) dt (5 rad/s for the paper's motor at 1 kHz: beyond it the drive
   saturates on noise and the loop is lost, which the harness shows); in current mode a
   quarter of I_s.
4. Large signals. Released from rest with the joint 0.005 rad off its setpoint on both axes (a
   startup hand-off). Velocity mode: the linearised loop's commands must stay within what the
   drive delivers, |c| ≤ ω_s and |Δc|/dt ≤ min(α_s, K_t I_s/J): beyond them the drive's PI
   winds up inside the drive, which the linearisation does not carry, and a loop that is stable
   in the small is lost in the large (measured in the harness: startup_offset diverged at
   k_ps = 579 without this rule). Current mode: the clamp at I_s is the drive's only limit, so
   it is simulated: the linearised loop with its commands clamped must keep the joint within
   2 x the offset. Checked in the harness on params/paper_simulation.toml, 16 (k_ps, ω) pairs
   on 3–40 A/N x 20–100 rad/s: every pair it rejects that is stable in the small (k_ps = 15,
   ω = 34; k_ps = 40, ω = 20, 34, 60) loses the current-mode startup_offset (17–46 deg), every
   pair it admits holds it; the unclamped bound |c| ≤ I_s rejected all 16.
5. Choice. Among candidates within the noise and large-signal bounds, the least robust spectral radius (the
   fastest slowest mode under mismatch); log grids over k_ps and ω, then a finer grid around
   the best. Deterministic: fixed grids, no random starts, ties to the smaller k_ps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..params import Gains, Params
from ..model.plant_numbers import motor_angles_for_lengths
from .closed_loop import ClosedLoopModel, GainSet, Mismatch
from .criteria import (Evaluator, SynthesisConfig, command_noise, drive_capability, gain_sets, noise_limit,  # noqa: F401
                       pid_from_pole, rate_gain, wound_transmission)


@dataclass(frozen=True)
class AutoGains:
    kps: float
    kw: float
    windup: Gains
    tracking: Gains
    omega: float
    robust_radius: float
    searched: int
    limit: str = ""
    trials: tuple = field(default=(), repr=False)
    windup_ratio: float = 0.5


def kps_range(p: Params) -> tuple[float, float]:
    """The k_ps search range: force-loop bandwidths K_L h k_ps from 1 rad/s to 10 x the control
    rate in velocity mode; in current mode the stiffness K_t k_ps K_L h from 1 to 10^5 x the
    string's own K_L h^2 (the motor-rate term k_ω damps the stiffer loops)."""
    h, kl = wound_transmission(p), p.string.stiffness
    if p.control.output == "velocity":
        return 1.0 / (kl * h), 10 * p.control.rate / (kl * h)
    return h / p.motor.torque_constant, 1e5 * h / p.motor.torque_constant


def reach(model: ClosedLoopModel, cfg: SynthesisConfig) -> float:
    """The grid's half-width w: cfg.grid_half_width, or less when the joint cannot rest that far along
    an axis. The largest w ≤ cfg.grid_half_width (bisection to 1 mrad) at which the nominal plant (and every
    corner of an [envelope]) holds its rest tensions inside the stroke window at (±w, 0) and (0, ±w): the
    joint's own reachable range."""
    # With an [envelope] the range is where every declared payload can rest (each corner is a real plant).
    plants = cfg.mismatches(model.p) if model.p.envelope is not None else [Mismatch()]

    def ok(w: float) -> bool:
        return all(model.feasible(np.array(th), m) for th in ((w, 0.0), (-w, 0.0), (0.0, w), (0.0, -w)) for m in plants)

    if ok(cfg.grid_half_width):
        return cfg.grid_half_width
    lo, hi = 0.0, cfg.grid_half_width
    while hi - lo > 1e-3:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return float(f"{lo:.3g}")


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


def synthesize(p: Params, functions, cfg: SynthesisConfig = SynthesisConfig(), progress=None) -> AutoGains:
    """The gains of the module docstring's criteria for parameter file p. When no gain set holds with
    the windup set at cfg.windup_ratio x ω, the search is repeated with the larger ratios of
    WINDUP_RATIOS (a heavy or top-heavy follower needs a windup pole fast enough for its gravity
    gradient under the payload mismatch, while the sensor noise caps the tracking ω)."""
    model = ClosedLoopModel(p, functions)
    points = grid(model, cfg)
    if not points or reach(model, cfg) < MIN_REACH:
        raise NoOperatingPoint(no_operating_point(model, cfg))
    best = None
    for ratio in (cfg.windup_ratio, *[r for r in WINDUP_RATIOS if r > cfg.windup_ratio]):
        auto = _search(p, model, points, replace(cfg, windup_ratio=ratio), progress)
        if best is None or auto.robust_radius < best.robust_radius:
            best = auto
        if auto.robust_radius < 1:
            return auto
    return replace(best, limit=refusal(p, best, cfg, binding(model, points, best, cfg),
                                       small_signal(model, points, best, cfg)))


WINDUP_RATIOS = (0.7, 1.0)
MIN_REACH = 1e-3      # rad: a joint that cannot rest 1 mrad off centre has no operating range to tune for


class NoOperatingPoint(ValueError):
    """Not one grid point where the joint can rest with its strings inside the stroke window."""


def no_operating_point(model: ClosedLoopModel, cfg: SynthesisConfig) -> str:
    """Why the joint cannot rest even at θ = 0, in the user's terms: the string and the stroke limit it breaks."""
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
        return (f"the joint cannot hold its follower at theta = 0: the {names[n]} string needs {f[n]:.3g} N, more "
                f"than it reaches wound to limits.motor_angle_max = {lim.motor_angle_max:.4g} rad; raise "
                f"string.stiffness or geometry.r, or lighten the follower or lower its centre of mass")
    n = int(np.argmin(ts))
    return (f"the joint cannot rest at theta = 0: the {names[n]} string at {f[n]:.3g} N sits at a motor angle of "
            f"{ts[n]:.3g} rad, below limits.motor_angle_min = {lim.motor_angle_min:g} rad; lengthen "
            f"string.unwound_length, or lower limits.motor_angle_min")


def _evaluate(ev: Evaluator, windup: GainSet, tracking: GainSet) -> tuple[float, str]:
    """(robust spectral radius or inf, the criterion that rejected the pair: noise, transient, equilibrium)."""
    try:
        if not ev.noise_ok(tracking):
            return math.inf, "noise"
        if not (ev.transient_ok(tracking) and ev.transient_ok(windup)):
            return math.inf, "transient"
        return max(ev.radius(tracking), ev.radius(windup)), ""
    except (ValueError, np.linalg.LinAlgError):         # no equilibrium: the loop cannot hold a point
        return math.inf, "equilibrium"


def _search(p: Params, model: ClosedLoopModel, points: list[np.ndarray], cfg: SynthesisConfig, progress) -> AutoGains:
    ev = Evaluator(model, points, cfg)
    # The coarse search looks at every other grid point (corners, edge midpoints, centre); the fine
    # search and the result at all of them.
    w = reach(model, cfg)
    coarse = Evaluator(model, [th for th in points if all(_on_subgrid(v, w, cfg) for v in th)], cfg)
    trials = []

    def score(kps: float, omega: float, ev: Evaluator = ev) -> float:
        r, why = _evaluate(ev, *gain_sets(p, kps, omega, cfg))
        trials.append((kps, omega, r, why))
        if progress:
            progress()
        return r

    lo, hi = kps_range(p)
    kps_axis = np.geomspace(lo, hi, cfg.coarse_steps)
    om_axis = np.geomspace(*cfg.omega_range, cfg.coarse_steps)
    coarse_best = min(((score(k, w_, coarse), k, w_) for k in kps_axis for w_ in om_axis), key=lambda t: (t[0], t[1]))
    best = (score(coarse_best[1], coarse_best[2]), coarse_best[1], coarse_best[2])
    step_k = (hi / lo) ** (1 / (cfg.coarse_steps - 1))
    step_w = (cfg.omega_range[1] / cfg.omega_range[0]) ** (1 / (cfg.coarse_steps - 1))
    if math.isfinite(best[0]):
        fine = [(score(best[1] * step_k**a, best[2] * step_w**b), best[1] * step_k**a, best[2] * step_w**b)
                for a in np.linspace(-1, 1, cfg.fine_steps) for b in np.linspace(-1, 1, cfg.fine_steps)]
        best = min([best] + fine, key=lambda t: (t[0], t[1]))
    r, kps, omega = best
    kps, omega = float(f"{kps:.4g}"), float(f"{omega:.4g}")     # numbers a person can pin in a file
    windup, tracking = gain_sets(p, kps, omega, cfg)
    r, _ = _evaluate(ev, windup, tracking)
    return AutoGains(kps, round(rate_gain(p, kps, cfg.motor_damping), 9),
                     Gains(windup.kp, windup.ki, windup.kd), Gains(tracking.kp, tracking.ki, tracking.kd),
                     omega, r, len(trials), "", tuple(trials), cfg.windup_ratio)


def binding(model: ClosedLoopModel, points: list[np.ndarray], auto: AutoGains, cfg: SynthesisConfig) -> str:
    """Where the best refused candidate's largest eigenvalue sits: grid point, gain set, mismatch corner."""
    ev = Evaluator(model, points, replace(cfg, windup_ratio=auto.windup_ratio))
    sets = dict(zip(("windup", "tracking"), gain_sets(model.p, auto.kps, auto.omega, replace(cfg, windup_ratio=auto.windup_ratio))))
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
                    plant = (f"payload x {m.payload:g}" if m.mass is None else
                             f"follower {1e3 * m.mass:.4g} g with its centre of mass at {1e3 * m.com_z:.3g} mm")
                    worst, where = r, (f"at theta = ({th[0]:.3g}, {th[1]:.3g}) rad, {name} gains, K_L x {m.stiffness:g}, "
                                       f"{plant}")
    return where


def small_signal(model: ClosedLoopModel, points: list[np.ndarray], auto: AutoGains, cfg: SynthesisConfig,
                 n: int = 12) -> float:
    """The least robust spectral radius among (up to n) candidates the large-signal rule rejected: below 1
    when that rule binds, 1 or more when no candidate within the noise bound is stable even in the small."""
    ev = Evaluator(model, points, replace(cfg, windup_ratio=auto.windup_ratio))
    rejected = [t for t in auto.trials if t[3] == "transient"]
    best = math.inf
    for t in rejected[:: max(1, len(rejected) // n)][:n]:
        try:
            best = min(best, max(ev.radius(g) for g in gain_sets(model.p, t[0], t[1], ev.cfg)))
        except (ValueError, np.linalg.LinAlgError):
            continue
    return best


def refusal(p: Params, auto: AutoGains, cfg: SynthesisConfig, where: str = "", small: float = math.inf) -> str:
    """The binding constraint of a refused design, in the user's terms (one line)."""
    trials = auto.trials
    finite = [t for t in trials if math.isfinite(t[2])]
    why = {k: sum(t[3] == k for t in trials) for k in ("noise", "transient", "equilibrium")}
    unit = "rad/s" if p.control.output == "velocity" else "A"
    mo = p.motor
    if finite:
        reach_ = min(t[2] for t in finite)
        growth = math.log(reach_) * p.control.rate
        return (f"best robust spectral radius {reach_:.6g} >= 1, a mode growing at {growth:.3g} 1/s {where} "
                f"(k_ps = {auto.kps:g}, pole {auto.omega:g} rad/s, windup at {auto.windup_ratio:g} x): no gain set "
                f"within the sensor-noise bound holds "
                + (("every corner of [envelope]; narrow envelope.mass or envelope.com_z"
                    + ("" if p.control.adapt else ", or set control.adapt = true (the synthesis then holds each corner "
                       "with the adaptation's estimate converged to it)")) if p.envelope else
                   f"the ±{cfg.mismatch:.0%} stiffness x payload mismatch; lighten the follower or lower its centre "
                   "of mass, or raise string.stiffness"))
    if why["noise"] == len(trials):
        return (f"no candidate within the sensor-noise bound: the motor command's noise exceeds "
                f"{noise_limit(p, cfg):.3g} {unit} (what the drive follows in one period) for every gain set; "
                + ("raise motor.max_current or lower motor.inertia (faster drive), or lower control.rate"
                   if p.control.output == "velocity" else "raise motor.max_current"))
    if why["equilibrium"] >= max(why["noise"], why["transient"]):
        return (f"the loop cannot hold the joint at rest on the grid under "
                + ("the [envelope]" if p.envelope else f"the ±{cfg.mismatch:.0%} mismatch")
                + " (tensions outside the stroke window); lengthen string.unwound_length or lower string.f_min")
    if not small < 1:
        return (f"no gain set within the sensor-noise bound is stable even in the small (least robust spectral radius "
                f"{small:.4g}, a mode growing at {math.log(small) * p.control.rate:.3g} 1/s): the "
                + ('force loop of C4 on a current-driven motor cannot hold this follower with these motors; use '
                   'control.output = "velocity"' if p.control.output == "current" else
                   f"velocity drive at {p.drive.velocity_bandwidth_hz:g} Hz cannot hold this follower; raise "
                   f"[drive] velocity_bandwidth_hz or control.rate"))
    c_max, a_max = drive_capability(p)
    return (f"every gain set within the noise bound loses the startup hand-off (criterion 4: the drive's "
            f"{c_max:g} {unit}" + (f", {a_max:.3g} {unit}/s" if a_max else "") + " are exceeded); "
            + ("raise motor.max_velocity or motor.max_current" if p.control.output == "velocity"
               else f"raise motor.max_current (now {mo.max_current:g} A)"))
