"""What one scenario is: the Scenario type, the checks its fields pass on construction, and the
trajectories it can name (the TRAJECTORIES registry, filled by ``@trajectory(name)``).

The table of the paper's experiments is validate/experiments/scenarios.py; it lives apart so that the
data reads as data, while a field's meaning, its allowed values and the setpoints it yields are defined
once, here. The built-in trajectories are registered in this module too: a Scenario is checked against
TRAJECTORIES as it is built, so the registry must be complete wherever the type is imported.

Trajectories are sampled at the control rate as (q, qd, qdd), each n x 2.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from ..loop.plant import SensorOptions
from .waveforms import EXCITE_DURATION, TABLE_III, hold, multisine, ramp, smooth_moves, trapezoid_chirp

AMPLITUDE = 0.1  # rad (5.7 deg): inside the paper's +-6 deg dual-axis range
SETTLE_TIME = 1.0  # s at q = 0 before a trajectory starts; errors are measured after it

ROLL = [(0.0, 0.0), (AMPLITUDE, 0.0), (-AMPLITUDE, 0.0), (0.0, 0.0)]
PITCH = [(0.0, 0.0), (0.0, AMPLITUDE), (0.0, -AMPLITUDE), (0.0, 0.0)]
BOTH = [
    (0.0, 0.0),
    (AMPLITUDE, AMPLITUDE),
    (-AMPLITUDE, -AMPLITUDE),
    (AMPLITUDE, -AMPLITUDE),
    (-AMPLITUDE, AMPLITUDE),
    (0.0, 0.0),
]
WAYPOINTS = {"roll": ROLL, "pitch": PITCH, "both": BOTH}

Setpoints = tuple[np.ndarray, np.ndarray, np.ndarray]
TrajectoryFn = Callable[["Scenario", float, bool], Setpoints]
# Scenario.trajectory -> fn(scenario, rate, short): the body after the settle
TRAJECTORIES: dict[str, TrajectoryFn] = {}


def trajectory(*names: str) -> Callable[[TrajectoryFn], TrajectoryFn]:
    """Register a trajectory generator under each of names (it reads scenario.trajectory if it serves
    several)."""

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
STUDIES = ("feedforward",)  # studies a scenario can declare itself part of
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
    ok = (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(value)
        and (value > 0 if positive else value >= 0)
    )
    if not ok:
        what = "a finite number > 0" if positive else "a finite number >= 0"
        raise ValueError(
            f"scenario {sc.key!r}: {name} = {value!r}: expected {what}" + (" or None" if optional else "")
        )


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
    figure: FigureStyle = "tracking"  # closed-loop figure style: tracking (Fig. 16-19) or startup (Fig. 15)
    paper: str = ""  # what the paper reports for it
    param_changes: tuple = ()  # ((dotted key, value), ...) applied to the parameter file
    duration: float | None = None  # s of the hold or fmin_ramp trajectory (None: its default)
    imu_estimator: bool = False  # the joint angle through the bundle's IMU estimator
    plant: str | None = None  # the plant's own parameter file (None: the controller's)
    gains_from: str | None = None  # the auto gains synthesized for this parameter file instead
    stop_motor_angle: float | None = None  # rad: the run stops when a motor angle falls to it
    f_min_online: tuple[float, float] | None = None  # (s after the settle, N): the bundle's set_f_min mid-run
    error_after_s: float | None = None  # s: also the max error after this time (an adaptation's)
    studies: frozenset[str] = frozenset()  # studies that run it (of STUDIES), e.g. FEEDFORWARD_STUDY
    compare: PaperRow | None = None  # its row kind in the report's paper comparison (None: no row)
    support: bool = False  # the follower held still until the bundle's pretension ends (a hand, a latch)
    external: tuple = ()  # ((axis 0 roll / 1 pitch, from s, until s or None, N m), ...): a push
    # or a load on the follower (the SIL's EVENT_EXTERNAL_TORQUE)
    wall: tuple = ()  # ((axis, angle rad, stiffness N m/rad, damping N m s/rad), ...): an obstacle
    # in the follower's path (the SIL's EVENT_WALL), present from the start
    time_scale: float = 1.0  # the trajectory played this many times slower, q(t / k) (the settle
    # unchanged): an excitation slowed for a drive that cannot follow it
    amplitude_scale: float = 1.0  # the trajectory's angles (so its rates and accelerations) times this:
    # an excitation kept inside a joint's reachable range (runner.run_followed)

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
            raise ValueError(
                f"scenario {self.key!r}: initial_theta = {self.initial_theta!r}: expected 2 angles (rad)"
            )
        _number(self, "settle", self.settle, optional=False)
        _number(self, "duration", self.duration, positive=True)
        _number(self, "stop_motor_angle", self.stop_motor_angle)
        _number(self, "error_after_s", self.error_after_s)
        _number(self, "time_scale", self.time_scale, positive=True, optional=False)
        _number(self, "amplitude_scale", self.amplitude_scale, positive=True, optional=False)
        if not isinstance(self.imu_estimator, bool):
            raise ValueError(
                f"scenario {self.key!r}: imu_estimator = {self.imu_estimator!r}: expected True or False"
            )
        for push in self.external:
            if (
                len(push) != 4
                or push[0] not in (0, 1)
                or not push[1] >= 0
                or not (push[2] is None or push[2] > push[1])
            ):
                raise ValueError(
                    f"scenario {self.key!r}: external = {push!r}: expected (axis 0 or 1, from s >= 0, "
                    "until s > from or None, N m)"
                )
        for wall in self.wall:
            if len(wall) != 4 or wall[0] not in (0, 1) or not wall[2] > 0 or not wall[3] >= 0:
                raise ValueError(
                    f"scenario {self.key!r}: wall = {wall!r}: expected (axis 0 or 1, angle rad, "
                    "stiffness N m/rad > 0, damping N m s/rad >= 0)"
                )
        if self.f_min_online is not None:
            if len(self.f_min_online) != 2:
                raise ValueError(
                    f"scenario {self.key!r}: f_min_online = {self.f_min_online!r}: "
                    "expected (s after the settle, N) or None"
                )
            _number(self, "f_min_online[0]", self.f_min_online[0], optional=False)
            _number(self, "f_min_online[1]", self.f_min_online[1], positive=True, optional=False)

    def setpoints(self, rate: float, short: bool = False) -> Setpoints:
        """(q, qd, qdd) including the settle period; short: a few seconds for tests. With time_scale k the
        trajectory's body is q(t / k): generated at k x the rate, its rates divided by k, accelerations by
        k^2; with amplitude_scale a, a q(t / k)."""
        pre = hold(self.settle, rate)
        k = self.time_scale
        body = TRAJECTORIES[self.trajectory](self, rate * k, short)
        if k != 1.0:
            body = (body[0], body[1] / k, body[2] / k**2)
        if self.amplitude_scale != 1.0:
            body = tuple(self.amplitude_scale * b for b in body)
        q, qd, qdd = (np.vstack([a, b]) for a, b in zip(pre, body, strict=False))
        if short:
            n = int(min(len(q), (self.settle + 4.0) * rate))
            q, qd, qdd = q[:n], qd[:n], qdd[:n]
        return q, qd, qdd
