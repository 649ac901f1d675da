"""The joint as a rigid-body description for other engines (MJCF, URDF): frames, anchors, the
follower's inertial, gravity, all as plain numbers taken from the transform chain of eq. 3.

Frames: the base frame at the base-triangle centroid (z towards the pivot); the pivot at
(0, 0, l_1); roll theta_1 about the base y, pitch theta_2 about the rotated x (the order of
``derive.model.kinematics.joint_transform``); the follower body's frame at the pivot after both
rotations, so that its triangle's centroid is at (0, 0, l_2) and its centre of mass at
(0, 0, l_2) + rho, with the inertia about the centre of mass in these axes (eq. 5).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..model import symbols as S
from ..model.kinematics import STRING_NAMES, VERTEX_ANGLES, rot_z, translate
from ..params import Params


@dataclass(frozen=True)
class Anchor:
    string: str                       # top, left, right
    base: tuple[float, float, float]      # in the base frame, m
    follower: tuple[float, float, float]  # in the follower body's frame (at the pivot), m


@dataclass(frozen=True)
class RigidJoint:
    name: str
    l1: float
    com: tuple[float, float, float]           # follower body frame, m
    mass: float
    inertia: tuple[tuple[float, ...], ...]    # about the centre of mass, follower axes, kg m^2
    gravity: tuple[float, float, float]       # base frame, m/s^2
    anchors: tuple[Anchor, ...]
    radius: float                              # triangle exradius, for the visuals
    l2: float
    joint_limit: float                         # rad: limits.joint_angle

    @property
    def full_inertia(self) -> tuple[float, ...]:
        """(I11, I22, I33, I12, I13, I23): MJCF's fullinertia order."""
        i = self.inertia
        return (i[0][0], i[1][1], i[2][2], i[0][1], i[0][2], i[1][2])


def _vector(m: sp.Matrix, numbers: dict) -> tuple[float, float, float]:
    return tuple(float(v) for v in m[0:3, 3].xreplace(numbers))


def rigid_joint(p: Params) -> RigidJoint:
    numbers = S.values(p)
    anchors = tuple(
        Anchor(name,
               _vector(rot_z(phi) * translate(y=S.r), numbers),                       # base vertex (eq. 3's P_r)
               _vector(translate(z=S.l2) * rot_z(phi) * translate(y=S.r), numbers))  # follower vertex
        for name, phi in zip(STRING_NAMES, VERTEX_ANGLES))
    f = p.follower
    com = (f.com[0], f.com[1], p.geometry.l2 + f.com[2])
    return RigidJoint(p.name, p.geometry.l1, com, f.mass, tuple(tuple(r) for r in f.inertia), tuple(f.gravity),
                      anchors, p.geometry.r, p.geometry.l2, p.limits.joint_angle)


def number(x: float) -> str:
    """A float written so that it reads back to the same double."""
    return repr(float(x))


def vec(v) -> str:
    return " ".join(number(x) for x in v)
