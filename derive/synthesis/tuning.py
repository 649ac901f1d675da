"""Gain synthesis for ``control.gains = "auto"``: k_ps, k_ω and both C1 gain sets from the model.

Criteria (the design, stated once; the certificate reports the result):

1. Structure. C1's gains place the ideal torque-controlled joint's poles, θ̈ = u (what C2
   makes of the joint when C3 and C4 deliver the torque), at a triple real pole −ω: s³ + k_d s² + k_p s + k_i
   = (s + ω)³, so k_d = 3ω, k_p = 3ω², k_i = ω³. The windup set uses ω/2 (gentler while the joint finds its
   first zero crossing); when no set holds, the search is repeated with the windup pole at 0.7 ω and ω
   (WINDUP_RATIOS). In current mode C4's motor-rate term damps the motor on its string, about the rate the
   joint's motion asks for (ω_λ = −J_Λ θ̇ / h): k_ω = 2 ζ_m sqrt(k J) / K_t with ζ_m = 0.7 and k = K_L h (K_t
   k_ps + h) the stiffness the motor sees (h at f_min). Fallback, only when none of these holds (so a design
   that holds keeps its gains): C1's poles at (s + ω)(s² + 2ζωs + ω²), k_d = (1+2ζ)ω, k_p = (1+2ζ)ω², k_i =
   ω³, with ζ in FALLBACK_C1_DAMPING (ζ = 1 is the triple pole), and in current mode ζ_m in
   FALLBACK_MOTOR_DAMPING, windup set = tracking set; each configuration in turn searched as below, the first
   that holds gives the gains (as the windup ratios do). The k_ω reported (control.kw, the bundle's TSA_KW) is
   the one of the ζ_m evaluated. A design still refused is told its binding constraint (refusal.py): the noise
   bound when gain sets beyond it hold the loop, the large-signal rule, or the joint itself.
2. Robustness. For each candidate (k_ps, ω) the closed loop's discrete linearisation
   (closed_loop.py) is evaluated at every point of the joint grid (|θᵢ| ≤ reach(), the joint's own
   range up to 0.2 rad), for both gain sets, for the nominal plant and the four corners of ±20 % K_L
   × ±20 % payload (mass and inertia), or every corner of the file's [envelope]; (point, plant) pairs
   whose rest tensions lie outside the stroke window are excluded. Its robust spectral radius is the
   largest eigenvalue modulus over all of them.
3. Noise. The motor command's response to the sensor noise (the joint angle's declared as
   sensors.angle_noise, by default the harness's noisy IMU, 0.5 mrad; load cells 5 mN; std, combined
   as independent) must stay within what the drive can follow:
   in velocity mode the speed change it can make in one period at its current limit,
   min(α_s, K_t I_s / J) dt (5 rad/s for the paper's motor at 1 kHz: beyond it the drive
   saturates on noise and the loop is lost, which the harness shows); in current mode a
   quarter of I_s. A second tier, searched only when no gain set holds within that bound (so every
   design that holds in the first keeps its gains): up to SynthesisConfig.relaxed_noise_margin = 10 x
   the bound, where the drive does reach its limits on noise, provided the loop also holds with the
   drive at its noise-equivalent gain N (criteria.drive_noise_gain: the random-input describing function
   of its current and acceleration limits; the robust radius over the grid and the plants with the
   drive's current gain times N). The bound itself is conservative: of the 45 designs of the 200-design
   zoo (seed 1) it refused, the second tier gives 32 gains, 30 of which track `both` fault-free under the
   harness's noisy IMU and 5 mN load-cell noise; two lose the joint there, so the check is not a
   guarantee (docs/control.md, "Beyond the noise bound").
4. Large signals. Released from rest with the joint off its setpoint on both axes. Velocity mode, 0.005 rad
   off: the linearised loop's commands must stay within what the drive delivers, |c| ≤ ω_s and
   |Δc|/dt ≤ min(α_s, K_t I_s/J): beyond them the drive's PI winds up inside the drive, which the
   linearisation does not carry, and a loop that is stable in the small is lost in the large (measured in
   the harness: startup_offset diverged at k_ps = 579 without this rule). Current mode: the clamp at I_s is
   the drive's only limit, so it is simulated: the linearised loop with its commands clamped must keep the
   joint within 2 x the offset, released 0.005 rad off and 0.03 rad off (the startup the harness runs hands
   the joint over at (0.03, -0.02) rad; with the small release alone, 9 designs of the 200-design zoo got
   gains that lose it). The velocity rule at 0.03 rad refused designs that hold it. Checked against the
   harness by validate/experiments/release_rule.py (docs/control.md). The 0.03 rad release, the strings at
   the setpoint's rest lengths, stands for C1's spring stepping in at the hand-off. Where it admits nothing
   and a soft start (control.soft_start) fades the spring in, a last tier models the startup as the bundle
   runs it instead (release.handoff: held start, windup set faded in, tracking set from the first zero
   crossing); it is the last tier, not the rule, because as the rule it admitted gains that lose the startup
   where the proxy's hold (docs/control.md). And the pretension must finish
   (current mode): the coarse grid of k_ps starts at cfg.pretension_margin x the least k_ps with which C4's
   P loop winds each string to within PRETENSION_TOL f_min of its target against the motor's holding
   torque (Evaluator.pretension_kps), and no candidate below it is admitted: below, the loop never starts.
5. Choice. Among candidates within the noise and large-signal bounds, the least robust spectral radius (the
   fastest slowest mode under mismatch); log grids over k_ps and ω, then a finer grid around
   the best. Deterministic: fixed grids, no random starts, ties to the smaller k_ps.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace

import casadi as ca
import numpy as np

from ..constants import soft_start_steps
from ..params import Gains, Params
from .closed_loop import ClosedLoopModel, GainSet
from .criteria import (
    Evaluator,
    SynthesisConfig,
    gain_sets,
    rate_gain,
    wound_transmission,
)
from .loop_types import AutoGains
from .operating import MIN_REACH, coarse_points, grid, reach
from .refusal import beyond_noise, binding, no_operating_point, refusal, small_signal


def kps_range(p: Params) -> tuple[float, float]:
    """The k_ps search range: force-loop bandwidths K_L h k_ps from 1 rad/s to 10 x the control
    rate in velocity mode; in current mode the stiffness K_t k_ps K_L h from 1 to 10^5 x the
    string's own K_L h^2 (the motor-rate term k_ω damps the stiffer loops)."""
    h, kl = wound_transmission(p), p.string.stiffness
    if p.control.output == "velocity":
        return 1.0 / (kl * h), 10 * p.control.rate / (kl * h)
    return h / p.motor.torque_constant, 1e5 * h / p.motor.torque_constant


def synthesize(
    p: Params,
    functions: Mapping[str, ca.Function],
    cfg: SynthesisConfig = SynthesisConfig(),
    progress: Callable[[], None] | None = None,
) -> AutoGains:
    """The gains of the module docstring's criteria for parameter file p. When no gain set holds with
    the windup set at cfg.windup_ratio x ω, the search is repeated with the larger ratios of
    WINDUP_RATIOS (a heavy or top-heavy follower needs a windup pole fast enough for its gravity
    gradient under the payload mismatch, while the sensor noise caps the tracking ω); when none of
    them holds either, under each of fallback_configs() in turn (C1's ζ and, in current mode, ζ_m:
    criterion 1); the first configuration that holds gives the gains. When none holds within the noise bound,
    the same configurations in the same order under its second tier (criterion 3, _second_tier). When a
    current-mode file with a soft start gets no gains under the hand-off proxy of criterion 4, all of that
    again with the hand-off modelled as the bundle runs it (SynthesisConfig.handoff_rule, release.handoff):
    the proxy's gains, where it admits any, are kept."""
    model = ClosedLoopModel(p, functions)
    points = grid(model, cfg)
    if not points or reach(model, cfg) < MIN_REACH:
        raise NoOperatingPoint(no_operating_point(model, cfg))
    auto = _tiers(p, model, points, cfg, progress)
    if auto.robust_radius < 1 or p.control.output != "current" or soft_start_steps(p) == 0:
        return auto
    return _tiers(p, model, points, replace(cfg, handoff_rule=True), progress)


def _tiers(
    p: Params,
    model: ClosedLoopModel,
    points: list[np.ndarray],
    cfg: SynthesisConfig,
    progress: Callable[[], None] | None,
) -> AutoGains:
    """synthesize's search under cfg: the holding gains, or the best candidate with the refusal's line."""
    best: AutoGains | None = None
    trials: list = []
    ratios = [
        replace(cfg, windup_ratio=r)
        for r in (cfg.windup_ratio, *[r for r in WINDUP_RATIOS if r > cfg.windup_ratio])
    ]
    configs = ratios + fallback_configs(p, cfg)
    for c in configs:
        auto = _search(p, model, points, c, progress)
        trials += auto.trials
        if best is None or auto.robust_radius < best.robust_radius:
            best = auto
        if auto.robust_radius < 1:
            return auto
    saturated = None
    for c in configs:  # the second tier of criterion 3 (the drive saturating on noise), in the same order
        found = _search(p, model, points, replace(c, noise_margin=cfg.relaxed_noise_margin), progress).trials
        second, failed = _second_tier(p, model, points, found, cfg)
        if second is not None:
            return second
        saturated = saturated or failed
    w = reach(model, cfg)
    coarse = coarse_points(points, w, cfg)
    assert best is not None  # configs is never empty
    line = refusal(
        p,
        best,
        cfg,
        binding(model, points, best, cfg),
        small_signal(model, points, trials, cfg),
        trials,
        beyond_noise(model, points, coarse, trials, cfg),
        saturated,
    )
    return replace(best, limit=_noting_pretension(line, trials))


def _noting_pretension(line: str, trials: Sequence) -> str:
    """A refusal's line with what the pretension rule (criterion 4, current mode) excluded, if anything."""
    stalled = [t[0] for t in trials if t[3] == "pretension"]
    if stalled and len(stalled) == len(trials):
        return (
            f"no k_ps the search tries (up to {max(stalled):.4g} A/N) finishes the pretension: C4's force "
            "loop stalls short of its target against the motors' holding torque; raise "
            "motor.torque_constant or lower string.f_min"
        )
    if not stalled:
        return line
    return (
        f"{line}; gain sets with k_ps up to {max(stalled):.4g} A/N were not admitted: their pretension "
        "cannot finish (C4's force loop stalls short of its target against the motors' holding torque; "
        "a larger motor.torque_constant lowers that bound)"
    )


def _second_tier(
    p: Params,
    model: ClosedLoopModel,
    points: list[np.ndarray],
    trials: Sequence,
    cfg: SynthesisConfig,
    n: int = 16,
) -> tuple[AutoGains | None, tuple | None]:
    """(the gains, None), or (None, the least-radius candidate's (AutoGains, N, radius at N)) when none holds:
    the second tier's candidates stable in the small (robust radius < 1, within the large-signal rule), in
    ascending radius, up to n of them evenly spread, checked on the whole grid and with the drive at its
    noise-equivalent gain N (criteria.drive_noise_gain); the first that holds both gives the gains."""
    ranked = sorted((t for t in trials if t[2] < 1), key=lambda t: (t[2], t[0]))
    first = None
    ev = Evaluator(
        model, points, replace(cfg, noise_margin=cfg.relaxed_noise_margin)
    )  # of the grid, not the candidate
    for k in sorted({round(i) for i in np.linspace(0, len(ranked) - 1, min(n, len(ranked)))}):
        t = ranked[k]
        c = replace(ev.cfg, windup_ratio=t[4], motor_damping=t[5], c1_damping=t[6])
        kps, omega = float(f"{t[0]:.4g}"), float(f"{t[1]:.4g}")
        windup, tracking = gain_sets(p, kps, omega, c)
        r, _ = _evaluate(ev, windup, tracking)
        if not r < 1:
            continue
        n_drive, r_n = ev.saturated_radius(windup, tracking)
        auto = AutoGains(
            kps,
            round(rate_gain(p, kps, c.motor_damping), 9),
            Gains(windup.kp, windup.ki, windup.kd),
            Gains(tracking.kp, tracking.ki, tracking.kd),
            omega,
            r,
            len(trials),
            "",
            (),
            c.windup_ratio,
            c.motor_damping,
            c.c1_damping,
            c.noise_margin,
            round(n_drive, 9),
        )
        if r_n < 1:
            return auto, None
        first = first or (auto, n_drive, r_n)
    return None, first


def fallback_configs(p: Params, cfg: SynthesisConfig) -> list[SynthesisConfig]:
    """The configurations of the fallback search (criterion 1), in the order tried, all with the windup set
    equal to the tracking set (the last of WINDUP_RATIOS): C1's ζ in FALLBACK_C1_DAMPING, under each in
    current mode ζ_m in FALLBACK_MOTOR_DAMPING (velocity mode has no motor-rate term: ζ_m stays)."""
    zms = FALLBACK_MOTOR_DAMPING if p.control.output == "current" else (cfg.motor_damping,)
    return [
        replace(cfg, windup_ratio=WINDUP_RATIOS[-1], motor_damping=zm, c1_damping=zc)
        for zc in FALLBACK_C1_DAMPING
        for zm in zms
    ]


WINDUP_RATIOS = (0.7, 1.0)
# The fallback's grid, measured on the zoo designs the two-parameter search refused (issue 27): a lightly
# damped motor-rate term (ζ_m 0.15-0.5; 0.7 and above never held one) with C1's pair split (ζ 2-3) held two of
# them (robust radius 0.998-0.9999 where the triple pole at ζ_m = 0.7 gave 1.007-1.014); ζ = 0.6 and 4 held
# none better.
FALLBACK_MOTOR_DAMPING = (0.3, 0.15, 0.5)  # in the order tried: the best of the measured first
FALLBACK_C1_DAMPING = (2.0, 3.0)


def _ceil_digits(x: float, digits: int = 4) -> float:
    """x rounded up to ``digits`` significant digits (x itself when not positive)."""
    if not x > 0:
        return x
    unit = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return float(f"{math.ceil(x / unit - 1e-9) * unit:.{digits}g}")


class NoOperatingPoint(ValueError):
    """Not one grid point where the joint can rest with its strings inside the stroke window."""


def _evaluate(ev: Evaluator, windup: GainSet, tracking: GainSet) -> tuple[float, str]:
    """(robust spectral radius or inf, the criterion that rejected the pair: pretension, noise, transient,
    equilibrium)."""
    if tracking.kps < ev.pretension_kps:
        return math.inf, "pretension"
    try:
        if not ev.noise_ok(tracking):
            return math.inf, "noise"
        if not ev.large_signal_ok(windup, tracking):
            return math.inf, "transient"
        return max(ev.radius(tracking), ev.radius(windup)), ""
    except (ValueError, np.linalg.LinAlgError):  # no equilibrium: the loop cannot hold a point
        return math.inf, "equilibrium"


def _search(
    p: Params,
    model: ClosedLoopModel,
    points: list[np.ndarray],
    cfg: SynthesisConfig,
    progress: Callable[[], None] | None,
) -> AutoGains:
    """Criterion 5 under configuration cfg: the coarse (k_ps, ω) grid, then the fine grid around its best."""
    ev = Evaluator(model, points, cfg)
    # The coarse search looks at every other grid point (corners, edge midpoints, centre); the fine
    # search and the result at all of them.
    w = reach(model, cfg)
    coarse = Evaluator(model, coarse_points(points, w, cfg), cfg)
    trials = []

    def score(kps: float, omega: float, ev: Evaluator = ev) -> float:
        r, why = _evaluate(ev, *gain_sets(p, kps, omega, cfg))
        trials.append((kps, omega, r, why, cfg.windup_ratio, cfg.motor_damping, cfg.c1_damping))
        if progress:
            progress()
        return r

    lo, hi = kps_range(p)
    # below it the pretension cannot finish (criterion 4); rounded up as the result is (to 4 digits)
    lo = min(max(lo, _ceil_digits(ev.pretension_kps)), hi)
    kps_axis = np.geomspace(lo, hi, cfg.coarse_steps)
    om_axis = np.geomspace(*cfg.omega_range, cfg.coarse_steps)
    coarse_best = min(
        ((score(k, w_, coarse), k, w_) for k in kps_axis for w_ in om_axis), key=lambda t: (t[0], t[1])
    )
    best = (score(coarse_best[1], coarse_best[2]), coarse_best[1], coarse_best[2])
    step_k = (hi / lo) ** (1 / (cfg.coarse_steps - 1))
    step_w = (cfg.omega_range[1] / cfg.omega_range[0]) ** (1 / (cfg.coarse_steps - 1))
    if math.isfinite(best[0]):
        fine = [
            (score(best[1] * step_k**a, best[2] * step_w**b), best[1] * step_k**a, best[2] * step_w**b)
            for a in np.linspace(-1, 1, cfg.fine_steps)
            for b in np.linspace(-1, 1, cfg.fine_steps)
        ]
        best = min([best] + fine, key=lambda t: (t[0], t[1]))
    r, kps, omega = best
    kps, omega = float(f"{kps:.4g}"), float(f"{omega:.4g}")  # numbers a person can pin in a file
    windup, tracking = gain_sets(p, kps, omega, cfg)
    r, _ = _evaluate(ev, windup, tracking)
    # k_ω is the one the synthesis evaluated (ζ_m of this configuration): it reaches the bundle as control.kw.
    return AutoGains(
        kps,
        round(rate_gain(p, kps, cfg.motor_damping), 9),
        Gains(windup.kp, windup.ki, windup.kd),
        Gains(tracking.kp, tracking.ki, tracking.kd),
        omega,
        r,
        len(trials),
        "",
        tuple(trials),
        cfg.windup_ratio,
        cfg.motor_damping,
        cfg.c1_damping,
    )
