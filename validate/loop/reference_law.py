"""The stateless pieces of the Python reference controller's law (validate/loop/reference.py): functions
of the parameters and of one period's measurements alone, no controller state. C1's bumpless
transfer, the model tension, C4's pretension command and current-mode rate reference, and the output
stage to the motor. Each mirrors the bundle README's specification of the generated C, in double.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from derive.constants import pretension_rate
from derive.model.plant_numbers import h_min
from derive.params import Params


def integral_transfer(integral: float, p: Params, bound: float) -> float:
    """C1's bumpless transfer at an axis's windup -> tracking switch (bundle README, C1): the integral
    rescaled so that k_i,tracking I_new = k_i,windup I_old, clamped to the anti-windup bound; 0 when the
    tracking k_i is 0 (no integral term to continue)."""
    ki = p.control.tracking.ki
    if not ki > 0:
        return 0.0
    return min(bound, max(-bound, integral * (p.control.windup.ki / ki)))


def model_tension(p: Params, lam: Callable, l_s: Callable, theta, motor_angle) -> list[float]:
    """K_L (lambda_n(theta) - l_s(theta_s,n)) for the measured angles: lam the generated triad_lambda,
    l_s the generated tsa_string_length."""
    lengths = np.array(lam(np.asarray(theta, float))).ravel()
    return [p.string.stiffness * (lengths[n] - float(l_s(motor_angle[n]))) for n in range(3)]


def pretension_command(p: Params, force, omega, target) -> np.ndarray:
    """C4 towards the targets: velocity mode clamped to the winding rate; current mode with the rate
    term and no current that would drive a motor already at the winding rate further."""
    cmd = p.control.kps * (np.asarray(target, float) - np.asarray(force, float))
    rate = pretension_rate(p)
    if p.control.output == "velocity":
        return np.clip(cmd, -rate, rate)
    cmd = cmd - p.control.kw * omega
    return np.where(((omega >= rate) & (cmd > 0)) | ((omega <= -rate) & (cmd < 0)), 0.0, cmd)


def deadband(c: float, b: float, h: float) -> float:
    """Eq. 12 as the paper means it (bundle README, C4; errata "deadband"): inside the motor controller's
    dead zone (-b, b) a command is lifted to the zone's edge once past the threshold h and is 0 below it;
    outside the zone, or with b = 0 (no compensator), it passes unchanged."""
    if b <= 0 or not -b < c < b:
        return c
    if c >= h:
        return b
    if c <= -h:
        return -b
    return 0.0


def motor_command(p: Params, cmd: np.ndarray) -> np.ndarray:
    """What goes to the motor: the deadband compensator and the velocity limit, or the current limit."""
    if p.control.output == "velocity":
        cmd = np.array([deadband(c, p.control.deadband, p.control.deadband_h) for c in cmd])
        return np.clip(cmd, -p.motor.max_velocity, p.motor.max_velocity)
    return np.clip(cmd, -p.motor.max_current, p.motor.max_current)


def kinematic_rate(
    p: Params, jacobian: Callable, transmission: Callable, theta, theta_dot, motor_angle: Sequence[float]
) -> np.ndarray:
    """Current mode: the motor rates that hold every tension while the joint moves, -(J_Λ θ̇)_n / h_n
    (0 where h <= h_min): C4's rate term damps the motor about them (0 = the paper's C4 with k_ω = 0)."""
    J = np.array(jacobian(np.asarray(theta, float)))  # 2 x 3: J_Λ transposed
    h = np.array([float(transmission(a)) for a in motor_angle])
    lam_dot = J.T @ np.asarray(theta_dot, float)
    safe = h > h_min(p)
    return np.where(safe, -lam_dot / np.where(safe, h, 1.0), 0.0)
