"""Constants the generated C and the Python side share, in one place.

The bundle's ``tsa_config.h`` renders them from here and the validation harness
(the Python reference controller, the ctypes binding) imports them from here, so the
two cannot drift. A leaf module: it imports nothing of the package.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .params import Params

# Allocation: a column's 2x2 determinant (m^2) at or below this magnitude is singular,
# and its tensions are zeroed (eq. 6).
DET_MIN = 1e-12

# Allocation: relative tolerance on f >= f_min for the selected column (rounding), by precision.
F_MIN_RTOL = {"double": 1e-9, "float": 1e-5}

# Pretension before the windup: a string reading f_min within PRETENSION_TOL * f_min is
# tensioned; the motors wind at most PRETENSION_RATE * omega_s while pretensioning, and no faster than
# a rate the drive can stop the motor from within PRETENSION_OVERSHOOT * f_min of string tension.
PRETENSION_TOL = 0.01
PRETENSION_RATE = 0.25
PRETENSION_OVERSHOOT = 0.1


def pretension_rate(p: Params) -> float:
    """The pretension's winding-rate limit (rad/s) of a parameter set: PRETENSION_RATE * omega_s, or less
    where the drive cannot stop a motor winding at that rate before its string overshoots the target by more
    than PRETENSION_OVERSHOOT * f_min: braking at a = min(alpha_s, K_t I_s / J) (velocity mode; K_t I_s / J in
    current mode, neither counting the string's help) a motor at rate w turns w^2 / (2 a) more, which
    stretches its string by K_L h w^2 / (2 a) (h at f_min, theta = 0), so w <= sqrt(2 a PRETENSION_OVERSHOOT
    f_min / (K_L h)). Issue #27: a weak current-mode drive (zoo_1_5, 143 rad/s against a 79 rad/s bound) ended
    the pretension with its motors still at 60-90 rad/s and the tensions up to 0.6 N past their targets, and
    the cascade never left the saturated limit cycle that hand-off started (80 rad/s: fault-free,
    unsaturated)."""
    mo, s, g = p.motor, p.string, p.geometry
    ls = g.l1 + g.l2 - s.f_min / s.stiffness
    h = math.sqrt(max(s.unwound_length**2 - ls**2, 0.0)) * s.radius / ls
    a = mo.torque_constant * mo.max_current / mo.inertia
    if p.control.output == "velocity":
        a = min(a, mo.max_acceleration)
    rate = PRETENSION_RATE * mo.max_velocity
    if h > 0:
        rate = min(rate, math.sqrt(2.0 * a * PRETENSION_OVERSHOOT * s.f_min / (s.stiffness * h)))
    return rate


# C1's anti-windup: the joint error integral is clamped to +- INTEGRAL_HORIZON x 2 x the joint-angle limit,
# the integral of the largest error a healthy loop can have (setpoint and angle at opposite limits) for
# INTEGRAL_HORIZON seconds: far above what a loop that tracks accumulates, and a bound on the step's state.
INTEGRAL_HORIZON = 10.0  # s


def integral_limit(p: Params) -> float:
    """C1's error-integral clamp (rad s) of a parameter set: INTEGRAL_HORIZON x 2 x limits.joint_angle."""
    return INTEGRAL_HORIZON * 2.0 * p.limits.joint_angle


def soft_start_steps(p: Params) -> int:
    """Periods over which C1's spring fades in after the pretension (control.soft_start x rate; 0: off)."""
    return round(p.control.soft_start * p.control.rate)


# Encoder plausibility: a motor angle moving more than this x omega_s x dt in one period is a jump.
MOTOR_STEP_FACTOR = 1.5

# Current-mode feedforward: the motor's Coulomb friction C sgn(w) at the motor rate w the setpoint asks, the
# sign ramped linearly over |w| < FF_FRICTION_RAMP (rad/s), so that a setpoint at rest does not flip it.
FF_FRICTION_RAMP = 0.5

# Fault bits of tsa_output.faults, in bit order: (name, meaning).
FAULTS: tuple[tuple[str, str], ...] = (
    ("nonfinite", "a setpoint or measurement is NaN or infinite"),
    ("joint_angle", "|theta_i| > TSA_JOINT_ANGLE_LIMIT"),
    ("motor_angle", "motor angle > MAX, or < MIN once both axes track"),
    ("slack", "tension < TSA_SLACK_FORCE for TSA_SLACK_TIME while tracking"),
    ("allocation", "singular J_Lambda, no admissible column, or non-finite model output"),
    ("load_cell", "a load-cell reading stuck while the model's tension changes, tracking"),
    (
        "adapt",
        "control.adapt: the online estimate left ADAPT_FAULT_RANGE sigma of the file's or is not finite",
    ),
)

# Online adaptation (control.adapt; bundle README "Adaptation"): recursive least squares on the base
# parameters pi_b with the measured torque -J_Lambda f, regressor and torque low-passed alike.
ADAPT_FORGETTING = 0.9995  # per period: a memory of about 2 s at 1 kHz
ADAPT_FILTER_HZ = 20.0  # the first-order low-pass on the regressor and the measured torque
ADAPT_EVERY = 5  # periods per estimator step (at 1 kHz: 200 Hz, ten times the filter's corner)
# The prior standard deviations of pi_b come from the joint (derive/model/regressor.py, prior_scale).
ADAPT_SIGMA_TAU = (
    3e-4  # N m: the low-passed measured torque's noise per estimator step (load cells through J_Lambda)
)
ADAPT_RANGE = 4.0  # sigma: the estimate is projected into the file's pi_b +- this
ADAPT_FAULT_RANGE = 10.0  # sigma: beyond this (before the projection) the fault bit
ADAPT_RATE = 10.0  # sigma per second: the largest change of the estimate used
ADAPT_J_MIN = 1e-7  # kg m^2: the projection keeps each principal inertia about the pivot above it
ADAPT_ENVELOPE_MARGIN = (
    0.1  # sigma: with [envelope], the projection box is the payloads' pi_b hull widened by this
)
# The estimator's state in declared bounds (make prove: a bounded set by construction, each clamp a no-op in a
# healthy loop). The low-passed regressor and torque within +- ADAPT_SIGNAL_LIMIT (SI: rad/s^2, m/s^2, N m;
# far beyond any joint of this scale); |P_jk| <= ADAPT_P_LIMIT sigma_j sigma_k (the covariance cap keeps
# trace(P / sigma^2) <= 9 / lambda, which bounds every such ratio of a positive semi-definite P by 9.0045);
# the raw estimate within the file's pi_b +- ADAPT_RAW_LIMIT sigma (past ADAPT_FAULT_RANGE, so bit 6 is as
# before); no gain from S with det S below ADAPT_DET_FLOOR (lambda sigma_tau^2)^2 (S >= lambda sigma_tau^2 I:
# its det is at least that); the used estimate within the projection box and the file's pi_b, widened by one
# sigma.
ADAPT_SIGNAL_LIMIT = 1e4
ADAPT_P_LIMIT = 10.0  # sigma_j sigma_k
ADAPT_RAW_LIMIT = 2.0 * ADAPT_FAULT_RANGE  # sigma
ADAPT_DET_FLOOR = 0.5  # x (lambda sigma_tau^2)^2


def adapt_det_min() -> float:
    """ADAPT_DET_FLOOR (lambda sigma_tau^2)^2: det S's least value for a positive semi-definite P, halved."""
    return ADAPT_DET_FLOOR * (ADAPT_FORGETTING * ADAPT_SIGMA_TAU * ADAPT_SIGMA_TAU) ** 2


FAULT_NAMES: tuple[str, ...] = tuple(name for name, _ in FAULTS)
FAULT_BIT: dict[str, int] = {name: 1 << i for i, name in enumerate(FAULT_NAMES)}


def fault_names(bits: int, sep: str = ", ") -> str:
    """A fault word as FAULT_NAMES (bit 0 first) joined by sep, "none" when 0; an unknown bit as "bit N"."""
    bits = int(bits)
    names = [
        FAULT_NAMES[i] if i < len(FAULT_NAMES) else f"bit {i}"
        for i in range(bits.bit_length())
        if bits >> i & 1
    ]
    return sep.join(names) or "none"
