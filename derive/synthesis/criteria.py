"""The synthesis's criteria (derive/synthesis/tuning.py's docstring states them): the fixed choices, C1's
gains from a pole, the current-mode rate gain, the drive's capability and the command-noise bound, and the
evaluator of a candidate's robust spectral radius over the grid and the plants the gains must hold."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..constants import PRETENSION_TOL, soft_start_steps
from ..model.plant_numbers import drive_gains
from ..params import Gains, Params
from .closed_loop import ClosedLoopModel, GainSet, Mismatch, NoEquilibrium
from .release import handoff, transient


@dataclass(frozen=True)
class SynthesisConfig:
    """The synthesis's fixed choices (see the module docstring)."""

    grid_half_width: float = 0.2  # rad: the joint grid spans [-w, w]^2 ...
    grid_points: int = 5  # ... with this many points per axis
    mismatch: float = 0.2  # ±20 % K_L and payload
    force_noise: float = 5e-3  # N, std (the joint angle's: the file's sensors.angle_noise)
    current_noise_fraction: float = 0.25  # of I_s (current mode)
    transient_offset: float = 0.005  # rad on each axis: the large-signal release (criterion 4)
    transient_steps: int = 1000  # periods simulated
    transient_bound: float = 2.0  # current mode: |θ − θ₀| stays within this x the offset
    # current mode, the startup's hand-off (criterion 4, Evaluator.release_ok): the joint released this far
    # off on each axis (the harness's startups hand it over at (0.03, -0.02) rad) ...
    release_offset: float = 0.03
    release_bound: float = 2.0  # ... keeps |θ − θ₀| within this x the offset
    # ... with a soft start: released as the bundle hands over (release.handoff) instead of by the proxy
    # (tuning.synthesize's last tier, where the proxy admits nothing)
    handoff_rule: bool = False
    pretension_margin: float = 1.25  # x the least k_ps whose pretension finishes (current mode): its stall
    # then lies within 0.8 of the tolerance
    windup_ratio: float = 0.5  # windup omega / tracking omega
    motor_damping: float = 0.7  # zeta_m of the current-mode rate term
    c1_damping: float = 1.0  # zeta of C1's pole pair, (s + ω)(s² + 2ζωs + ω²): 1 = the triple pole
    omega_range: tuple[float, float] = (3.0, 300.0)  # rad/s, C1's triple pole
    coarse_steps: int = 13  # per axis of the coarse grid (log-spaced)
    fine_steps: int = 7  # per axis of the fine grid around the best
    noise_margin: float = 1.0  # x the noise bound a candidate's command noise may reach (criterion 3) ...
    relaxed_noise_margin: float = (
        10.0  # ... and in the second tier, when nothing holds within the bound itself
    )

    def mismatches(self, p: Params | None = None) -> list[Mismatch]:
        """The plants the gains must hold: the nominal and the corners of ±mismatch K_L x payload, or, with
        an [envelope], every corner of its stiffness_scale x mass x com_z."""
        if p is not None and p.envelope is not None:
            env = p.envelope
            if p.control.adapt:  # C2 at each plant's own follower: the estimate converged to it
                return [Mismatch(adapted=True)] + [
                    Mismatch(k, mass=m, com_z=c, adapted=True)
                    for k in env.stiffness_scale
                    for m in env.mass
                    for c in env.com_z
                ]
            return [Mismatch()] + [
                Mismatch(k, mass=m, com_z=c) for k in env.stiffness_scale for m in env.mass for c in env.com_z
            ]
        d = self.mismatch
        return [Mismatch()] + [Mismatch(1 + a, 1 + b) for a in (-d, d) for b in (-d, d)]


def pid_from_pole(omega: float, zeta: float = 1.0) -> Gains:
    """C1 gains with the ideal joint's poles at (s + ω)(s² + 2ζωs + ω²) = s³ + (1+2ζ)ω s² + (1+2ζ)ω² s + ω³:
    a triple −ω at ζ = 1; ζ > 1 splits the pair into a slower and a faster real pole (more damping, k_d and
    k_p larger for the same k_i)."""
    c = 3 if zeta == 1 else 1 + 2 * zeta
    return Gains(kp=c * omega**2, ki=omega**3, kd=c * omega)


def wound_transmission(p: Params) -> float:
    """h at θ = 0 with every string at f_min (m/rad)."""
    lu, rs = p.string.unwound_length, p.string.radius
    ls = p.geometry.l1 + p.geometry.l2 - p.string.f_min / p.string.stiffness
    return math.sqrt(lu**2 - ls**2) * rs / ls


def rate_gain(p: Params, kps: float, zeta: float) -> float:
    """Current mode: k_ω that damps the motor on its string at ζ (A per rad/s); 0 in velocity mode."""
    if p.control.output == "velocity":
        return 0.0
    mo, h = p.motor, wound_transmission(p)
    k = p.string.stiffness * h * (mo.torque_constant * kps + h)
    return 2 * zeta * math.sqrt(k * mo.inertia) / mo.torque_constant


class Evaluator:
    def __init__(self, model: ClosedLoopModel, points: list[np.ndarray], cfg: SynthesisConfig) -> None:
        self.model, self.points, self.cfg = model, points, cfg
        self.mismatches = cfg.mismatches(model.p)
        self.feasible = {
            (i, m): model.feasible(th, m) for i, th in enumerate(points) for m in self.mismatches
        }
        self._cases: dict[float, list[tuple]] = {}
        self._pretension_kps: float | None = None

    @property
    def pretension_kps(self) -> float:
        """A/N, current mode: the least k_ps the pretension finishes with, times cfg.pretension_margin (0 in
        velocity mode, where the drive holds a motor at a zero command). The pretension winds each string with
        C4's I = k_ps (f_target − f) − k_ω ω, which stalls where K_t I = h f + C (eq. 7 at rest, the friction
        against the winding), (h f + C) / (K_t k_ps) short of the target; a string counts as tensioned within
        PRETENSION_TOL f_min of it (the bundle's TSA_PRETENSION_TOL). Below, the pretension never ends and the
        loop never starts. Over the columns at θ = 0 with the nominal plant's rest tensions: with an
        [envelope] the pretension's targets are the model's (its design point), a few per cent apart, and at
        the startup's hand-off pose the bound moves by as much; cfg.pretension_margin covers both."""
        if self._pretension_kps is None:
            p, model, worst = self.model.p, self.model, 0.0
            if p.control.output == "current":
                z = np.zeros(2)
                for col in model.column_candidates(z):
                    ts = model.rest_motor_angles(z, col)
                    if ts is not None:
                        torque = (
                            model.holding_torques(ts, model.rest_tensions(z, col)) + p.motor.coulomb_friction
                        )
                        worst = max(worst, float(np.max(torque)))
            tol = PRETENSION_TOL * p.string.f_min
            self._pretension_kps = self.cfg.pretension_margin * worst / (p.motor.torque_constant * tol)
        return self._pretension_kps

    def radius(self, g: GainSet) -> float:
        """The robust spectral radius: over the grid, the mismatches and the candidate columns."""
        return float(np.max(np.abs(np.linalg.eigvals(self.model.matrices(self.cases(), g)))))

    def cases(self, drive: float = 1.0) -> list[tuple]:
        """(θ, column, mismatch) of every matrix the radius takes: the feasible grid points, their columns;
        ``drive``: every mismatch with the drive at that gain. Listed once per drive gain (every candidate's).
        """
        if drive not in self._cases:
            self._cases[drive] = [
                (th, col, m if drive == 1.0 else replace(m, drive=drive))
                for i, th in enumerate(self.points)
                for m in self.mismatches
                if self.feasible[(i, m)]
                for col in self.model.column_candidates(th)
            ]
        return self._cases[drive]

    def transient_ok(self, g: GainSet) -> bool:
        """Large signals: released with the joint cfg.transient_offset off its setpoint at θ = 0
        (criterion 4). Velocity mode: the linearised loop must not ask the drive for more than it
        has. Current mode: with the current clamp in the loop, the joint must stay within
        cfg.transient_bound x the offset (the loop recovers from its own saturation)."""
        p, cfg, model = self.model.p, self.cfg, self.model
        c_max, a_max = drive_capability(p)
        off = np.full(2, cfg.transient_offset)
        for col in model.column_candidates(np.zeros(2)):
            if p.control.output == "velocity":
                c, _ = transient(model, np.zeros(2), g, col, off, cfg.transient_steps)
                if np.max(np.abs(c)) > c_max or np.max(np.abs(np.diff(c, axis=0))) * p.control.rate > a_max:
                    return False
            else:
                _, dev = transient(model, np.zeros(2), g, col, off, cfg.transient_steps, limit=c_max)
                if not np.max(np.abs(dev)) <= cfg.transient_bound * cfg.transient_offset:
                    return False
        return True

    def release_ok(self, windup: GainSet, tracking: GainSet) -> bool:
        """Current mode, the startup's hand-off (criterion 4): released cfg.release_offset off its setpoint on
        both axes, with the current clamp in the loop, the joint stays within cfg.release_bound x that offset.
        By default the joint is released with its strings at the setpoint's rest lengths, each set
        on its own, a proxy for C1's spring stepping in (validate/experiments/release_rule.py compares it with
        the harness's startups). With cfg.handoff_rule and a soft start, as the bundle hands over (handoff):
        the strings wound to hold the follower where it is (its pretension's targets; where no motor angles
        do, the proxy), the windup set with C1's spring fading in, the tracking set from the error's first
        zero crossing on.
        True in velocity mode, whose drive limits transient_ok holds at its own offset (at the startup's, the
        velocity rule refused joints that hold it)."""
        p, cfg, model = self.model.p, self.cfg, self.model
        if p.control.output == "velocity":
            return True
        c_max, _ = drive_capability(p)
        off, fade, z = np.full(2, cfg.release_offset), soft_start_steps(p), np.zeros(2)
        bound = cfg.release_bound * cfg.release_offset
        for col in model.column_candidates(z):
            if fade > 0 and cfg.handoff_rule:
                try:
                    steps = 2 * cfg.transient_steps + fade
                    if (
                        not np.max(np.abs(handoff(model, z, windup, tracking, col, off, steps, c_max, fade)))
                        <= bound
                    ):
                        return False
                    continue
                except NoEquilibrium:
                    pass
            for g in (windup, tracking):
                _, dev = transient(model, z, g, col, off, cfg.transient_steps, limit=c_max)
                if not np.max(np.abs(dev)) <= bound:
                    return False
        return True

    def large_signal_ok(self, windup: GainSet, tracking: GainSet) -> bool:
        """Criterion 4: transient_ok for both sets and release_ok."""
        return self.transient_ok(tracking) and self.transient_ok(windup) and self.release_ok(windup, tracking)

    def noise_ok(self, g: GainSet) -> bool:
        return command_noise(self.model, self.points, g, self.cfg) <= self.cfg.noise_margin * noise_limit(
            self.model.p, self.cfg
        )

    def saturated_radius(self, windup: GainSet, tracking: GainSet) -> tuple[float, float]:
        """(N, the robust spectral radius of both sets with the drive at N): N = drive_noise_gain of the
        tracking set (the noisier), the drive's equivalent gain when its command noise reaches its limits."""
        n = drive_noise_gain(self.model, self.points, tracking, self.cfg)
        mats = np.concatenate([self.model.matrices(self.cases(n), g) for g in (windup, tracking)])
        return n, float(np.max(np.abs(np.linalg.eigvals(mats))))


def drive_capability(p: Params) -> tuple[float, float | None]:
    """(largest command, largest command rate the drive follows): velocity mode ω_s and the
    acceleration at the current limit, min(α_s, K_t I_s / J); current mode I_s (no rate limit)."""
    mo = p.motor
    if p.control.output == "velocity":
        return mo.max_velocity, min(mo.max_acceleration, mo.torque_constant * mo.max_current / mo.inertia)
    return mo.max_current, None


def noise_limit(p: Params, cfg: SynthesisConfig) -> float:
    """The command noise (std) the drive can follow: rad/s in velocity mode, A in current mode."""
    mo = p.motor
    if p.control.output == "velocity":
        return min(mo.max_acceleration, mo.torque_constant * mo.max_current / mo.inertia) * p.control.dt
    return cfg.current_noise_fraction * mo.max_current


def command_noise(
    model: ClosedLoopModel, points: list[np.ndarray], g: GainSet, cfg: SynthesisConfig
) -> float:
    """Std of the motor command from the sensor noise, worst grid point (independent sources)."""
    d_theta = max(command_sensitivity(model, th, g)[0] for th in points)
    return math.hypot(d_theta * model.p.sensors.angle_noise, g.kps * cfg.force_noise)


def command_sensitivity(model: ClosedLoopModel, theta0: np.ndarray, gains: GainSet) -> tuple[float, float]:
    """(|∂c/∂θ̂|, |∂c/∂f̂|): the largest motor-command response to a joint-angle measurement
    error (per rad) and to a load-cell error (per N), over the strings and the candidate
    columns. A measured angle enters C1 and the allocation, not the load cells."""
    worst = 0.0
    kps, kp, ki = gains.kps, gains.kp, gains.ki
    for col in model.column_candidates(theta0):
        _, _, _, _, _, Fx, Fu, *_ = model.linear_plant(theta0, gains, col, Mismatch())
        d = kps * (Fx[:, 0:2] - Fu * (kp + ki * model.dt / 2))
        worst = max(worst, float(np.max(np.abs(d))))
    return worst, kps


def motor_load_torque(model: ClosedLoopModel, points: list[np.ndarray], g: GainSet) -> float:
    """N m: the largest string torque h f a motor holds at rest over the grid (nominal plant, every candidate
    column)."""
    return max(
        (
            float(np.max(np.abs(model.rest_load_torques(th, g, col))))
            for th in points
            for col in model.column_candidates(th)
        ),
        default=0.0,
    )


def drive_noise_gain(
    model: ClosedLoopModel, points: list[np.ndarray], g: GainSet, cfg: SynthesisConfig
) -> float:
    """N: the drive's equivalent gain when the motor-command noise drives it into its limits (the random-input
    describing function of a saturation, Gelb & Vander Velde 1968, ch. 2). The motor's acceleration demand a =
    (K_t I − h f)/J is Gaussian about the rest point with std σ_a = K_t σ_I / J, σ_I the current demand's:
    k_pd σ_c through the drive's PI in velocity mode, σ_c in current mode (σ_c = command_noise); its limits
    are the current's, (±K_t I_s − h f)/J with h f the largest load torque at rest, and ±α_s. A small signal
    through a saturation at [a_lo, a_hi] with such noise sees the gain N = ½ [erf(a_hi / (√2 σ_a)) + erf(−a_lo
    / (√2 σ_a))]: the drive then acts as if its current gain were N times its own (1: the noise never reaches
    a limit). Two simplifications against the harness's drive: it freezes its integral while the current
    saturates (here ξ̇ keeps its full rate), and its α_s clamp acts on the net acceleration (here only the
    drive's share, K_t I / J, is scaled)."""
    p, mo = model.p, model.p.motor
    sigma_c = command_noise(model, points, g, cfg)
    k_pd = drive_gains(p)[0] if p.control.output == "velocity" else 1.0  # A per command unit
    sigma_a = mo.torque_constant * k_pd * sigma_c / mo.inertia
    load = motor_load_torque(model, points, g)
    a_hi = min(mo.max_acceleration, (mo.torque_constant * mo.max_current - load) / mo.inertia)
    a_lo = -min(mo.max_acceleration, (mo.torque_constant * mo.max_current + load) / mo.inertia)
    return saturation_gain(sigma_a, a_lo, a_hi)


def saturation_gain(sigma: float, lo: float, hi: float) -> float:
    """The small-signal gain of y = clip(x, lo, hi) with x Gaussian, zero mean, std sigma (lo < 0 < hi):
    d E[clip(m + x)] / dm at m = 0 = P(lo < x < hi) = ½ [erf(hi / (√2 σ)) + erf(−lo / (√2 σ))]."""
    if sigma == 0:
        return 1.0 if lo < 0 < hi else 0.0
    s = math.sqrt(2) * sigma
    return 0.5 * (math.erf(max(hi, 0.0) / s) + math.erf(max(-lo, 0.0) / s))


def gain_sets(p: Params, kps: float, omega: float, cfg: SynthesisConfig) -> tuple[GainSet, GainSet]:
    """(windup, tracking) of candidate (k_ps, ω) under cfg's windup ratio, ζ_m and C1's ζ."""
    kw = rate_gain(p, kps, cfg.motor_damping)
    w, t = pid_from_pole(cfg.windup_ratio * omega, cfg.c1_damping), pid_from_pole(omega, cfg.c1_damping)
    return GainSet(kps, w.kp, w.ki, w.kd, kw), GainSet(kps, t.kp, t.ki, t.kd, kw)
