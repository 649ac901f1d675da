"""The synthesis's criteria (derive/synthesis/tuning.py's docstring states them): the fixed choices, C1's gains from
a pole, the current-mode rate gain, the drive's capability and the command-noise bound, and the evaluator of a
candidate's robust spectral radius over the grid and the plants the gains must hold."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import Gains, Params
from .closed_loop import ClosedLoopModel, GainSet, Mismatch


@dataclass(frozen=True)
class SynthesisConfig:
    """The synthesis's fixed choices (see the module docstring)."""

    grid_half_width: float = 0.2          # rad: the joint grid spans [-w, w]^2 ...
    grid_points: int = 5                  # ... with this many points per axis
    mismatch: float = 0.2                 # ±20 % K_L and payload
    force_noise: float = 5e-3             # N, std (the joint angle's: the file's sensors.angle_noise)
    current_noise_fraction: float = 0.25  # of I_s (current mode)
    transient_offset: float = 0.005       # rad on each axis: the large-signal release (criterion 4)
    transient_steps: int = 1000           # periods simulated
    transient_bound: float = 2.0          # current mode: |θ − θ₀| stays within this x the offset
    windup_ratio: float = 0.5             # windup omega / tracking omega
    motor_damping: float = 0.7            # zeta_m of the current-mode rate term
    c1_damping: float = 1.0               # zeta of C1's pole pair, (s + ω)(s² + 2ζωs + ω²): 1 = the triple pole
    omega_range: tuple[float, float] = (3.0, 300.0)   # rad/s, C1's triple pole
    coarse_steps: int = 13                # per axis of the coarse grid (log-spaced)
    fine_steps: int = 7                   # per axis of the fine grid around the best

    def mismatches(self, p: Params | None = None) -> list[Mismatch]:
        """The plants the gains must hold: the nominal and the corners of ±mismatch K_L x payload, or, with
        an [envelope], every corner of its stiffness_scale x mass x com_z."""
        if p is not None and p.envelope is not None:
            env = p.envelope
            if p.control.adapt:         # C2 at each plant's own follower: the estimate converged to it
                return [Mismatch(adapted=True)] + [Mismatch(k, mass=m, com_z=c, adapted=True) for k in env.stiffness_scale
                                                   for m in env.mass for c in env.com_z]
            return [Mismatch()] + [Mismatch(k, mass=m, com_z=c) for k in env.stiffness_scale for m in env.mass
                                   for c in env.com_z]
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
        self.feasible = {(i, m): model.feasible(th, m) for i, th in enumerate(points) for m in self.mismatches}

    def radius(self, g: GainSet) -> float:
        """The robust spectral radius: over the grid, the mismatches and the candidate columns."""
        mats = [self.model.matrix(th, g, col, m)
                for i, th in enumerate(self.points) for m in self.mismatches if self.feasible[(i, m)]
                for col in self.model.column_candidates(th)]
        return float(np.max(np.abs(np.linalg.eigvals(np.stack(mats)))))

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
                c, _ = model.transient(np.zeros(2), g, col, off, cfg.transient_steps)
                if np.max(np.abs(c)) > c_max or np.max(np.abs(np.diff(c, axis=0))) * p.control.rate > a_max:
                    return False
            else:
                _, dev = model.transient(np.zeros(2), g, col, off, cfg.transient_steps, limit=c_max)
                if not np.max(np.abs(dev)) <= cfg.transient_bound * cfg.transient_offset:
                    return False
        return True

    def noise_ok(self, g: GainSet) -> bool:
        return command_noise(self.model, self.points, g, self.cfg) <= noise_limit(self.model.p, self.cfg)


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


def command_noise(model: ClosedLoopModel, points, g: GainSet, cfg: SynthesisConfig) -> float:
    """Std of the motor command from the sensor noise, worst grid point (independent sources)."""
    d_theta = max(model.command_sensitivity(th, g)[0] for th in points)
    return math.hypot(d_theta * model.p.sensors.angle_noise, g.kps * cfg.force_noise)


def gain_sets(p: Params, kps: float, omega: float, cfg: SynthesisConfig) -> tuple[GainSet, GainSet]:
    """(windup, tracking) of candidate (k_ps, ω) under cfg's windup ratio, ζ_m and C1's ζ."""
    kw = rate_gain(p, kps, cfg.motor_damping)
    w, t = pid_from_pole(cfg.windup_ratio * omega, cfg.c1_damping), pid_from_pole(omega, cfg.c1_damping)
    return GainSet(kps, w.kp, w.ki, w.kd, kw), GainSet(kps, t.kp, t.ki, t.kd, kw)
