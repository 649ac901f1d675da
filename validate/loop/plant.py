"""The plant around the controller: universal joint + three TSAs (eq. 7-8) + motor
drives + sensors, as the configuration of the compiled loop (csrc/sil_loop.c).

Assumptions, stated once:
- Tension f_n = K_L max(0, lambda_n - l_s(theta_s,n)) in both the joint and the
  motor's load torque h f (the printed eq. 7 feeds the unsaturated k to the motor;
  a slack string pulls nothing: errata `k`).
- Motor: J omega_dot = K_t I - h(theta_s) f - C sgn(omega), Coulomb friction with
  Karnopp sticking, |omega| <= omega_s and |omega_dot| <= alpha_s (eq. 8). Past the
  stroke-limit angle (string at l_min) the string overtwists; the plant lets it go
  10 % further (eq. 1 still holds there) and then stops the motor hard.
- Velocity mode: the motor controller (MCDC 3002) runs a velocity PI loop on the
  command, after its dead zone |command| < `control.deadband` (10 min^-1) which the
  controller's compensator (eq. 12) is there to overcome. The file's [drive] sets the
  velocity bandwidth (default 100 Hz): k_p = 2 pi 100 J / K_t (A per rad/s), integral corner at
  10 Hz: k_i = 2 pi 10 k_p (A per rad), current limited to I_s.
- Current mode: the command is the motor current, limited to I_s.
- Integration: semi-implicit (symplectic) Euler. The drive's proportional velocity
  term, the stiffest mode (pole K_t k_p / J = 2 pi 100 rad/s), is integrated
  implicitly; the step is then 0.05 / (the faster of the joint-string and the
  motor-string natural frequencies), as an integer number of substeps per control
  period (2 for the paper's parameters: 0.5 ms).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# The plant's numbers (drive gains, hard stop, integration step) live with its physics in
# derive/model/plant_numbers.py, beside templates/plant/tsa_plant.h.jinja: the plant FMU uses them too.
from derive.model.plant_numbers import drive_gains, wound_motor_angles
from derive.params import Drive, Params

from .selection import select

ENGINES = ("compiled", "mujoco")


def rest_motor_angles(p: Params, model, theta0: np.ndarray) -> np.ndarray:
    """The "wound" start: motor angles at which the strings hold the follower at rest at theta0 with the
    allocation's tensions (eq. 6 at the model's torque at rest, τ(θ₀, 0, 0) = G(θ₀) and any joint term, the
    selected column), as after the windup. Where no torque is needed there (a centred follower, the joint
    upright) that is every string at f_min."""
    lam = np.array(model.load("triad_lambda")(theta0)).ravel()
    tau = np.array(model.load("triad_inverse_dynamics")(theta0, np.zeros(2), np.zeros(2))).ravel()
    if not np.any(tau):
        return wound_motor_angles(p, lam)
    F = np.array(model.load("triad_force_matrix")(theta0, tau)[0])
    col = select(F, p.string.f_min, 1e-9)
    if col is None:
        return wound_motor_angles(p, lam)
    return wound_motor_angles(p, lam, F[:, col])


@dataclass(frozen=True)
class SensorOptions:
    """Sensor imperfections (off by default): joint angle Gaussian noise (rad, std) and
    quantization step (rad), the paper's Savitzky-Golay smoothing of it (window 11,
    order 1, applied causally), and load-cell Gaussian noise (N, std) and quantization (N)."""

    angle_noise: float = 0.0
    angle_quantum: float = 0.0
    force_noise: float = 0.0
    force_quantum: float = 0.0
    smoothing: bool = False
    seed: int = 1


# The drive's PI ([drive]): one type for the parameter file and the harness (a PlantConfig may override the
# file's).
DriveOptions = Drive


@dataclass(frozen=True)
class Event:
    """A fault injected into the loop (kinds in csrc/sil_loop.c)."""

    kind: int
    channel: int
    start: int  # control step
    stop: int = -1  # control step, -1 = never
    value: float = 0.0
    stiffness: float = 0.0  # EVENT_WALL: N m/rad
    damping: float = 0.0  # EVENT_WALL: N m s/rad


@dataclass(frozen=True)
class PlantConfig:
    params: Params
    sensors: SensorOptions = SensorOptions()
    drive: DriveOptions | None = None  # None: the parameter file's [drive]
    events: tuple[Event, ...] = ()
    stop_motor_angle: float = -1.0
    log_every: int = 1
    substeps: int = field(default=0)  # 0: chosen from the fastest mode
    drive_first_order: bool = False  # a plant variant: first-order speed lag instead of the drive's PI
    engine: str = "compiled"  # the joint's multibody engine: "compiled" (triad_plant) or "mujoco"
    imu_estimator: bool = False  # theta and theta_dot through the bundle's imu_estimator (else true rate)
    command_delay: int = 0  # control periods between a command and the drive (csrc/sil_loop.c)
    parameters: tuple[float, ...] | None = (
        None  # run-time strings and follower (derive.functions.plant.PLANT_PARAMETERS):
    )
    # the loop runs triad_plant_parametric; params must agree with them

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise ValueError(f"engine = {self.engine!r}: expected one of {', '.join(ENGINES)}")

    def drive_gains(self) -> tuple[float, float]:
        if self.drive is None:
            return drive_gains(self.params)
        return drive_gains(self.params, self.drive.velocity_bandwidth_hz, self.drive.integral_corner_hz)
