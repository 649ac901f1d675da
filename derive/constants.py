"""Constants the generated C and the Python side share, in one place.

The bundle's ``tsa_config.h`` renders them from here and the validation harness
(the Python reference controller, the ctypes binding) imports them from here, so the
two cannot drift. A leaf module: it imports nothing of the package.
"""

from __future__ import annotations

# Allocation: a column's 2x2 determinant (m^2) at or below this magnitude is singular,
# and its tensions are zeroed (eq. 6).
DET_MIN = 1e-12

# Allocation: relative tolerance on f >= f_min for the selected column (rounding), by precision.
F_MIN_RTOL = {"double": 1e-9, "float": 1e-5}

# Pretension before the windup: a string reading f_min within PRETENSION_TOL * f_min is
# tensioned; the motors wind at most PRETENSION_RATE * omega_s while pretensioning.
PRETENSION_TOL = 0.01
PRETENSION_RATE = 0.25


def pretension_rate(p) -> float:
    """The pretension's winding-rate limit (rad/s) of a parameter set: PRETENSION_RATE * omega_s."""
    return PRETENSION_RATE * p.motor.max_velocity

# Encoder plausibility: a motor angle moving more than this x omega_s x dt in one period is a jump.
MOTOR_STEP_FACTOR = 1.5

# Fault bits of tsa_output.faults, in bit order: (name, meaning).
FAULTS: tuple[tuple[str, str], ...] = (
    ("nonfinite", "a setpoint or measurement is NaN or infinite"),
    ("joint_angle", "|theta_i| > TSA_JOINT_ANGLE_LIMIT"),
    ("motor_angle", "motor angle > MAX, or < MIN once both axes track"),
    ("slack", "tension < TSA_SLACK_FORCE for TSA_SLACK_TIME while tracking"),
    ("allocation", "singular J_Lambda, no admissible column, or non-finite model output"),
    ("load_cell", "a load-cell reading stuck while the model's tension changes, tracking"),
)
FAULT_NAMES: tuple[str, ...] = tuple(name for name, _ in FAULTS)
FAULT_BIT: dict[str, int] = {name: 1 << i for i, name in enumerate(FAULT_NAMES)}
