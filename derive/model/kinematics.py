"""Triad kinematics: the transform chain of eq. 3, string lengths Lambda(theta) and
the Jacobian J_Lambda (eq. 4, eq. 6).

Frames: the base frame sits at the base-triangle centroid with z along the
plane normal towards the pivot; roll theta_1 rotates about y, pitch theta_2
about the rotated x (Fig. 4). Vertex phi = 0, 2pi/3, -2pi/3 is the "top", "left"
and "right" string.
"""

from __future__ import annotations

from collections.abc import Iterable

import sympy as sp

from . import symbols as S

VERTEX_ANGLES = (sp.Integer(0), 2 * sp.pi / 3, -2 * sp.pi / 3)  # top, left, right
STRING_NAMES = ("top", "left", "right")


def rot_y(a: sp.Expr) -> sp.Matrix:
    """R_1 of eq. 3: rotation about y."""
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]])


def rot_x(a: sp.Expr) -> sp.Matrix:
    """R_2 of eq. 3: rotation about x. The printed first row [0 0 0 1] is a typo
    for [1 0 0 0] (see errata R_2)."""
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def rot_z(a: sp.Expr) -> sp.Matrix:
    """R_r(phi) of eq. 3: rotation about the plane normal z."""
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def translate(x: sp.Expr = 0, y: sp.Expr = 0, z: sp.Expr = 0) -> sp.Matrix:
    """Homogeneous translation; P_l(l) = translate(z=l), P_r = translate(y=r)."""
    return sp.Matrix([[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]])


def joint_transform(theta: sp.Matrix = S.theta) -> sp.Matrix:
    """T_n(theta) = P_l(l_1) R_1(theta_1) R_2(theta_2) P_l(l_2): base centroid to follower centroid."""
    return translate(z=S.l1) * rot_y(theta[0]) * rot_x(theta[1]) * translate(z=S.l2)


def string_transforms(theta: sp.Matrix = S.theta) -> list[sp.Matrix]:
    """T_1, T_2, T_3 of eq. 3: base vertex to follower vertex, for top, left, right."""
    tn = joint_transform(theta)
    p_r = translate(y=S.r)
    p_r_inv = translate(y=-S.r)
    out = []
    for phi in VERTEX_ANGLES:
        # R_r(phi) P_r^-1 R_r(-phi) T_n R_r(phi) P_r; for phi = 0 this is T_1 = P_r^-1 T_n P_r.
        out.append(rot_z(phi) * p_r_inv * rot_z(-phi) * tn * rot_z(phi) * p_r)
    return out


def string_vectors(theta: sp.Matrix = S.theta) -> list[sp.Matrix]:
    """[t14 t24 t34] of each T_n: the vector along each string, in a frame rotated
    about z by phi (its norm is the string length)."""
    return [t[0:3, 3] for t in string_transforms(theta)]


def string_lengths(theta: sp.Matrix = S.theta) -> sp.Matrix:
    """Lambda(theta) = [l(T_1) l(T_2) l(T_3)], l(T) = ||[t14 t24 t34]||_2 (eq. 4). Column 3x1."""
    return sp.Matrix([sp.sqrt(sum(c**2 for c in v)) for v in string_vectors(theta)])


def reduce_trig_squares(expr: sp.Expr, angles: Iterable[sp.Symbol]) -> sp.Expr:
    """Expand, then eliminate sin(a)^2 = 1 - cos(a)^2 for each angle a: a fast, exact
    simplification of sums of squared rotation components."""
    e = sp.expand(expr)
    sines = {sp.sin(a) for a in angles}
    powers = {
        pw: sp.sin(pw.base.args[0]) ** (int(pw.exp) % 2)
        * (1 - sp.cos(pw.base.args[0]) ** 2) ** (int(pw.exp) // 2)
        for pw in e.atoms(sp.Pow)
        if pw.base in sines and pw.exp.is_Integer and pw.exp >= 2
    }
    return sp.expand(e.xreplace(powers))


def string_lengths_squared(theta: sp.Matrix = S.theta) -> sp.Matrix:
    """lambda_n(theta)^2, expanded with sin^2 = 1 - cos^2 eliminated (eq. 4's radicands)."""
    return sp.Matrix([reduce_trig_squares(sum(c**2 for c in v), list(theta)) for v in string_vectors(theta)])


def jacobian(lengths: sp.Matrix, theta: sp.Matrix = S.theta) -> sp.Matrix:
    """J_Lambda (eq. 6): 2x3, element (i, n) = d lambda_n / d theta_i."""
    return sp.Matrix(2, 3, lambda i, n: sp.diff(lengths[n], theta[i]))


def follower_anchor_distance() -> sp.Expr:
    """Distance from the pivot to a follower anchor point, ||P_l(l_2) P_r origin|| = sqrt(l_2^2 + r^2)
    (the lever arm of eq. 17-18)."""
    p = (translate(z=S.l2) * translate(y=S.r))[0:3, 3]
    return sp.sqrt(sum(c**2 for c in p))
