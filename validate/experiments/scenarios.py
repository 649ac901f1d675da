"""The paper's experiments as data: trajectories, parameter files, start states,
stop rules. Adding a scenario is adding an entry to SCENARIOS; adding a trajectory is a
function registered with ``@trajectory(name)``.

Trajectories are sampled at the control rate as (q, qd, qdd), each n x 2.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from ..loop.plant import SensorOptions
from .waveforms import (CHIRP_AMPLITUDE, EXCITE_AMPLITUDE, EXCITE_DURATION, EXCITE_FADE,  # noqa: F401 (re-exported)
                        EXCITE_FREQUENCIES, HOLD_TIME, MOVE_TIME, TABLE_III, chirp_cycle_samples, hold, multisine,
                        ramp, smooth_moves, trapezoid_chirp, trapezoid_segment)

AMPLITUDE = 0.1          # rad (5.7 deg): inside the paper's +-6 deg dual-axis range
SETTLE_TIME = 1.0        # s at q = 0 before a trajectory starts; errors are measured after it
FMIN_ONLINE_AT = 7.0     # s into fmin_online's ramp (about half-way to the stop rule at f_min = 3 N)
FMIN_ONLINE_TO = 3.5     # N
# A joint-angle sensor like the paper's IMU: Gaussian noise and quantization (rad). Its noise moves
# the model tension of the load-cell check by K_L |J| noise (about 13 N/rad here), so that check's
# limits.stuck_change must sit above it: 0.05 N (measured: 0.02 N still trips on this sensor).
IMU_NOISE = 0.0005
IMU_QUANTUM = 0.001
FORCE_NOISE = 0.005      # N, std: a load cell's noise (the identification experiment)
NOISY_IMU = SensorOptions(angle_noise=IMU_NOISE, angle_quantum=IMU_QUANTUM, seed=3)
NOISY_SENSOR_LIMITS = (("limits.stuck_change", 0.05),)
OBSERVER_ON = (("control.observer", True),)               # the external-torque observer compiled in
# The paper's follower is light (D about 3e-5 kg m^2): 3 mN m is what its cascade rides out fault-free
# (5 mN m sets it into a limit cycle that ends at the joint limit: docs/control.md, "External torque").
LOAD_STEP_NM = 0.003
# An obstacle half-way along the roll amplitude of `both` (0.1 rad): stiff against the follower (its natural
# frequency sqrt(k / D) about 120 rad/s on the paper's follower, an eighth of the control rate), damped at
# about half the critical.
WALL = (0, 0.05, 0.5, 0.004)          # axis, rad, N m/rad, N m s/rad
PUSH_NM = 0.003   # the load-cell check above the noise (see IMU_NOISE)
NOISY_SENSORS = SensorOptions(angle_noise=IMU_NOISE, angle_quantum=IMU_QUANTUM, force_noise=FORCE_NOISE, seed=5)


ROLL = [(0.0, 0.0), (AMPLITUDE, 0.0), (-AMPLITUDE, 0.0), (0.0, 0.0)]
PITCH = [(0.0, 0.0), (0.0, AMPLITUDE), (0.0, -AMPLITUDE), (0.0, 0.0)]
BOTH = [(0.0, 0.0), (AMPLITUDE, AMPLITUDE), (-AMPLITUDE, -AMPLITUDE), (AMPLITUDE, -AMPLITUDE),
        (-AMPLITUDE, AMPLITUDE), (0.0, 0.0)]
WAYPOINTS = {"roll": ROLL, "pitch": PITCH, "both": BOTH}

Setpoints = tuple[np.ndarray, np.ndarray, np.ndarray]
TrajectoryFn = Callable[["Scenario", float, bool], Setpoints]
TRAJECTORIES: dict[str, TrajectoryFn] = {}   # Scenario.trajectory -> fn(scenario, rate, short): the body after the settle


def trajectory(*names: str) -> Callable[[TrajectoryFn], TrajectoryFn]:
    """Register a trajectory generator under each of names (it reads scenario.trajectory if it serves several)."""
    def register(fn: TrajectoryFn) -> TrajectoryFn:
        for name in names:
            TRAJECTORIES[name] = fn
        return fn
    return register


@trajectory("hold")
def _hold(sc: Scenario, rate: float, short: bool) -> Setpoints:
    """q = 0 for the scenario's duration (3 s unless given): the startup experiments."""
    return hold(3.0 if sc.duration is None else sc.duration, rate)


@trajectory("roll", "pitch", "both")
def _waypoint_moves(sc: Scenario, rate: float, short: bool) -> Setpoints:
    """Fig. 16's smooth moves through the waypoints of the scenario's trajectory name."""
    return smooth_moves(WAYPOINTS[sc.trajectory], rate)


@trajectory("fmin_ramp")
def _fmin_ramp(sc: Scenario, rate: float, short: bool) -> Setpoints:
    """The f_min experiment's roll ramp for the scenario's duration (40 s unless given)."""
    return ramp(0, 1.0, rate, duration=40.0 if sc.duration is None else sc.duration)


@trajectory("excite")
def _excite(sc: Scenario, rate: float, short: bool) -> Setpoints:
    """The identification multi-sine (4 s when short)."""
    return multisine(rate, 4.0 if short else EXCITE_DURATION)


@trajectory("chirp_roll", "chirp_pitch")
def _chirp(sc: Scenario, rate: float, short: bool) -> Setpoints:
    """Table III's trapezoidal chirp on roll or pitch (only the last cycle when short)."""
    cycles = TABLE_III[-1:] if short else TABLE_III
    return trapezoid_chirp(0 if sc.trajectory == "chirp_roll" else 1, rate, cycles=cycles)


Start = Literal["wound", "unwound"]
FigureStyle = Literal["tracking", "startup"]
# The report's "paper vs this simulation" rows, in the table's order (validate/report/page.py builds each).
PaperRow = Literal["tracking_error", "windup_transition", "chirp_cycles", "follower_mass", "paper_simulation"]
STUDIES = ("feedforward",)                   # studies a scenario can declare itself part of
FEEDFORWARD_STUDY = frozenset({"feedforward"})


def _one_of(sc: Scenario, name: str, value, allowed: Iterable[str]) -> None:
    """ValueError naming the field, its value and the allowed values unless value is one of them."""
    allowed = sorted(allowed)
    if value not in allowed:
        raise ValueError(f"scenario {sc.key!r}: {name} = {value!r}: expected one of {', '.join(allowed)}")


def _number(sc: Scenario, name: str, value, positive: bool = False, optional: bool = True) -> None:
    """ValueError unless value is a finite number (> 0 if positive, >= 0 otherwise), or None if optional."""
    if value is None and optional:
        return
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
          and (value > 0 if positive else value >= 0))
    if not ok:
        what = "a finite number > 0" if positive else "a finite number >= 0"
        raise ValueError(f"scenario {sc.key!r}: {name} = {value!r}: expected {what}" + (" or None" if optional else ""))


@dataclass(frozen=True)
class Scenario:
    """One experiment. ``trajectory`` names a generator of TRAJECTORIES; ``start`` is "wound" (after the
    windup: the strings hold the follower at rest at initial_theta with the allocation's tensions, every one
    at f_min where gravity exerts no torque) or "unwound" (theta_s = 0, the paper's startup). Every field is
    checked on construction: a bad one is a ValueError naming it and the values it may take."""

    key: str
    title: str
    params: str = "params/paper.toml"
    trajectory: str = "both"
    start: Start = "wound"
    initial_theta: tuple[float, float] = (0.0, 0.0)
    settle: float = SETTLE_TIME
    sensors: SensorOptions = SensorOptions()
    figure: FigureStyle = "tracking"         # closed-loop figure style: tracking (Fig. 16-19) or startup (Fig. 15)
    paper: str = ""                          # what the paper reports for it
    param_changes: tuple = ()                # ((dotted key, value), ...) applied to the parameter file
    duration: float | None = None            # s of the hold or fmin_ramp trajectory (None: its default)
    imu_estimator: bool = False              # the joint angle through the bundle's IMU estimator
    plant: str | None = None                 # the plant's own parameter file (None: the controller's)
    gains_from: str | None = None            # the auto gains synthesized for this parameter file instead
    stop_motor_angle: float | None = None    # rad: the run stops when a motor angle falls to it
    f_min_online: tuple[float, float] | None = None   # (s after the settle, N): the bundle's set_f_min mid-run
    error_after_s: float | None = None       # s: also the max error after this time (an adaptation's)
    studies: frozenset[str] = frozenset()    # studies that run it (of STUDIES), e.g. FEEDFORWARD_STUDY
    compare: PaperRow | None = None          # its row kind in the report's paper comparison (None: no row)
    support: bool = False                    # the follower held still until every string carries f_min (a hand, a latch)
    external: tuple = ()                     # ((axis 0 roll / 1 pitch, from s, until s or None, N m), ...): a push
                                             # or a load on the follower (the SIL's EVENT_EXTERNAL_TORQUE)
    wall: tuple = ()                         # ((axis, angle rad, stiffness N m/rad, damping N m s/rad), ...): an obstacle
                                             # in the follower's path (the SIL's EVENT_WALL), present from the start
    time_scale: float = 1.0                  # the trajectory played this many times slower, q(t / k) (the settle
                                             # unchanged): an excitation slowed for a drive that cannot follow it

    def __post_init__(self) -> None:
        object.__setattr__(self, "studies", frozenset(self.studies))
        _one_of(self, "trajectory", self.trajectory, TRAJECTORIES)
        _one_of(self, "start", self.start, get_args(Start))
        _one_of(self, "figure", self.figure, get_args(FigureStyle))
        if self.compare is not None:
            _one_of(self, "compare", self.compare, get_args(PaperRow))
        for study in sorted(self.studies):
            _one_of(self, "studies", study, STUDIES)
        if len(self.initial_theta) != 2:
            raise ValueError(f"scenario {self.key!r}: initial_theta = {self.initial_theta!r}: expected 2 angles (rad)")
        _number(self, "settle", self.settle, optional=False)
        _number(self, "duration", self.duration, positive=True)
        _number(self, "stop_motor_angle", self.stop_motor_angle)
        _number(self, "error_after_s", self.error_after_s)
        _number(self, "time_scale", self.time_scale, positive=True, optional=False)
        if not isinstance(self.imu_estimator, bool):
            raise ValueError(f"scenario {self.key!r}: imu_estimator = {self.imu_estimator!r}: expected True or False")
        for push in self.external:
            if len(push) != 4 or push[0] not in (0, 1) or not push[1] >= 0 or not (push[2] is None or push[2] > push[1]):
                raise ValueError(f"scenario {self.key!r}: external = {push!r}: expected (axis 0 or 1, from s >= 0, "
                                 "until s > from or None, N m)")
        for wall in self.wall:
            if len(wall) != 4 or wall[0] not in (0, 1) or not wall[2] > 0 or not wall[3] >= 0:
                raise ValueError(f"scenario {self.key!r}: wall = {wall!r}: expected (axis 0 or 1, angle rad, "
                                 "stiffness N m/rad > 0, damping N m s/rad >= 0)")
        if self.f_min_online is not None:
            if len(self.f_min_online) != 2:
                raise ValueError(f"scenario {self.key!r}: f_min_online = {self.f_min_online!r}: "
                                 "expected (s after the settle, N) or None")
            _number(self, "f_min_online[0]", self.f_min_online[0], optional=False)
            _number(self, "f_min_online[1]", self.f_min_online[1], positive=True, optional=False)

    def setpoints(self, rate: float, short: bool = False) -> Setpoints:
        """(q, qd, qdd) including the settle period; short: a few seconds for tests. With time_scale k the
        trajectory's body is q(t / k): generated at k x the rate, its rates divided by k, accelerations by k^2."""
        pre = hold(self.settle, rate)
        k = self.time_scale
        body = TRAJECTORIES[self.trajectory](self, rate * k, short)
        if k != 1.0:
            body = (body[0], body[1] / k, body[2] / k**2)
        q, qd, qdd = (np.vstack([a, b]) for a, b in zip(pre, body))
        if short:
            n = int(min(len(q), (self.settle + 4.0) * rate))
            q, qd, qdd = q[:n], qd[:n], qdd[:n]
        return q, qd, qdd


SCENARIOS: dict[str, Scenario] = {s.key: s for s in [
    Scenario("startup", "Startup from unwound strings (Fig. 15)", trajectory="hold", start="unwound", settle=0.0,
             figure="startup", duration=3.0, compare="windup_transition",
             paper="windup gains until the first zero crossing of the angle error, then tracking"),
    Scenario("startup_offset", "Startup from unwound strings, joint resting at (1.7, -1.1) deg", trajectory="hold",
             start="unwound", initial_theta=(0.03, -0.02), settle=0.0, figure="startup", duration=3.0,
             compare="windup_transition",
             paper="windup gains until the first zero crossing of the angle error, then tracking"),
    Scenario("startup_supported", "Startup from unwound strings, the follower held at (1.7, -1.1) deg until its "
             "strings are taut", trajectory="hold", start="unwound", initial_theta=(0.03, -0.02), settle=0.0,
             figure="startup", duration=3.0, support=True,
             paper="beyond the paper: a follower whose weight pulls it over is held while the strings take it up"),
    Scenario("roll", "Roll trajectory (Fig. 16, column 1)", trajectory="roll", studies=FEEDFORWARD_STUDY,
             compare="tracking_error", paper="experimental tracking within +-1.8 deg"),
    Scenario("pitch", "Pitch trajectory (Fig. 16, column 2)", trajectory="pitch", studies=FEEDFORWARD_STUDY,
             compare="tracking_error", paper="experimental tracking within +-1.8 deg"),
    Scenario("both", "Pitch and roll trajectory (Fig. 16, column 3)", trajectory="both", studies=FEEDFORWARD_STUDY,
             compare="tracking_error", paper="experimental tracking within +-1.8 deg"),
    Scenario("both_noisy_imu", "Pitch and roll trajectory with a noisy, quantized joint-angle sensor",
             trajectory="both", sensors=NOISY_IMU, param_changes=NOISY_SENSOR_LIMITS, studies=FEEDFORWARD_STUDY,
             paper="the BNO080's accelerometer angle was of poor resolution (Fig. 26)"),
    Scenario("both_noisy_imu_filtered", "Pitch and roll, noisy IMU through the bundle's estimator", trajectory="both",
             sensors=NOISY_IMU, param_changes=NOISY_SENSOR_LIMITS, imu_estimator=True, studies=FEEDFORWARD_STUDY,
             paper="Fig. 26: the accelerometer angle smoothed by a Savitzky-Golay filter"),
    Scenario("chirp_roll", "Trapezoidal chirp on roll, Table III (Fig. 18)", trajectory="chirp_roll",
             studies=FEEDFORWARD_STUDY, compare="chirp_cycles",
             paper="tracking error increasing marginally with velocity and acceleration"),
    Scenario("chirp_pitch", "Trapezoidal chirp on pitch, Table III (Fig. 18)", trajectory="chirp_pitch",
             studies=FEEDFORWARD_STUDY, compare="chirp_cycles",
             paper="tracking error increasing marginally with velocity and acceleration"),
    Scenario("mass_none", "No added mass, Table IV (Fig. 19)", params="params/mass_none.toml",
             studies=FEEDFORWARD_STUDY, compare="follower_mass",
             paper="k_p = 3e4 tracks; k_p = 1000 tracks poorly"),
    Scenario("mass_plus100", "+100 g, Table IV (Fig. 19)", params="params/mass_plus100.toml",
             studies=FEEDFORWARD_STUDY, compare="follower_mass",
             paper="k_p = 3e4 cannot reach a steady state; k_p = 1000 tracks"),
    Scenario("mass_plus200", "+200 g, Table IV (Fig. 19)", params="params/mass_plus200.toml",
             studies=FEEDFORWARD_STUDY, compare="follower_mass",
             paper="k_p = 3e4 cannot reach a steady state; k_p = 1000 tracks"),
    Scenario("mass_plus300", "+300 g, Table IV (Fig. 19)", params="params/mass_plus300.toml",
             studies=FEEDFORWARD_STUDY, compare="follower_mass",
             paper="k_p = 3e4 cannot reach a steady state; k_p = 1000 tracks"),
    Scenario("sim_current", "The paper's simulation configuration: current mode, k_ps = 19",
             params="params/paper_simulation.toml", studies=FEEDFORWARD_STUDY, compare="paper_simulation",
             paper="simulation error very small (Fig. 16)"),
    Scenario("fmin_online", "Online f_min: 3.0 -> 3.5 N mid-way through the f_min experiment's roll ramp",
             trajectory="fmin_ramp", duration=40.0, stop_motor_angle=2 * math.pi,
             f_min_online=(FMIN_ONLINE_AT, FMIN_ONLINE_TO),
             paper="Section V-C, Fig. 24: the stroke window shifted in operation; Fig. 17: 4-6 deg of range per N"),
    Scenario("adapt_mass", "Adaptation: the light follower's bundle with a 60-330 g [envelope] (mass_envelope) on the +300 g plant, noisy sensors",
             params="params/mass_envelope.toml", sensors=NOISY_SENSORS, param_changes=NOISY_SENSOR_LIMITS,
             plant="params/mass_plus300.toml", error_after_s=4.0,
             paper="Section V-E asks for control less dependent on the follower's mass and inertia"),
    Scenario("adapt_mass_fixed", "The same bundle and gains without the adaptation (control.adapt = false)",
             params="params/mass_envelope.toml", sensors=NOISY_SENSORS,
             param_changes=NOISY_SENSOR_LIMITS + (("control.adapt", False),),
             plant="params/mass_plus300.toml", gains_from="params/mass_envelope.toml", error_after_s=4.0,
             paper="Section V-E asks for control less dependent on the follower's mass and inertia"),
    Scenario("load_step", f"Pitch and roll with a sustained {LOAD_STEP_NM * 1e3:g} mN m roll torque on the follower from 4 s, observed",
             params="params/paper_auto.toml", param_changes=OBSERVER_ON, external=((0, 4.0, None, LOAD_STEP_NM),),
             paper="beyond the paper (Section V-E): the momentum observer's estimate of an external torque"),
    Scenario("load_step_reject", "As load_step, the observed torque added to C2's (control.reject)",
             params="params/paper_auto.toml", param_changes=OBSERVER_ON + (("control.reject", True),),
             external=((0, 4.0, None, LOAD_STEP_NM),),
             paper="beyond the paper (Section V-E): disturbance rejection with the observer's estimate"),
    Scenario("push", f"Pitch and roll with a 50 ms, {PUSH_NM * 1e3:g} mN m pitch push at 3 s", params="params/paper_auto.toml",
             param_changes=OBSERVER_ON, external=((1, 3.0, 3.05, PUSH_NM),),
             paper="beyond the paper (Section V-E): a push on the follower, detected as a contact"),
    Scenario("push_stop", "As push, the joint told to stop where the contact was seen (control.on_contact = \"stop\")",
             params="params/paper_auto.toml", param_changes=OBSERVER_ON + (("control.on_contact", "stop"),),
             external=((1, 3.0, 3.05, PUSH_NM),),
             paper="beyond the paper (Section V-E): hold the angle at contact"),
    Scenario("excite", "Identification: multi-sine on both axes, noisy sensors",
             trajectory="excite", sensors=SensorOptions(angle_noise=IMU_NOISE, force_noise=FORCE_NOISE, seed=7),
             param_changes=NOISY_SENSOR_LIMITS, studies=FEEDFORWARD_STUDY,
             paper="beyond the paper: the log for python -m validate identify"),
    Scenario("wall", f"Pitch and roll with an obstacle at roll = {WALL[1]:g} rad in the follower's path, observed",
             params="params/paper_auto.toml", param_changes=OBSERVER_ON, wall=(WALL,),
             paper="beyond the paper (Section V-E): a segment that meets an obstacle (a pipe wall, the ground)"),
    Scenario("wall_comply", "As wall, the joint told to yield at contact (control.on_contact = \"comply\")",
             params="params/paper_auto.toml", param_changes=OBSERVER_ON + (("control.on_contact", "comply"),), wall=(WALL,),
             paper="beyond the paper (Section V-E): yield to an obstacle, gravity compensation kept"),
    Scenario("wall_stop", "As wall, the joint told to stop where the contact was seen (control.on_contact = \"stop\")",
             params="params/paper_auto.toml", param_changes=OBSERVER_ON + (("control.on_contact", "stop"),), wall=(WALL,),
             paper="beyond the paper (Section V-E): hold the angle at contact"),
]}

FMIN_VALUES = (3.0, 3.1, 3.2, 3.3, 3.4, 3.5)
PAPER_FMIN_SLOPES = {"upper": 4.004, "lower": -6.062}   # deg/N, Section IV-C.2
PAPER_TRACKING_BOUND_DEG = 1.8
