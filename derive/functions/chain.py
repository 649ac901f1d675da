"""The multi-segment arm (Section V-F, Fig. 27) as CasADi functions: N triad joints in series.

Frames (derive/model/kinematics.py, per segment): segment k's base frame B_k sits at its
base-triangle centroid; T_k(theta_k) = P_l(l1) R_1(roll) R_2(pitch) P_l(l2) takes it to its
follower frame F_k (the follower-triangle centroid), and B_{k+1} = F_k P_l(s_k), s_k the
chain's spacing. The chain's base frame is B_1; the tip is the origin of F_N.

The N rigid bodies: body k is segment k's follower (centre of mass rho_k in F_k, inertia about it
in F_k axes), gravity g is segment 1's (B_1), and segment k's strings act between its base and its
follower, so their generalized force is tau_k = -J_Lambda,k(theta_k) f_k on joint k alone:

    M(q) qdd + b(q, qd) = tau,   b = h (Coriolis, centrifugal) + G (gravity)

- inverse dynamics and b: recursive Newton-Euler in B_1 (:func:`rnea`; both axes of a joint pass
  through its pivot, the link between them is massless);
- M(q) = sum_k m_k J_vk^T J_vk + J_wk^T R_k I_k R_k^T J_wk (J_vk = d p_k/dq; J_wk: the axes in B_1 of
  the joints at or before k);
- forward dynamics: M qdd = tau - b by an unrolled Cholesky factorisation (M is positive definite).

:func:`lagrangian_bias` is a second derivation of b (Euler-Lagrange by automatic differentiation of
the kinetic and potential energy), kept for the tests; Pinocchio is the third (tests/test_chain.py).
Order: q = (roll_1, pitch_1, roll_2, ...), force = (top_1, left_1, right_1, top_2, ...).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..params import Params
from .common import ModelSX
from .spec import FunctionSpec, make_function


def _rot_y(a: ca.SX) -> ca.SX:
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def _rot_x(a: ca.SX) -> ca.SX:
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def chain_kinematics(segments: list[Params], spacing: list[float], q: ca.SX) -> tuple:
    """Per body: (centre of mass in B_1, rotation of F_k, the joint axes in B_1), and the tip."""
    R, p = ca.SX.eye(3), ca.SX.zeros(3, 1)
    bodies, axes = [], []
    ez = ca.DM([0, 0, 1])
    for k, seg in enumerate(segments):
        g = seg.geometry
        pivot = p + ca.mtimes(R, ez * g.l1)
        axes.append(ca.mtimes(R, ca.DM([0, 1, 0])))  # roll about B_k's y
        R1 = ca.mtimes(R, _rot_y(q[2 * k]))
        axes.append(ca.mtimes(R1, ca.DM([1, 0, 0])))  # pitch about the rotated x
        Rk = ca.mtimes(R1, _rot_x(q[2 * k + 1]))
        origin = pivot + ca.mtimes(Rk, ez * g.l2)  # F_k: follower-triangle centroid
        com = origin + ca.mtimes(Rk, ca.DM(list(seg.follower.com)))
        bodies.append((com, Rk, list(axes)))
        if k + 1 < len(segments):
            p, R = origin + ca.mtimes(Rk, ez * spacing[k]), Rk
        else:
            p, R = origin, Rk
    return bodies, p


def _cholesky_solve(M: ca.SX, b: ca.SX) -> ca.SX:
    """x with M x = b for symmetric positive-definite M, by an unrolled Cholesky factorisation."""
    n = M.shape[0]
    L: list[list[ca.SX]] = [[ca.SX(0)] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            s = M[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), ca.SX(0))
            L[i][j] = ca.sqrt(s) if i == j else s / L[j][j]
    y: list[ca.SX] = [ca.SX(0)] * n
    for i in range(n):
        y[i] = (b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))) / L[i][i]
    x: list[ca.SX] = [ca.SX(0)] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))) / L[i][i]
    return ca.vertcat(*x)


@dataclass
class ChainSX:
    """The chain's symbols and expressions (SX), built once."""

    segments: list[Params]
    spacing: list[float]
    q: ca.SX
    qd: ca.SX
    qdd: ca.SX
    force: ca.SX
    M: ca.SX
    bias: ca.SX  # h + G + the joints' own torques (none in eq. 5)
    tau_id: ca.SX  # M qdd + h + G (recursive Newton-Euler) + the joints' own torques
    tau_strings: ca.SX
    tip: ca.SX
    tip_jacobian: ca.SX
    lam: ca.SX  # 3N string lengths
    models: list[ModelSX]

    @property
    def n(self) -> int:
        return len(self.segments)


def rnea(
    segments: list[Params], spacing: list[float], q: ca.SX, qd: ca.SX, qdd: ca.SX, gravity: bool = True
) -> ca.SX:
    """Joint torques M qdd + h + G by recursive Newton-Euler in B_1. Forward: angular velocity and
    acceleration after each axis (an axis fixed in its parent turns with it: d a/dt = w x a), the
    pivot's acceleration as a point of the previous body; backward: the force and the moment about
    each pivot that the proximal side exerts on everything distal; each axis takes its component."""
    n = len(segments)
    ez = ca.DM([0, 0, 1])
    R, base = ca.SX.eye(3), ca.SX.zeros(3, 1)
    w, al, a_prev, o_prev = ca.SX.zeros(3, 1), ca.SX.zeros(3, 1), ca.SX.zeros(3, 1), None
    g = ca.DM(list(segments[0].follower.gravity)) if gravity else ca.DM.zeros(3)
    rec = []
    for k, seg in enumerate(segments):
        o = base + ca.mtimes(R, ez * seg.geometry.l1)
        a_o = (
            ca.SX.zeros(3, 1)
            if o_prev is None
            else (a_prev + ca.cross(al, o - o_prev) + ca.cross(w, ca.cross(w, o - o_prev)))
        )
        ax_r = ca.mtimes(R, ca.DM([0, 1, 0]))
        R1 = ca.mtimes(R, _rot_y(q[2 * k]))
        ax_p = ca.mtimes(R1, ca.DM([1, 0, 0]))
        Rk = ca.mtimes(R1, _rot_x(q[2 * k + 1]))
        w1 = w + ax_r * qd[2 * k]
        al1 = al + ax_r * qdd[2 * k] + ca.cross(w, ax_r * qd[2 * k])
        w2 = w1 + ax_p * qd[2 * k + 1]
        al2 = al1 + ax_p * qdd[2 * k + 1] + ca.cross(w1, ax_p * qd[2 * k + 1])
        origin = o + ca.mtimes(Rk, ez * seg.geometry.l2)
        c = origin + ca.mtimes(Rk, ca.DM(list(seg.follower.com)))
        r = c - o
        a_c = a_o + ca.cross(al2, r) + ca.cross(w2, ca.cross(w2, r))
        inertia = ca.mtimes([Rk, ca.DM(np.array(seg.follower.inertia)), Rk.T])
        force = seg.follower.mass * (a_c - g)
        moment = ca.mtimes(inertia, al2) + ca.cross(w2, ca.mtimes(inertia, w2))
        rec.append((o, c, force, moment, ax_r, ax_p))
        w, al, a_prev, o_prev = w2, al2, a_o, o
        if k + 1 < n:
            base, R = origin + ca.mtimes(Rk, ez * spacing[k]), Rk
    tau: list[ca.SX] = [ca.SX(0)] * (2 * n)
    f_next: ca.SX | None = None
    n_next = o_next = ca.SX(0)
    for k in reversed(range(n)):
        o, c, force, moment, ax_r, ax_p = rec[k]
        f, m = force, moment + ca.cross(c - o, force)
        if f_next is not None:
            f, m = f + f_next, m + n_next + ca.cross(o_next - o, f_next)
        tau[2 * k], tau[2 * k + 1] = ca.dot(ax_r, m), ca.dot(ax_p, m)
        f_next, n_next, o_next = f, m, o
    return ca.vertcat(*tau)


def mass_matrix(segments: list[Params], spacing: list[float], q: ca.SX) -> ca.SX:
    bodies, _ = chain_kinematics(segments, spacing, q)
    n2 = 2 * len(segments)
    M = ca.SX.zeros(n2, n2)
    for seg, (com, Rk, axes) in zip(segments, bodies, strict=True):
        Jv = ca.jacobian(com, q)
        Jw = ca.horzcat(*axes, ca.SX.zeros(3, n2 - len(axes)))
        I_world = ca.mtimes([Rk, ca.DM(np.array(seg.follower.inertia)), Rk.T])
        M += seg.follower.mass * ca.mtimes(Jv.T, Jv) + ca.mtimes([Jw.T, I_world, Jw])
    return M


def lagrangian_bias(segments: list[Params], spacing: list[float], q: ca.SX, qd: ca.SX) -> ca.SX:
    """b = d/dt(dT/dqd) - dT/dq + dV/dq at qdd = 0: Euler-Lagrange on T = sum 1/2 m |v|^2 + 1/2 w^T I w
    and V = -sum m g . p, differentiated by CasADi (a derivation independent of :func:`rnea`)."""
    bodies, _ = chain_kinematics(segments, spacing, q)
    g = ca.DM(list(segments[0].follower.gravity))
    T, V = ca.SX(0), ca.SX(0)
    for seg, (com, Rk, axes) in zip(segments, bodies, strict=True):
        v = ca.jtimes(com, q, qd)
        w = sum((axes[j] * qd[j] for j in range(len(axes))), ca.SX.zeros(3, 1))
        I_world = ca.mtimes([Rk, ca.DM(np.array(seg.follower.inertia)), Rk.T])
        T += 0.5 * seg.follower.mass * ca.dot(v, v) + 0.5 * ca.dot(w, ca.mtimes(I_world, w))
        V -= seg.follower.mass * ca.dot(g, com)
    return ca.jtimes(ca.gradient(T, qd), q, qd) - ca.gradient(T, q) + ca.gradient(V, q)


def build_chain(segments: list[Params], spacing: list[float]) -> ChainSX:
    segments, spacing = list(segments), list(spacing)
    n = len(segments)
    q, qd, qdd = ca.SX.sym("q", 2 * n), ca.SX.sym("qd", 2 * n), ca.SX.sym("qdd", 2 * n)
    force = ca.SX.sym("force", 3 * n)
    _, tip = chain_kinematics(segments, spacing, q)
    models = [ModelSX.build(s) for s in segments]
    tau_strings, lam, joint = [], [], []
    for k, m in enumerate(models):
        qk = q[2 * k : 2 * k + 2]
        tau_strings.append(-ca.mtimes(ca.substitute(m.J, m.theta, qk), force[3 * k : 3 * k + 3]))
        lam.append(ca.substitute(m.lam, m.theta, qk))
        # each joint's own torques (derive/model/dynamics.py joint_torque; none in eq. 5) beside the bodies'
        state = ca.vertcat(m.theta, m.theta_dot)
        joint.append(ca.substitute(m.joint_torque, state, ca.vertcat(qk, qd[2 * k : 2 * k + 2])))
    joint_torques = ca.vertcat(*joint)
    return ChainSX(
        segments,
        spacing,
        q,
        qd,
        qdd,
        force,
        mass_matrix(segments, spacing, q),
        rnea(segments, spacing, q, qd, ca.SX.zeros(2 * n)) + joint_torques,
        rnea(segments, spacing, q, qd, qdd) + joint_torques,
        ca.vertcat(*tau_strings),
        tip,
        ca.jacobian(tip, q),
        ca.vertcat(*lam),
        models,
    )


def build(c: ChainSX) -> list[FunctionSpec]:
    """The chain's generated functions (OUT/c/chain_model.c): names and shapes are a contract."""
    q, qd, qdd, force = c.q, c.qd, c.qdd, c.force
    return [
        make_function(
            "chain_forward_dynamics",
            [("q", q), ("qd", qd), ("force", force)],
            [("qdd", _cholesky_solve(c.M, c.tau_strings - c.bias))],
            f"qdd (rad/s^2, {2 * c.n}) of the {c.n}-segment arm under string tensions force (N, top, left, "
            "right per segment): M qdd + h + G = tau, tau_k = -J_Lambda,k f_k.",
        ),
        make_function(
            "chain_inverse_dynamics",
            [("q", q), ("qd", qd), ("qdd", qdd)],
            [("tau", c.tau_id)],
            "tau = M(q) qdd + h(q, qd) + G(q), N m per joint axis (recursive Newton-Euler).",
        ),
        make_function("chain_mass_matrix", [("q", q)], [("M", c.M)], "M(q), kg m^2, column-major."),
        make_function(
            "chain_tip",
            [("q", q)],
            [("p", c.tip)],
            "The last follower-triangle centroid in the chain's base frame (segment 1's base frame), m.",
        ),
        make_function(
            "chain_tip_jacobian",
            [("q", q)],
            [("J", c.tip_jacobian)],
            f"d chain_tip / d q: 3 x {2 * c.n}, column-major, m/rad.",
        ),
        make_function(
            "chain_string_lengths",
            [("q", q)],
            [("lambda", c.lam)],
            "Every segment's Lambda(theta_k) (eq. 3-4), m: top, left, right per segment.",
        ),
    ]


def single_joint_torques(models: list[ModelSX], q: ca.SX, qd: ca.SX, qdd: ca.SX) -> ca.SX:
    """What each segment's bundle computes for its axes: D_k u + C_k theta_dot + G_k (its C2, with
    the bundle's follower and gravity fixed in its own base frame)."""
    out = []
    for k, m in enumerate(models):
        sl = slice(2 * k, 2 * k + 2)
        out.append(
            ca.substitute(m.tau_id, ca.vertcat(m.theta, m.theta_dot, m.u), ca.vertcat(q[sl], qd[sl], qdd[sl]))
        )
    return ca.vertcat(*out)


def build_primary(c: ChainSX, bundles: list[Params]) -> list[FunctionSpec]:
    """What the primary controller evaluates (OUT/primary/arm_model.c); ``bundles``: the segment
    bundles' parameter files (their C2 models, which the coupling completes)."""
    q, qd, qdd = c.q, c.qd, c.qdd
    models = [ModelSX.build(b) for b in bundles]
    return [
        make_function("arm_tip", [("q", q)], [("p", c.tip)], "chain_tip: the tip in the base frame, m."),
        make_function("arm_tip_jacobian", [("q", q)], [("J", c.tip_jacobian)], "chain_tip_jacobian, m/rad."),
        make_function(
            "arm_coupling",
            [("q", q), ("qd", qd), ("qdd", qdd)],
            [("torque_offset", c.tau_id - single_joint_torques(models, q, qd, qdd))],
            "The coupling torque per joint axis (N m): the chain's inverse dynamics minus each segment "
            "bundle's single-joint C2 at the same setpoint.",
        ),
    ]


def build_plant(c: ChainSX) -> list[FunctionSpec]:
    """The harness's chain plant (OUT/plant/chain_host_model.c): eq. 7 per string, the chain's response."""
    q, qd = c.q, c.qd
    theta_s, intact = ca.SX.sym("theta_s", 3 * c.n), ca.SX.sym("intact", 3 * c.n)
    tension, h = [], []
    for k, m in enumerate(c.models):
        for i in range(3):
            j = 3 * k + i
            l_s = ca.substitute(m.l_s, m.theta_s, theta_s[j])
            tension.append(intact[j] * m.p.string.stiffness * ca.fmax(0, c.lam[j] - l_s))
            h.append(ca.substitute(m.h, m.theta_s, theta_s[j]))
    tensions = ca.vertcat(*tension)
    l_s = ca.vertcat(
        *[
            ca.substitute(m.l_s, m.theta_s, theta_s[3 * k + i])
            for k, m in enumerate(c.models)
            for i in range(3)
        ]
    )
    qdd = _cholesky_solve(c.M, ca.substitute(c.tau_strings, c.force, tensions) - c.bias)
    return [
        make_function(
            "chain_tsa",
            [("theta_s", theta_s)],
            [("l_s", l_s), ("h", ca.vertcat(*h))],
            "Every string's TSA (eq. 1, 7) at its motor angle: l_s (m) and h (m), per segment's strings: "
            "the chain loop with MuJoCo as the multibody engine.",
        ),
        make_function(
            "chain_plant",
            [("q", q), ("qd", qd), ("theta_s", theta_s), ("intact", intact)],
            [("qdd", qdd), ("force", tensions), ("h", ca.vertcat(*h)), ("lambda", c.lam)],
            "Plant, fused: tensions K_L max(0, lambda - l_s) per string (N), the chain's qdd (rad/s^2), "
            "transmissions h (m), lambda (m).",
        ),
    ]
