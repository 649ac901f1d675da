"""The typed parameter set (SI units) and its error: what every stage downstream receives."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any


class ParamsError(ValueError):
    """A parameter file is invalid; ``str(err)`` is the one-line user message."""

    def __init__(self, key: str, value: Any, expected: str, source: str = "") -> None:
        self.key, self.value, self.expected = key, value, expected
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{key} = {_show(value)}: expected {expected}")


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _scaled(row: tuple[float, float, float], scale: float) -> tuple[float, float, float]:
    return scale * row[0], scale * row[1], scale * row[2]


@dataclass(frozen=True)
class Geometry:
    """Fig. 4: pivot to base centroid ``l1``, pivot to follower centroid ``l2``, exradius ``r`` (m)."""

    l1: float
    l2: float
    r: float


@dataclass(frozen=True)
class Follower:
    """Follower segment: mass (kg), centre of mass rho (m, follower frame, from the
    follower-triangle centroid), inertia about the centre of mass (kg m^2, follower
    axes, full symmetric tensor), gravity (m/s^2, base frame)."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]
    gravity: tuple[float, float, float]


@dataclass(frozen=True)
class StringParams:
    """TSA string bundle: unwound length l_u (m), helix radius r_s (m), number of
    strings n, load stiffness K_L (N/m), minimum allocated tension f_min (N)."""

    unwound_length: float
    radius: float
    count: int
    stiffness: float
    f_min: float


@dataclass(frozen=True)
class Motor:
    """Motor (Faulhaber 1724 SR in the paper): rotor inertia J (kg m^2), Coulomb
    friction C (N m), torque constant K_t (N m/A), velocity and acceleration limits
    omega_s (rad/s), alpha_s (rad/s^2), current limit I_s (A), stall torque (N m)."""

    inertia: float
    coulomb_friction: float
    torque_constant: float
    max_velocity: float
    max_acceleration: float
    max_current: float
    stall_torque: float


@dataclass(frozen=True)
class Gains:
    """Joint PID gains of C1 (1/s^2, 1/s^3, 1/s)."""

    kp: float
    ki: float
    kd: float


@dataclass(frozen=True)
class Control:
    """Controller settings: rate (Hz), output mode, force gain k_ps, deadband b and h
    of eq. 12 (rad/s), windup and tracking PID gains. With ``gains = "auto"`` the file
    gives no gains: k_ps, k_ω and both PID sets are None until derive.synthesis.resolve
    fills them from the model."""

    rate: float
    output: str
    kps: float | None
    deadband: float
    deadband_h: float
    windup: Gains | None
    tracking: Gains | None
    feedforward: bool = False  # beyond the paper: model-based motor feedforward (templates/c README)
    gains: str = "manual"  # "manual" (the file's numbers) or "auto" (synthesized at generation)
    kw: float | None = 0.0  # A per rad/s: current mode's motor-rate damping (0 = the paper's C4)
    prefix: str = "tsa"  # every C symbol of the bundle starts with it (derive.codegen.naming)
    adapt: bool = (
        False  # beyond the paper: online estimate of the follower's base parameters (templates/c README)
    )
    observer: bool = (
        False  # beyond the paper (Section V-E): the external-torque observer and its contact flag
    )
    reject: bool = False  # the observer's estimate added to C2's torque (disturbance rejection)
    on_contact: str = (
        "continue"  # the reaction to the contact flag: "continue" (flag only), "stop" (hold there) or
    )
    # "comply" (yield: C1's position gains faded out over observer.comply_time)

    @property
    def resolved(self) -> bool:
        return (
            self.kps is not None
            and self.windup is not None
            and self.tracking is not None
            and self.kw is not None
        )

    def resolved_gains(self) -> tuple[float, Gains, Gains, float]:
        """(k_ps, windup, tracking, k_w) once every gain is set (by the file, or by the synthesis for
        ``gains = "auto"``); ValueError before."""
        if self.kps is None or self.windup is None or self.tracking is None or self.kw is None:
            raise ValueError('control: gains not resolved yet (gains = "auto" before the synthesis)')
        return self.kps, self.windup, self.tracking, self.kw

    @property
    def dt(self) -> float:
        return 1.0 / self.rate


@dataclass(frozen=True)
class Drive:
    """The motor drive's velocity loop that the harness, the plant FMU and the gain synthesis
    assume ([drive], optional): a PI with k_p = 2 pi bandwidth J / K_t (A per rad/s) and its
    integral corner, k_i = 2 pi corner k_p (A per rad)."""

    velocity_bandwidth_hz: float = 100.0
    integral_corner_hz: float = 10.0


@dataclass(frozen=True)
class Sensors:
    """The bundle's joint-angle estimator ([sensors], optional): a causal Savitzky-Golay fit of order
    imu_order over the newest imu_window samples, evaluated at the newest (Section V-D, Fig. 26); and
    angle_noise (rad, std), the joint-angle sensor's noise that auto gains must tolerate (the synthesis's
    criterion 3: an encoder's 0.1 mrad admits gains a 0.5 mrad IMU does not)."""

    imu_window: int = 5
    imu_order: int = 1
    angle_noise: float = 5e-4


@dataclass(frozen=True)
class Observer:
    """The external-torque observer ([observer], optional; control.observer = true): bandwidth K_O / 2 pi
    (Hz), the load cells' and the joint rate's noise std (N, rad/s) the contact threshold is derived from, or
    a fixed threshold (N m); comply_time (s): with on_contact = "comply" C1's position gains fade out over it.
    """

    bandwidth_hz: float = 10.0
    force_noise: float = 0.005
    rate_noise: float = 0.0
    threshold: float | None = None
    comply_time: float = 0.05


@dataclass(frozen=True)
class Envelope:
    """The payloads the joint must hold ([envelope], optional; the synthesis holds every corner): the
    follower's total mass (kg) and its centre of mass along the follower's axis, com_z (m), each a
    [min, max]; the inertia of a corner is the file's scaled by its mass (a payload of the same shape);
    stiffness_scale: the strings' K_L against the file's, [min, max] (default ±20 %)."""

    mass: tuple[float, float]
    com_z: tuple[float, float]
    stiffness_scale: tuple[float, float] = (0.8, 1.2)

    @property
    def design_mass(self) -> float:
        """kg: the controller's model carries the geometric mean of the mass range, so that its worst ratio to
        a corner's (and its inertia's, which scales with it) is the smallest, sqrt(max/min) either way."""
        return float((self.mass[0] * self.mass[1]) ** 0.5)

    @property
    def design_com_z(self) -> float:
        """m: the controller's model puts the centre of mass at the middle of the com_z range."""
        return 0.5 * (self.com_z[0] + self.com_z[1])


@dataclass(frozen=True)
class Limits:
    """Fault thresholds: joint angle (rad), motor angle window (rad), slack string
    tension (N) and duration (s); a load cell whose reading moves less than
    stuck_force (N) over slack_time while the model's tension K_L (lambda - l_s)
    changed by more than stuck_change (N) is stuck. Online f_min (Section V-C): the controller accepts
    f_min in [f_min_min, f_min_max] (N) and ramps to it at f_min_rate (N/s)."""

    joint_angle: float
    motor_angle_min: float
    motor_angle_max: float
    slack_force: float
    slack_time: float
    stuck_force: float = 1e-4
    stuck_change: float = 0.005
    f_min_min: float = 1.5
    f_min_max: float = 4.5
    f_min_rate: float = 1.0


@dataclass(frozen=True)
class Params:
    """One parameter file, validated. ``sha256`` is the hash of the file's bytes."""

    name: str
    geometry: Geometry
    follower: Follower
    string: StringParams
    motor: Motor
    control: Control
    limits: Limits
    drive: Drive = Drive()
    source: str = ""
    sha256: str = ""
    raw: dict = field(default_factory=dict, repr=False, compare=False)
    sensors: Sensors = Sensors()
    envelope: Envelope | None = None
    observer: Observer = Observer()

    def controller_view(self) -> Params:
        """The follower the controller's model assumes (C2, C3, the feedforward, the observer, the
        adaptation's prior). Without an [envelope] it is the file's; with one it is the envelope's design
        point (mass Envelope.design_mass with the file's inertia scaled by it, a payload of the same shape,
        and com_z Envelope.design_com_z), so that no declared payload is far from the model: for a 60-330 g
        envelope the pivot inertia the model assumes is within 6x of every corner's, against 28x from the bare
        follower, and C1's PID (whose (s + omega)^3 placement needs the plant's inertia within 9x of the
        model's) holds them all. The plant, the joint's model functions and the file's own follower are
        unchanged."""
        env = self.envelope
        if env is None:
            return self
        f = self.follower
        scale = env.design_mass / f.mass
        follower = replace(
            f,
            mass=env.design_mass,
            com=(f.com[0], f.com[1], env.design_com_z),
            inertia=tuple(_scaled(row, scale) for row in f.inertia),
        )
        return replace(self, follower=follower)
