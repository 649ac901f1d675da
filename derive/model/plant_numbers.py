"""Numbers derived from a parameter file that the generated code, the validation harness and the plant
FMU share: the plant model's (templates/plant/tsa_plant.h.jinja: drive PI gains, the hard stop, the
integration step) and the controller's guards and reaches that the bundle compiles in (the feedforward's
h_min and trigonometric reach, the current-mode rate bandwidth). validate/loop reads numbers of the
design through this module only (tests/test_architecture.py); its algebra comes from the generated
functions or, for the reference, from the paper's definitions."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from ..params import Params, stroke_limit_ratio


def drive_gains(
    p: Params, bandwidth_hz: float | None = None, corner_hz: float | None = None
) -> tuple[float, float]:
    """The motor controller's velocity PI gains: k_p = 2 pi bandwidth J / K_t (A per rad/s),
    k_i = 2 pi corner k_p (A per rad); bandwidth and corner from the file's [drive] unless given."""
    bandwidth_hz = p.drive.velocity_bandwidth_hz if bandwidth_hz is None else bandwidth_hz
    corner_hz = p.drive.integral_corner_hz if corner_hz is None else corner_hz
    kp = 2 * math.pi * bandwidth_hz * p.motor.inertia / p.motor.torque_constant
    return kp, 2 * math.pi * corner_hz * kp


def motor_string_mode(p: Params) -> float:
    """rad/s: a motor on its string at the stroke limit, sqrt(K_L h_max^2 / J_m) (h = dl_s/dtheta_s, eq.
    1)."""
    lu, rs, th = p.string.unwound_length, p.string.radius, p.limits.motor_angle_max
    h_max = th * rs**2 / math.sqrt(lu**2 - (th * rs) ** 2)
    return math.sqrt(p.string.stiffness * h_max**2 / p.motor.inertia)


def fastest_mode(p: Params, jacobian: Callable, mass: Callable, drive_kp: float) -> float:
    """rad/s: the faster of the joint-string and motor-string modes (the explicitly
    integrated ones; the velocity-loop pole is integrated implicitly)."""
    J = np.array(jacobian([0.0, 0.0]))
    D = np.array(mass([0.0, 0.0]))
    k_joint = p.string.stiffness * np.linalg.norm(J, 2) ** 2
    w_joint = math.sqrt(k_joint / np.linalg.eigvalsh(D).min())
    return max(w_joint, motor_string_mode(p))


def chain_fastest_mode(
    segments: list[Params], lengths_jacobian: np.ndarray, mass_matrix: np.ndarray
) -> float:
    """rad/s: the arm's fastest explicitly integrated mode at q = 0: the strings' stiffness seen at the
    joints, K_q = J_L^T diag(K_L) J_L (J_L = dLambda/dq, 3N x 2N), against the chain's mass matrix M, the
    largest root of det(K_q - w^2 M) = 0, or a motor-string mode if faster. Coupled, the tip's mode is not its
    single-joint one: the distal joints ride on the proximal ones."""
    import scipy.linalg

    k = np.repeat([s.string.stiffness for s in segments], 3)
    K = lengths_jacobian.T @ (k[:, None] * lengths_jacobian)
    w_joint = math.sqrt(max(scipy.linalg.eigh(K, mass_matrix, eigvals_only=True)))
    return max(w_joint, max(motor_string_mode(s) for s in segments))


STEP_FACTOR = 0.05
# The arm's plant (chain_loop.c): h w_fast <= 0.15, where semi-implicit Euler's frequency error
# (2 / (h w)) asin(h w / 2) - 1 ~ (h w)^2 / 24 stays below 0.1 % (0.05 keeps it below 0.01 %). Measured on
# params/arm3.toml (one step per 1 kHz period, h w = 0.096, against 16): the tip's max and rms errors
# within 0.2 %, the joints' max within 2 % (tests/test_chain.py). The single joint keeps STEP_FACTOR.
CHAIN_STEP_FACTOR = 0.15


def choose_substeps(p: Params, w_fast: float, factor: float = STEP_FACTOR) -> int:
    """Integration steps per control period: the largest step h = period / n with h w_fast <= factor."""
    return max(1, math.ceil(p.control.dt / (factor / w_fast)))


OVERTWIST_MARGIN = 1.1


def stroke_limit_angle(p: Params) -> float:
    """The motor angle at which the string reaches l_min (the default limits.motor_angle_max)."""
    lu = p.string.unwound_length
    l_min = lu * stroke_limit_ratio(p.string.count)
    return math.sqrt(lu**2 - l_min**2) / p.string.radius


def motor_stop_angle(p: Params) -> float:
    """The plant's hard stop: OVERTWIST_MARGIN past the stroke limit, inside eq. 1's domain."""
    return min(OVERTWIST_MARGIN * stroke_limit_angle(p), 0.999 * p.string.unwound_length / p.string.radius)


def motor_angles_for_lengths(p: Params, ls: ArrayLike) -> np.ndarray:
    """Motor angles (rad) that twist the strings to lengths ls (m): eq. 1 inverted, 0 beyond l_u."""
    ls = np.asarray(ls, float)
    return np.sqrt(np.maximum(p.string.unwound_length**2 - ls**2, 0.0)) / p.string.radius


def wound_motor_angles(p: Params, lam: ArrayLike, tensions: ArrayLike | None = None) -> np.ndarray:
    """Motor angles (rad) at which the strings spanning lam (m) carry ``tensions`` (N; default every one at
    f_min: after the windup of a follower gravity exerts no torque on)."""
    f = p.string.f_min if tensions is None else np.asarray(tensions, float)
    return motor_angles_for_lengths(p, np.asarray(lam, float) - f / p.string.stiffness)


def rate_bandwidth(p: Params) -> float:
    """rad/s: current mode, the bandwidth of the feedforward's own motor rate loop: a fifth of the
    control rate (well inside the sampling limit; derive/model/feedforward.py) where C4 has no rate
    damping (k_w = 0, the paper's C4), 0 where it has (k_w > 0, the synthesis'): that loop is feedback
    on the encoder's rate the stability certificate does not contain, and on top of a certified k_w it
    unsettles the loop (validate zoo: a current-mode design's `both` 0.72 -> 12 deg). With k_w > 0
    the feedforward is a function of the setpoint alone and the certified loop is the one that runs."""
    damped = p.control.output == "current" and p.control.resolved_gains()[3] > 0.0
    return 0.0 if damped else 0.2 * p.control.rate


def h_min(p: Params) -> float:
    """m/rad: the transmission at one radian of twist, r_s^2 / sqrt(l_u^2 - r_s^2); below it no
    feedforward and no current-mode rate reference."""
    lu, rs = p.string.unwound_length, p.string.radius
    return rs * rs / math.sqrt(lu * lu - rs * rs)


TRIG_LIMIT = 1.4  # rad: past it cos = sqrt(1 - sin^2) loses digits (tan 1.4 = 5.8)


def trig_range(p: Params) -> float:
    """rad: where the feedforward's sin/cos polynomials must hold, the joint-angle fault limit with 5 %
    margin (at most TRIG_LIMIT); the controller clamps the setpoint there before the call."""
    return min(TRIG_LIMIT, 1.05 * p.limits.joint_angle)


def cascade_trig_reach(p: Params) -> float | None:
    """rad: where the controller's model (triad_cascade and its kin) takes the measured joint angles' sin and
    cos as polynomials (derive/model/trig.py), the joint-angle fault limit with 5 % margin: past the limit
    the step faults whatever the model says. None (libm's sin and cos) for a limit whose margin passes
    TRIG_LIMIT."""
    reach = 1.05 * p.limits.joint_angle
    return reach if reach <= TRIG_LIMIT else None
