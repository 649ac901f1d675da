"""The tables of a parameter file, one frozen dataclass per table, every key declared once: its field's type,
:func:`key`'s kind (the check :mod:`derive.params.schema` applies), its unit, what it means and its default.
The loader's schema, its defaults and docs/parameters.md's key table are read off these declarations, so a
new key is one field here (derive/model/README.md, "Adding a physical term")."""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field
from typing import Any

# Kinds of a key's value; schema._check knows each.
POS = "positive"
NONNEG = "nonnegative"
ANY = "finite"
VEC3, MAT3, COUNT, WINDOW, ORDER = "vec3", "mat3", "int>=2", "window", "order"
RANGE, RANGE_POS, BOOL = "range", "range+", "bool"
GAINS, PREFIX, OUTPUT, CONTACT = "gains", "prefix", "output", "contact"

KEY = "derive.params.key"  # the metadata entry of a declared field


@dataclass(frozen=True)
class KeySpec:
    """A key's declaration: ``kind`` (schema._check), ``unit`` (SI, "" for none), ``meaning`` (the key
    table's last column) and ``computed``: how the loader computes the default when the field has none (or
    the text the table shows instead of the field's default)."""

    kind: str
    unit: str
    meaning: str
    computed: str = ""


def key(kind: str, unit: str, meaning: str, default: Any = MISSING, *, computed: str = "") -> Any:
    """A field that is a parameter-file key. Without ``default`` the key is required in its table, unless
    ``computed`` says how the loader derives it (derive.params.rules passes that value)."""
    metadata = {KEY: KeySpec(kind, unit, meaning, computed)}
    if default is MISSING:
        return field(metadata=metadata)
    return field(default=default, metadata=metadata)


@dataclass(frozen=True)
class Geometry:
    """Fig. 4: pivot to base centroid ``l1``, pivot to follower centroid ``l2``, exradius ``r`` (m)."""

    l1: float = key(POS, "m", "pivot to base-triangle centroid (Fig. 4)")
    l2: float = key(NONNEG, "m", "pivot to follower-triangle centroid (Fig. 4)")
    r: float = key(POS, "m", "exradius of both triangles (Fig. 4)")


@dataclass(frozen=True)
class Follower:
    """Follower segment: mass (kg), centre of mass rho (m, follower frame, from the follower-triangle
    centroid), inertia about the centre of mass (kg m^2, follower axes, full symmetric tensor), gravity
    (m/s^2, base frame)."""

    mass: float = key(POS, "kg", "the follower's mass")
    com: tuple[float, float, float] = key(
        VEC3, "m", "centre of mass, follower frame, from the follower-triangle centroid"
    )
    inertia: tuple[tuple[float, float, float], ...] = key(
        MAT3,
        "kg m^2",
        "inertia about the centre of mass, follower axes, full tensor; symmetric positive definite",
    )
    gravity: tuple[float, float, float] = key(VEC3, "m/s^2", "gravity, base frame")


@dataclass(frozen=True)
class StringParams:
    """TSA string bundle: unwound length l_u (m), helix radius r_s (m), number of strings n, load stiffness
    K_L (N/m), minimum allocated tension f_min (N)."""

    unwound_length: float = key(POS, "m", "l_u; must hold f_min at θ = 0 within the stroke [l_min, l_u]")
    radius: float = key(POS, "m", "r_s, the helix radius")
    count: int = key(COUNT, "", "strings per TSA")
    stiffness: float = key(POS, "N/m", "K_L, the load's stiffness")
    f_min: float = key(POS, "N", "the allocation's minimum tension")


@dataclass(frozen=True)
class Motor:
    """Motor (Faulhaber 1724 SR in the paper): rotor inertia J (kg m^2), Coulomb friction C (N m), torque
    constant K_t (N m/A), velocity and acceleration limits omega_s (rad/s), alpha_s (rad/s^2), current limit
    I_s (A), stall torque (N m)."""

    inertia: float = key(POS, "kg m^2", "rotor inertia J")
    coulomb_friction: float = key(NONNEG, "N m", "Coulomb friction C")
    torque_constant: float = key(POS, "N m/A", "K_t")
    max_velocity: float = key(POS, "rad/s", "ω_s")
    max_acceleration: float = key(POS, "rad/s^2", "α_s")
    max_current: float = key(POS, "A", "I_s")
    stall_torque: float = key(POS, "N m", "τ_s (f_max of eq. 13)")


@dataclass(frozen=True)
class Gains:
    """Joint PID gains of C1 (1/s^2, 1/s^3, 1/s)."""

    kp: float = key(NONNEG, "1/s^2", "C1's proportional gain")
    ki: float = key(NONNEG, "1/s^3", "C1's integral gain")
    kd: float = key(NONNEG, "1/s", "C1's derivative gain")


@dataclass(frozen=True, kw_only=True)
class Control:
    """Controller settings: rate (Hz), output mode, force gain k_ps, deadband b and h of eq. 12 (rad/s),
    windup and tracking PID gains. With ``gains = "auto"`` the file gives no gains: k_ps, k_ω and both PID
    sets are None until derive.synthesis.resolve fills them from the model."""

    rate: float = key(POS, "Hz", "the controller's call rate")
    output: str = key(OUTPUT, "", "what C4 commands: motor velocity or motor current")
    kps: float | None = key(POS, "(rad/s)/N or A/N", "C4's force gain k_ps")
    deadband: float = key(NONNEG, "rad/s", "b of eq. 12")
    deadband_h: float = key(NONNEG, "rad/s", "h of eq. 12; at most `control.deadband`")
    feedforward: bool = key(
        BOOL, "", "the model-based motor feedforward (beyond the paper; docs/control.md)", False
    )
    soft_start: float = key(
        NONNEG,
        "s",
        "after the pretension, C1's spring (k_p, k_i) fades in over this time, its damping k_d at once "
        "(beyond the paper; docs/control.md); 0 = the paper's step",
        0.0,
    )
    adapt: bool = key(
        BOOL,
        "",
        "the online estimate of the follower's base parameters (beyond the paper; docs/identification.md)",
        False,
    )
    gains: str = key(
        GAINS,
        "",
        '`"auto"`: synthesized at generation; then `control.kps`, `control.kw`, `[control.windup]`, '
        "`[control.tracking]` must be absent",
        "manual",
    )
    prefix: str = key(
        PREFIX,
        "",
        "names every C symbol, macro and file of the bundle (docs/firmware.md, named bundles)",
        "tsa",
    )
    kw: float | None = key(
        NONNEG,
        "A/(rad/s)",
        "current mode's motor-rate damping k_ω of C4, i = k_ps (f − f̂) − k_ω (ω̂ − ω_λ); "
        '0 = the paper\'s C4, and 0 unless `control.output = "current"`',
        0.0,
    )
    observer: bool = key(
        BOOL,
        "",
        "the external-torque observer and its contact flag (beyond the paper; docs/control.md)",
        False,
    )
    reject: bool = key(
        BOOL,
        "",
        "the observer's estimate, low-passed at its bandwidth, added to C2's torque; "
        "needs `control.observer`",
        False,
    )
    on_contact: str = key(
        CONTACT,
        "",
        'the reaction to the contact flag: `"continue"` (flag only), `"stop"` (hold the angle) or `"comply"` '
        "(yield: C1's position gains faded out, gravity compensation kept)",
        "continue",
    )
    # The [control.windup] and [control.tracking] tables (None until the synthesis with gains = "auto").
    windup: Gains | None = None
    tracking: Gains | None = None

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
    """The motor drive's velocity loop that the harness, the plant FMU and the gain synthesis assume
    ([drive], optional): a PI with k_p = 2 pi bandwidth J / K_t (A per rad/s) and its integral corner,
    k_i = 2 pi corner k_p (A per rad)."""

    velocity_bandwidth_hz: float = key(
        POS,
        "Hz",
        "the motor drive's velocity-PI bandwidth the harness, the plant FMU and the synthesis assume",
        100.0,
    )
    integral_corner_hz: float = key(NONNEG, "Hz", "that PI's integral corner", 10.0)


@dataclass(frozen=True)
class Sensors:
    """The bundle's joint-angle estimator ([sensors], optional): a causal Savitzky-Golay fit of order
    imu_order over the newest imu_window samples, evaluated at the newest (Section V-D, Fig. 26); and
    angle_noise (rad, std), the joint-angle sensor's noise that auto gains must tolerate (the synthesis's
    criterion 3: an encoder's 0.1 mrad admits gains a 0.5 mrad IMU does not). The window and order are the
    measured best under 150 instructions (docs/firmware.md); the noise is the harness's noisy IMU
    (validate/experiments/scenarios.py IMU_NOISE, the paper's BNO080 as the harness models it)."""

    imu_window: int = key(WINDOW, "", "the joint-angle estimator's Savitzky–Golay window (samples)", 5)
    imu_order: int = key(ORDER, "", "its polynomial order; less than `imu_window` − 1", 1)
    angle_noise: float = key(
        NONNEG, "rad", 'the joint-angle sensor\'s noise (std) that `gains = "auto"` must tolerate', 5e-4
    )


@dataclass(frozen=True)
class Envelope:
    """The payloads the joint must hold ([envelope], optional; the synthesis holds every corner): the
    follower's total mass (kg) and its centre of mass along the follower's axis, com_z (m), each a
    [min, max]; the inertia of a corner is the file's scaled by its mass (a payload of the same shape);
    stiffness_scale: the strings' K_L against the file's, [min, max] (default ±20 %)."""

    mass: tuple[float, float] = key(
        RANGE_POS, "kg", "the follower's total mass range the joint must hold (contains `follower.mass`)"
    )
    com_z: tuple[float, float] = key(
        RANGE, "m", "the centre of mass along the follower's axis (contains `follower.com[2]`)"
    )
    stiffness_scale: tuple[float, float] = key(
        RANGE_POS, "", "K_L against the file's; the synthesis holds every corner", (0.8, 1.2)
    )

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
class Observer:
    """The external-torque observer ([observer], optional; control.observer = true): bandwidth K_O / 2 pi
    (Hz), the load cells' and the joint rate's noise std (N, rad/s) the contact threshold is derived from, or
    a fixed threshold (N m); comply_time (s): with on_contact = "comply" C1's position gains fade out over it
    (and, after clear_contact, back in)."""

    bandwidth_hz: float = key(POS, "Hz", "the observer's K_O / 2π; below a quarter of `control.rate`", 10.0)
    threshold: float | None = key(
        POS,
        "N m",
        "a fixed contact threshold instead of the derived one (per axis)",
        None,
        computed='derived from the noise and the payload\'s uncertainty (bundle README, "External torque")',
    )
    force_noise: float = key(
        NONNEG, "N", "the load cells' noise (std) the contact threshold is derived from", 0.005
    )
    rate_noise: float = key(
        NONNEG, "rad/s", "the joint rate's noise (std) as the controller gets it (0: a rate sensor)", 0.0
    )
    comply_time: float = key(
        POS,
        "s",
        '`on_contact = "comply"`: C1\'s position gains fade out over it at contact (back in after '
        "clear_contact)",
        0.05,
    )


# Online f_min (tsa_controller_set_f_min): by default f_min may move within
# [F_MIN_LOW * f_min, F_MIN_HIGH * f_min], never below twice the slack threshold (a string at f_min must
# read clearly taut).
F_MIN_LOW, F_MIN_HIGH = 0.5, 1.5


# [limits] keys that only the bundle's fault checks and its online f_min read: never the model's functions,
# the synthesis or the certificate (tests/test_cache_key.py records every attribute those read), so the
# keys of their caches leave them out (Params.content_key; the noisy-sensor scenarios raise stuck_change).
FAULT_CHECK_ONLY = (
    "slack_force",
    "slack_time",
    "stuck_force",
    "stuck_change",
    "f_min_min",
    "f_min_max",
    "f_min_rate",
)


@dataclass(frozen=True, kw_only=True)
class Limits:
    """Fault thresholds: joint angle (rad), motor angle window (rad), slack string tension (N) and duration
    (s); a load cell whose reading moves less than stuck_force (N) over slack_time while the model's tension
    K_L (lambda - l_s) changed by more than stuck_change (N) is stuck. Online f_min (Section V-C): the
    controller accepts f_min in [f_min_min, f_min_max] (N) and ramps to it at f_min_rate (N/s)."""

    joint_angle: float = key(POS, "rad", "joint-angle fault threshold; the exports' joint range", 0.7854)
    motor_angle_min: float = key(NONNEG, "rad", "the motor-angle floor", 2.0 * math.pi)
    motor_angle_max: float = key(
        POS,
        "rad",
        "the motor-angle ceiling; at most the stroke-limit angle",
        computed="the angle at which the string reaches l_min",
    )
    slack_force: float = key(NONNEG, "N", "a string below it is slack", 0.5)
    slack_time: float = key(POS, "s", "for this long (at most 65535 control periods)", 0.05)
    stuck_force: float = key(POS, "N", "a load cell moving less than this over `slack_time` …", 1e-4)
    stuck_change: float = key(
        POS, "N", "… while the model's tension K_L (λ − l_s) changed by more is stuck", 0.005
    )
    f_min_min: float = key(
        POS,
        "N",
        "the least f_min `tsa_controller_set_f_min` accepts (more than `slack_force` when below f_min)",
        computed=f"min(f_min, max({F_MIN_LOW:g} f_min, 2 `slack_force`))",
    )
    f_min_max: float = key(
        POS,
        "N",
        "the largest it accepts (at least f_min; keeps the strings inside the stroke at θ = 0)",
        computed=f"{F_MIN_HIGH:g} f_min",
    )
    f_min_rate: float = key(POS, "N/s", "the rate the online f_min ramps at", 1.0)


# The two PID tables share Gains' declarations; the key table says which phase each is.
GAIN_PHASES = {"control.windup": "during the windup", "control.tracking": "while tracking"}

# The tables of a parameter file, in the order of docs/parameters.md; a dotted name is a sub-table.
TABLES: dict[str, type] = {
    "geometry": Geometry,
    "follower": Follower,
    "string": StringParams,
    "motor": Motor,
    "control": Control,
    "control.windup": Gains,
    "control.tracking": Gains,
    "drive": Drive,
    "sensors": Sensors,
    "envelope": Envelope,
    "observer": Observer,
    "limits": Limits,
}
OPTIONAL_TABLES = frozenset({"limits", "drive", "sensors", "envelope", "observer"})
