"""The joint as a rigid-body description for other engines (MJCF, URDF): frames, anchors, the
follower's inertial, gravity, all as plain numbers taken from the transform chain of eq. 3.

Frames: the base frame at the base-triangle centroid (z towards the pivot); the pivot at
(0, 0, l_1); roll theta_1 about the base y, pitch theta_2 about the rotated x (the order of
``derive.model.kinematics.joint_transform``); the follower body's frame at the pivot after both
rotations, so that its triangle's centroid is at (0, 0, l_2) and its centre of mass at
(0, 0, l_2) + rho, with the inertia about the centre of mass in these axes (eq. 5).

The exports' drive limits (:func:`export_limits`) are taken at one representative state, the wound
rest state: theta = 0 with every string at f_min, its motor angle theta_s0 from eq. 1 inverted
(``wound_motor_angles``) and its transmission h0 = h(theta_s0) of eq. 7. There
f_max = tau_s / h0 (eq. 13: the stall torque's tension); a joint's effort is the largest |(J_Lambda^T f)_i|
over pull-only tensions 0 <= f_n <= f_max at theta = 0, f_max max(sum_n max(0, J_in), sum_n max(0, -J_in));
its velocity is the largest rate the motors allow when that joint moves alone,
omega_s min_n h0 / |J_in| (string n shortens at J_in thetadot_i, a motor winds it at most at h0 omega_s).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import sympy as sp

from ..model import symbols as S
from ..model.kinematics import STRING_NAMES, VERTEX_ANGLES, jacobian, rot_z, string_lengths, translate
from ..model.plant_numbers import wound_motor_angles
from ..model.tsa import transmission
from ..params import Params, ParamsError

# The URDF's cross (roll_link, between the two hinges) is massless in the model; MuJoCo's URDF compiler
# refuses a moving body whose mass or inertia is below mjMINVAL (1e-15), so it gets a negligible but valid
# inertial at the pivot: 1e-12 kg with an isotropic 1e-14 kg m^2. At the pivot it lies on both of its joint's
# axes: in the single joint it adds CROSS_INERTIA to M[0][0] alone (3.1e-10 to 3.3e-10 of the paper's M) and
# no gravity or Coriolis term; in an arm it adds CROSS_MASS d^2 to the joints upstream at a distance d (below
# 1e-13 kg m^2 for d < 0.3 m). The MJCF keeps the file's dynamics exactly (no cross body).
CROSS_MASS = 1e-12  # kg
CROSS_INERTIA = 1e-14  # kg m^2, ixx = iyy = izz


@dataclass(frozen=True)
class ExportLimits:
    """The drive limits the exports state, at the wound rest state (the module docstring's formulas)."""

    rest_motor_angle: float  # rad: theta_s0, every string at f_min at theta = 0
    rest_transmission: float  # m/rad: h0 = h(theta_s0), eq. 7
    f_max: float  # N: tau_s / h0, the MJCF actuators' ctrlrange and forcerange
    effort: tuple[float, float]  # N m: URDF effort of roll, pitch
    velocity: tuple[float, float]  # rad/s: URDF velocity of roll, pitch


@dataclass(frozen=True)
class Anchor:
    string: str  # top, left, right
    base: tuple[float, float, float]  # in the base frame, m
    follower: tuple[float, float, float]  # in the follower body's frame (at the pivot), m


@dataclass(frozen=True)
class RigidJoint:
    name: str
    l1: float
    com: tuple[float, float, float]  # follower body frame, m
    mass: float
    inertia: tuple[tuple[float, ...], ...]  # about the centre of mass, follower axes, kg m^2
    gravity: tuple[float, float, float]  # base frame, m/s^2
    anchors: tuple[Anchor, ...]
    radius: float  # triangle exradius, for the visuals
    l2: float
    joint_limit: float  # rad: limits.joint_angle
    drive: ExportLimits | None = None  # the actuators' and joints' drive limits
    cross_mass: float = CROSS_MASS  # kg: the URDF cross's inertial
    cross_inertia: float = CROSS_INERTIA  # kg m^2

    @property
    def full_inertia(self) -> tuple[float, ...]:
        """(I11, I22, I33, I12, I13, I23): MJCF's fullinertia order."""
        i = self.inertia
        return (i[0][0], i[1][1], i[2][2], i[0][1], i[0][2], i[1][2])


def triple(v: Iterable[float]) -> tuple[float, float, float]:
    """A 3-vector as a tuple of three floats."""
    x, y, z = (float(c) for c in v)
    return x, y, z


def _vector(m: sp.Matrix, numbers: dict) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in m[0:3, 3].xreplace(numbers))
    return x, y, z


def rigid_joint(p: Params) -> RigidJoint:
    numbers = S.values(p)
    anchors = tuple(
        Anchor(
            name,
            _vector(rot_z(phi) * translate(y=S.r), numbers),  # base vertex (eq. 3's P_r)
            _vector(translate(z=S.l2) * rot_z(phi) * translate(y=S.r), numbers),
        )  # follower vertex
        for name, phi in zip(STRING_NAMES, VERTEX_ANGLES, strict=True)
    )
    f = p.follower
    com = (f.com[0], f.com[1], p.geometry.l2 + f.com[2])
    return RigidJoint(
        p.name,
        p.geometry.l1,
        com,
        f.mass,
        tuple(tuple(r) for r in f.inertia),
        triple(f.gravity),
        anchors,
        p.geometry.r,
        p.geometry.l2,
        p.limits.joint_angle,
        export_limits(p),
    )


def export_limits(p: Params) -> ExportLimits:
    """f_max, the joints' effort and velocity at the wound rest state (theta = 0, every string at f_min)."""
    numbers = {**S.values(p), S.theta[0]: 0, S.theta[1]: 0}
    lengths = string_lengths()
    lam = [float(v.xreplace(numbers)) for v in lengths]
    J = [
        [float(v.xreplace(numbers)) for v in row] for row in jacobian(lengths).tolist()
    ]  # 2 x 3, d lambda_n / d theta_i
    theta_s0 = [float(t) for t in wound_motor_angles(p, lam)]
    h0 = [float(transmission(sp.Float(t)).xreplace(numbers)) for t in theta_s0]
    if min(h0) <= 0.0:
        raise ParamsError(
            "string.unwound_length",
            p.string.unwound_length,
            "a length the strings are twisted at at rest (lambda(0) - f_min/K_L < l_u): f_max = tau_s / h "
            "needs h > 0",
            p.source,
        )
    f_max = [p.motor.stall_torque / h for h in h0]
    effort = [
        max(sum((f * max(0.0, s * j) for f, j in zip(f_max, row, strict=True)), 0.0) for s in (1.0, -1.0))
        for row in J
    ]
    velocity = [
        p.motor.max_velocity * min(h / abs(j) for h, j in zip(h0, row, strict=True) if j != 0.0) for row in J
    ]
    return ExportLimits(
        min(theta_s0), max(h0), min(f_max), (effort[0], effort[1]), (velocity[0], velocity[1])
    )


def number(x: float) -> str:
    """A float written so that it reads back to the same double."""
    return repr(float(x))


def vec(v: Iterable[float]) -> str:
    return " ".join(number(x) for x in v)
