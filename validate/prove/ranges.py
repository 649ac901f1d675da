"""The input ranges of make prove's driver, from the parameter file (issue 30's list): joint angles to 2x the
joint limit, rates to 2x the joint's drive velocity, forces from -f_max to 2 f_max, motor angles to 2x the
stroke-limit angle (either sign), setpoints over the joint range, set_f_min over 0 .. 2x f_min_max (its
refusals included) and torque offsets to 2x the joint's effort."""

from __future__ import annotations

from derive.params import Params
from derive.targets.rigid_body import export_limits


def input_ranges(p: Params) -> dict[str, tuple[float, float]]:
    """(lo, hi) per driver input: ``sp.q`` .. ``m.motor_angle`` (per element), ``f_min``, ``torque_offset``.

    Drive limits are export_limits' (the wound rest state): velocity omega_s h0 / |J|, effort and
    f_max = tau_s / h0. The setpoint's acceleration goes to 2x the largest the effort gives the lightest
    axis (effort / I of the follower about its centre of mass: an upper bound of the pivot's)."""
    lim = export_limits(p)
    joint = p.limits.joint_angle
    rate = 2.0 * max(lim.velocity)
    inertia = min(p.follower.inertia[0][0], p.follower.inertia[1][1])
    accel = 2.0 * max(lim.effort) / inertia
    motor = 2.0 * p.limits.motor_angle_max
    return {
        "sp.q": (-joint, joint),
        "sp.qd": (-rate, rate),
        "sp.qdd": (-accel, accel),
        "m.theta": (-2.0 * joint, 2.0 * joint),
        "m.theta_dot": (-rate, rate),
        "m.force": (-lim.f_max, 2.0 * lim.f_max),
        "m.motor_angle": (-motor, motor),
        "f_min": (0.0, 2.0 * p.limits.f_min_max),
        "torque_offset": (-2.0 * max(lim.effort), 2.0 * max(lim.effort)),
    }
