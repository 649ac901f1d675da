"""The setpoint waveforms the scenarios are made of, sampled at the control rate as (q, qd, qdd), each n x 2:
smooth moves between waypoints, the trapezoidal chirp of Table III, the f_min experiment's ramp, the
identification's multi-sine, a hold."""

from __future__ import annotations

import math

import numpy as np

MOVE_TIME = 2.0  # s, one smooth move between waypoints
HOLD_TIME = 1.0  # s, hold at each waypoint


def smooth_moves(
    waypoints: list[tuple[float, float]], rate: float, move: float = MOVE_TIME, hold: float = HOLD_TIME
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic (minimum-jerk) moves between waypoints, each followed by a hold:
    a smooth second-order setpoint with continuous q, qd and qdd."""
    qs, qds, qdds = [], [], []
    n_move, n_hold = int(round(move * rate)), int(round(hold * rate))
    s = np.arange(1, n_move + 1) / n_move
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    dblend = (30 * s**2 - 60 * s**3 + 30 * s**4) / move
    ddblend = (60 * s - 180 * s**2 + 120 * s**3) / move**2
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        a, b = np.array(a), np.array(b)
        qs.append(a + np.outer(blend, b - a))
        qds.append(np.outer(dblend, b - a))
        qdds.append(np.outer(ddblend, b - a))
        qs.append(np.tile(b, (n_hold, 1)))
        qds.append(np.zeros((n_hold, 2)))
        qdds.append(np.zeros((n_hold, 2)))
    return np.vstack(qs), np.vstack(qds), np.vstack(qdds)


def trapezoid_segment(q0: float, q1: float, v: float, a: float, rate: float):
    """A trapezoidal velocity profile from q0 to q1 (triangular if v is not reached)."""
    d = abs(q1 - q0)
    sign = 1.0 if q1 >= q0 else -1.0
    t_acc = v / a
    if a * t_acc**2 > d:  # triangular
        t_acc = math.sqrt(d / a)
        v = a * t_acc
    t_cruise = (d - a * t_acc**2) / v
    total = 2 * t_acc + t_cruise
    t = np.arange(1, int(math.ceil(total * rate)) + 1) / rate
    t = np.minimum(t, total)
    pos = np.where(
        t < t_acc,
        0.5 * a * t**2,
        np.where(t < t_acc + t_cruise, 0.5 * a * t_acc**2 + v * (t - t_acc), d - 0.5 * a * (total - t) ** 2),
    )
    vel = np.where(t < t_acc, a * t, np.where(t < t_acc + t_cruise, v, a * (total - t)))
    acc = np.where(t < t_acc, a, np.where(t < t_acc + t_cruise, 0.0, -a))
    acc = np.where(t >= total, 0.0, acc)
    return q0 + sign * pos, sign * vel, sign * acc


# Table III: max velocity (rad/s) and acceleration (rad/s^2) of the four cycles, +-0.2 rad.
TABLE_III = ((0.01, 0.00125), (0.03, 0.02125), (0.05, 0.04125), (0.07, 0.06125))
CHIRP_AMPLITUDE = 0.2


def trapezoid_chirp(axis: int, rate: float, amplitude: float = CHIRP_AMPLITUDE, cycles=TABLE_III):
    """Table III: each cycle goes 0 -> +A -> -A -> 0 with that cycle's trapezoidal profile."""
    parts = []
    for v, a in cycles:
        for q0, q1 in ((0.0, amplitude), (amplitude, -amplitude), (-amplitude, 0.0)):
            parts.append(trapezoid_segment(q0, q1, v, a, rate))
    q1d = np.concatenate([p[0] for p in parts])
    qd1d = np.concatenate([p[1] for p in parts])
    qdd1d = np.concatenate([p[2] for p in parts])
    out = [np.zeros((len(q1d), 2)) for _ in range(3)]
    for arr, src in zip(out, (q1d, qd1d, qdd1d), strict=True):
        arr[:, axis] = src
    return tuple(out)


def chirp_cycle_samples(rate: float, amplitude: float = CHIRP_AMPLITUDE, cycles=TABLE_III) -> list[int]:
    """Number of samples in each cycle of trapezoid_chirp."""
    return [
        sum(
            len(trapezoid_segment(q0, q1, v, a, rate)[0])
            for q0, q1 in ((0.0, amplitude), (amplitude, -amplitude), (-amplitude, 0.0))
        )
        for v, a in cycles
    ]


def ramp(
    axis: int,
    direction: float,
    rate: float,
    velocity: float = 0.02,
    accel: float = 0.02,
    duration: float = 60.0,
):
    """The f_min experiment's setpoint: a short acceleration, then a constant-velocity ramp."""
    t = np.arange(1, int(duration * rate) + 1) / rate
    t_acc = velocity / accel
    pos = np.where(t < t_acc, 0.5 * accel * t**2, 0.5 * accel * t_acc**2 + velocity * (t - t_acc))
    vel = np.where(t < t_acc, accel * t, velocity)
    acc = np.where(t < t_acc, accel, 0.0)
    out = [np.zeros((len(t), 2)) for _ in range(3)]
    for arr, src in zip(out, (pos, vel, acc), strict=True):
        arr[:, axis] = direction * src
    return tuple(out)


# The identification experiment: per axis a sum of sines at frequencies no other component shares
# (Hz), with random-free fixed phases (Schroeder-like), faded in over EXCITE_FADE s.
EXCITE_FREQUENCIES = ((0.11, 0.37, 0.83, 1.7), (0.17, 0.47, 1.1, 2.3))
EXCITE_AMPLITUDE = 0.05  # rad per component: at most 0.2 rad on an axis
EXCITE_DURATION = 20.0  # s
EXCITE_FADE = 1.0  # s


def multisine(rate: float, duration: float = EXCITE_DURATION):
    """(q, qd, qdd) of the excite scenario, analytic derivatives of the faded multi-sine."""
    t = np.arange(1, int(round(duration * rate)) + 1) / rate
    s = np.clip(t / EXCITE_FADE, 0.0, 1.0)
    w, dw, ddw = (
        10 * s**3 - 15 * s**4 + 6 * s**5,
        (30 * s**2 - 60 * s**3 + 30 * s**4) / EXCITE_FADE,
        (60 * s - 180 * s**2 + 120 * s**3) / EXCITE_FADE**2,
    )
    dw, ddw = np.where(s < 1, dw, 0.0), np.where(s < 1, ddw, 0.0)
    q, qd, qdd = (np.zeros((len(t), 2)) for _ in range(3))
    for axis, freqs in enumerate(EXCITE_FREQUENCIES):
        for k, f in enumerate(freqs):
            om, ph = 2 * math.pi * f, math.pi * k * (k + 1) / len(freqs)
            x, dx, ddx = (
                EXCITE_AMPLITUDE * np.sin(om * t + ph),
                EXCITE_AMPLITUDE * om * np.cos(om * t + ph),
                -EXCITE_AMPLITUDE * om**2 * np.sin(om * t + ph),
            )
            q[:, axis] += w * x
            qd[:, axis] += dw * x + w * dx
            qdd[:, axis] += ddw * x + 2 * dw * dx + w * ddx
    return q, qd, qdd


def hold(duration: float, rate: float):
    n = int(round(duration * rate))
    return np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
