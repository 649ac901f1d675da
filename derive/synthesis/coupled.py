"""The arm's coupled certificate: every segment's loop closed on the chain plant at once, linearised at rest.

Each segment's gains are synthesized for a fixed base, its distal segments lumped onto its follower as one
rigid body (derive/targets/chain.py, tuning.py). In the arm neither holds. A segment's base is the previous
follower, and its distal segments hang on their own strings. At the strings' frequencies the inertia the
segment's strings move is near the Schur complement ((M⁻¹)_kk)⁻¹ of the chain's mass matrix, not the
lumped block M_kk: on arm_1_4 of seed 1, 0.04 to 0.11 of it. C2 still multiplies C1's output by M_kk, so
on the arm's modes the decentralized loop gain is several times the designed one. Before this
certificate, every segment of the 20 sampled arms (seed 1) was certified alone, and 16 of the arms
faulted at rest (results/arm_zoo.json, before_coupled_certificate).

The model, on X = (x_1 … x_n, z_1 … z_n) with x_k = (θ_k, θ̇_k, θ_s,k, ω_k, [ξ_k]) segment k's plant state and
z_k = (I_k, e₋₁,k, θ_s,₋₁,k) its controller's, in closed_loop.py's order:

    M(q) q̈ + b(q, q̇) = τ,  τ_k = −J_Λ,k(θ_k) f_k,  f_k = K_L,k (Λ_k(θ_k) − l_s(θ_s,k))   (eq. 5, 7)
    J ω̇_n = K_t I_n − h(θ_s,n) f_n, with each segment's drive ([drive], closed_loop.py)

(chain_plant) linearised at the arm's rest at each pose of :func:`poses` (straight, and swung by ±0.15 rad
on every roll, every pitch and both: validate chain's circle swings the joints of the sampled arm_1_4 to
0.17 rad). The rest has q̇ = 0, ω = 0, e = 0 (C1's integral holds what C2's lumped model does not),
Ẋ = 0. Newton finds it from the straight arm in steps; straight, it is every segment's own rest (the
lumped body's gravity torque is the chain's static torque at q = 0). A pose with no rest inside the
stroke window is excluded, as the single-joint grid excludes its points. The common period is discretised
by the exact zero-order hold:

    X⁺ = [[A_d + B_d K_x, B_d K_z], [Z_x, Z_z]] X,   K, Z block-diagonal over the segments.

The gains that hold the arm are derive/synthesis/arm_gains.py's.
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg

from ..model.plant_numbers import drive_gains
from ..params import Params
from .closed_loop import ClosedLoopModel
from .criteria import SynthesisConfig
from .loop_types import GainSet, Mismatch, NoEquilibrium
from .operating import reach

Z_STATES = 7  # z_k = (I, e_prev, theta_s_prev), closed_loop.py
POSE_HALF_WIDTH = 0.15  # rad: the certificate's poses (validate chain's circle swings arm_1_4 to 0.17)
CONTINUATION = (0.25, 0.5, 0.75, 1.0)  # the rest at a pose: Newton from q = 0 in these steps


@dataclass(frozen=True)
class SegmentGains:
    windup: GainSet
    tracking: GainSet


class CoupledArm:
    """The linearised arm with every segment's loop closed on it, at rest at the poses of :func:`poses`.
    ``bundles``: each segment's file as its bundle has it (the lumped follower, the gains), base to tip;
    ``plant``: the chain's ``chain_plant`` (derive/functions/chain.py build_plant, the arm's own
    followers)."""

    def __init__(
        self,
        plant: ca.Function,
        bundles: Sequence[Params],
        functions: Sequence[Mapping[str, ca.Function]],
        half_width: float = POSE_HALF_WIDTH,
    ) -> None:
        self.bundles = list(bundles)
        self.n = n = len(self.bundles)
        self.dt = self.bundles[0].control.dt
        self.models = [ClosedLoopModel(p, f) for p, f in zip(self.bundles, functions, strict=True)]
        if any(
            p.control.resolved_gains()[1].ki <= 0 or p.control.resolved_gains()[2].ki <= 0
            for p in self.bundles
        ):
            raise ValueError("the coupled certificate needs C1's integral action (k_i > 0) in every segment")
        self._bases: dict = {}  # the controllers' linearisations: the same on any plant (on_plant)
        self._zrows: dict = {}
        w = min([half_width] + [reach(m, SynthesisConfig()) for m in self.models])
        self.poses = poses(n, w)
        self._build(plant)

    def on_plant(self, plant: ca.Function) -> CoupledArm:
        """The same segments' controllers, models and poses closed on another chain_plant (a mismatch
        corner)."""
        other = copy.copy(self)
        other._build(plant)
        return other

    def _build(self, plant: ca.Function) -> None:
        """The plant's linearisation and the rest equations of the segments' loops closed on ``plant``."""
        n = self.n
        self._cache: dict = {}
        self._rests: dict = {}
        blocks, cmds, rhs = [], [], []
        for k, p in enumerate(self.bundles):
            velocity = p.control.output == "velocity"
            blk = [
                ca.SX.sym(f"{name}{k}", m)
                for name, m in (("theta", 2), ("theta_dot", 2), ("theta_s", 3), ("omega", 3))
            ]
            blocks.append(blk + ([ca.SX.sym(f"xi{k}", 3)] if velocity else []))
            cmds.append(ca.SX.sym(f"cmd{k}", 3))
        q, qd, ts = (ca.vertcat(*[b[i] for b in blocks]) for i in range(3))
        qdd, f, h, _ = plant(q, qd, ts, ca.DM.ones(3 * n))
        omega_dot = []
        for k, (p, blk) in enumerate(zip(self.bundles, blocks, strict=True)):
            kpd, kid = drive_gains(p)
            mo, sl = p.motor, slice(3 * k, 3 * k + 3)
            omega, cmd = blk[3], cmds[k]
            current = kpd * (cmd - omega) + blk[4] if len(blk) == 5 else cmd
            omega_dot.append((mo.torque_constant * current - h[sl] * f[sl]) / mo.inertia)
            rhs += [blk[1], qdd[2 * k : 2 * k + 2], omega, omega_dot[-1]] + (
                [kid * (cmd - omega)] if len(blk) == 5 else []
            )
        x, c, xdot = ca.vertcat(*[ca.vertcat(*b) for b in blocks]), ca.vertcat(*cmds), ca.vertcat(*rhs)
        self.offsets = np.cumsum([0] + [sum(v.numel() for v in b) for b in blocks])
        self.nx = int(x.numel())
        self._lin = ca.Function("arm_plant_lin", [x, c], [xdot, ca.jacobian(xdot, x), ca.jacobian(xdot, c)])
        # The rest at pose Q (theta = Q, every rate 0, e = 0 so u = k_i I = v): unknowns y_k = (theta_s, [xi],
        # v). Residual: the chain's qdd = 0, every motor's omega_dot = 0, and in velocity mode c = 0 (the
        # drive's integral at rest); in current mode the command is the motor's holding current.
        gains, onehot = ca.SX.sym("g", 5 * n), ca.SX.sym("col", 3 * n)
        ys, res, rest_x, rest_c = [], [], [], []
        for k, (m, blk) in enumerate(zip(self.models, blocks, strict=True)):
            v = ca.SX.sym(f"v{k}", 2)
            ys += [blk[2]] + blk[4:] + [v]
            g = gains[5 * k : 5 * k + 5]
            xk = ca.vertcat(blk[0], ca.DM.zeros(2), blk[2], ca.DM.zeros(3), *blk[4:])
            zk = ca.vertcat(v / g[2], ca.DM.zeros(2), blk[2])
            ck = m._ctrl(xk, zk, g, blk[0], onehot[3 * k : 3 * k + 3], m.plant_vector(Mismatch()))[0]
            rest_x.append(xk)
            rest_c.append(ck)
        y, c_rest = ca.vertcat(*ys), ca.vertcat(*rest_c)
        x_rest = ca.vertcat(*rest_x)
        omegas = ca.vertcat(*[b[3] for b in blocks])
        at_rest = ca.substitute(
            ca.vertcat(qdd, *omega_dot), ca.vertcat(qd, omegas, c), ca.vertcat(ca.DM.zeros(5 * n), c_rest)
        )
        res = [at_rest] + [rest_c[k] for k, blk in enumerate(blocks) if len(blk) == 5]
        r = ca.vertcat(*res)
        self._rest_eq = ca.Function("arm_rest", [y, q, gains, onehot], [r, ca.jacobian(r, y), x_rest])

    def _rest(
        self, pose: np.ndarray, gains: Sequence[GainSet], cols: Sequence[int]
    ) -> tuple[np.ndarray, list]:
        """(X, [(x_k, z_k)]) at rest at ``pose``: Newton from the segments' own rests at their angles of the
        pose, or else in steps from the straight arm, where the segments' own rests are the arm's (the lumped
        body's gravity torque is the chain's static torque at q = 0). NoEquilibrium when neither finds a rest
        inside the stroke window."""
        # The rest depends on the gains only through k_ps of current-mode segments (their holding current).
        key = (
            pose.round(12).tobytes(),
            tuple(cols),
            tuple(g.kps for g, p in zip(gains, self.bundles, strict=True) if p.control.output != "velocity"),
        )
        if key not in self._rests:
            self._rests[key] = self._solve_rest(pose, gains, cols)
        hit = self._rests[key]
        if hit is None:
            raise NoEquilibrium(
                f"the arm at q = {np.round(pose, 3).tolist()}: no rest inside the stroke window"
            )
        x, vs = hit
        rest = []
        for k, (m, g) in enumerate(zip(self.models, gains, strict=True)):
            xk = x[self.offsets[k] : self.offsets[k + 1]]
            rest.append((xk, m._state(g, xk, vs[k], np.zeros(2))))
        return x, rest

    def _solve_rest(self, pose: np.ndarray, gains: Sequence[GainSet], cols: Sequence[int]) -> tuple | None:
        gv, oh = np.concatenate([g.vector() for g in gains]), np.concatenate([np.eye(3)[c] for c in cols])
        lim = [(p.limits.motor_angle_min, p.limits.motor_angle_max) for p in self.bundles]
        for start, path in ((pose, (1.0,)), (np.zeros_like(pose), CONTINUATION)):
            y: np.ndarray | None = None
            try:
                parts = []
                for k, (m, g, col) in enumerate(zip(self.models, gains, cols, strict=True)):
                    x0, v0, _, *_ = m.linear_plant(start[2 * k : 2 * k + 2], g, col, Mismatch())
                    parts += [x0[4:7], x0[10:13], v0] if m.velocity else [x0[4:7], v0]
                y = np.concatenate(parts)
            except (NoEquilibrium, np.linalg.LinAlgError):
                continue
            for frac in path:
                y = self._newton(y, frac * pose, gv, oh) if y is not None else None
            if y is None:
                continue
            x = np.array(self._rest_eq(y, pose, gv, oh)[2]).ravel()
            if any(
                np.any(x[o + 4 : o + 7] < lo) or np.any(x[o + 4 : o + 7] > hi)
                for o, (lo, hi) in zip(self.offsets, lim, strict=False)
            ):
                continue
            ends = np.cumsum([8 if m.velocity else 5 for m in self.models])
            return x, [y[e - 2 : e] for e in ends]
        return None

    def _newton(self, y: np.ndarray, pose: np.ndarray, gv: np.ndarray, oh: np.ndarray) -> np.ndarray | None:
        for _ in range(40):
            r, jac, _ = self._rest_eq(y, pose, gv, oh)
            try:
                step = np.linalg.solve(np.array(jac), np.array(r).ravel())
            except np.linalg.LinAlgError:
                return None
            y = y - step
            if not np.all(np.isfinite(y)):
                return None
            if np.max(np.abs(step)) < 1e-12 * max(1.0, np.max(np.abs(y))):
                return y
        return None

    def residual(self, pose: np.ndarray, gains: Sequence[GainSet]) -> float:
        """max |Ẋ| of the arm's plant at its rest state at ``pose`` (0 at a rest)."""
        x, rest = self._rest(pose, gains, [c[0] for c in self.columns(pose)])
        c = np.concatenate(
            [
                np.array(
                    m._ctrl(
                        xk,
                        zk,
                        g.vector(),
                        pose[2 * k : 2 * k + 2],
                        np.eye(3)[col],
                        m.plant_vector(Mismatch()),
                    )[0]
                ).ravel()
                for k, (m, g, col, (xk, zk)) in enumerate(
                    zip(self.models, gains, [c[0] for c in self.columns(pose)], rest, strict=True)
                )
            ]
        )
        return float(np.max(np.abs(np.array(self._lin(x, c)[0]))))

    def columns(self, pose: np.ndarray) -> list[list[int]]:
        return [m.column_candidates(pose[2 * k : 2 * k + 2]) for k, m in enumerate(self.models)]

    def _discrete(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = x.round(12).tobytes()
        hit = self._cache.get(key)
        if hit is None:
            _, A, B = (np.array(a) for a in self._lin(x, np.zeros(3 * self.n)))
            nx, nu = self.nx, 3 * self.n
            aug = np.zeros((nx + nu, nx + nu))
            aug[:nx, :nx], aug[:nx, nx:] = A, B
            phi = scipy.linalg.expm(aug * self.dt)
            hit = self._cache[key] = (phi[:nx, :nx], phi[:nx, nx:])
        return hit

    def matrix(self, pose: np.ndarray, gains: Sequence[GainSet], cols: Sequence[int]) -> np.ndarray:
        """The one-period map of the whole arm at rest at ``pose`` (the module docstring's block matrix), with
        each segment's command rows from :meth:`_command_basis` (equal to :meth:`matrix_casadi`; tested)."""

        def rows(k: int, m: ClosedLoopModel, g: GainSet, col: int, xk: np.ndarray, zk: np.ndarray) -> tuple:
            phi = _features(g.vector())
            bx, bz = self._command_basis(k, pose, col, xk, zk[:2] * g.ki)
            return (phi @ bx).reshape(3, -1), (phi @ bz).reshape(3, Z_STATES), *self._z_rows(xk.size)

        return self._assemble(pose, gains, cols, rows)

    def matrix_casadi(self, pose: np.ndarray, gains: Sequence[GainSet], cols: Sequence[int]) -> np.ndarray:
        """:meth:`matrix` with every segment's step linearised by CasADi at these gains (the reference)."""
        return self._assemble(
            pose,
            gains,
            cols,
            lambda k, m, g, col, xk, zk: tuple(
                np.array(a)
                for a in m._ctrl(
                    xk, zk, g.vector(), pose[2 * k : 2 * k + 2], np.eye(3)[col], m.plant_vector(Mismatch())
                )[1:5]
            ),
        )

    def _assemble(
        self, pose: np.ndarray, gains: Sequence[GainSet], cols: Sequence[int], rows: Callable
    ) -> np.ndarray:
        x, rest = self._rest(pose, gains, cols)
        Ad, Bd = self._discrete(x)
        n, nx, nz = self.n, self.nx, Z_STATES
        M = np.zeros((nx + nz * n, nx + nz * n))
        M[:nx, :nx] = Ad
        for k, (m, g, col, (xk, zk)) in enumerate(zip(self.models, gains, cols, rest, strict=True)):
            kx, kz, zx, zz = rows(k, m, g, col, xk, zk)
            xs, cs, zs = (
                slice(self.offsets[k], self.offsets[k + 1]),
                slice(3 * k, 3 * k + 3),
                slice(nx + nz * k, nx + nz * (k + 1)),
            )
            M[:nx, xs] += Bd[:, cs] @ kx
            M[:nx, zs] = Bd[:, cs] @ kz
            M[zs, xs], M[zs, zs] = zx, zz
        return M

    def _z_rows(self, nxk: int) -> tuple[np.ndarray, np.ndarray]:
        """I⁺ = I + dt (e + e₋₁)/2, e₋₁⁺ = e = q − θ, θ_s,₋₁⁺ = θ_s: z's rows, the same for any gains."""
        if nxk in self._zrows:
            return self._zrows[nxk]
        zx, zz = np.zeros((Z_STATES, nxk)), np.eye(Z_STATES)
        zx[0:2, 0:2], zz[0:2, 2:4] = -self.dt / 2 * np.eye(2), self.dt / 2 * np.eye(2)
        zx[2:4, 0:2], zz[2:4, 2:4] = -np.eye(2), 0.0
        zx[4:7, 4:7], zz[4:7, 4:7] = np.eye(3), 0.0
        self._zrows[nxk] = (zx, zz)
        return zx, zz

    def _command_basis(
        self, k: int, pose: np.ndarray, col: int, xk: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(B_x, B_z), 5 x (3 · …) each: ∂c/∂x_k = Σ_i φ_i(g) B_x[i] (and alike for z_k), φ =
        :func:`_features`. At a
        rest, C4's linearised command is linear in those products of the gains (closed_loop.py, matrices()),
        so five CasADi evaluations at the gains FEATURE_GAINS give it for any gains."""
        key = (k, pose.round(12).tobytes(), col, xk.round(12).tobytes(), v.round(12).tobytes())
        hit = self._bases.get(key)
        if hit is None:
            m = self.models[k]
            phi = np.array([_features(g) for g in FEATURE_GAINS])
            kx, kz = [], []
            for g in FEATURE_GAINS:
                zk = m._state(GainSet(*g), xk, v, np.zeros(2))
                _, a, b, *_ = m._ctrl(
                    xk, zk, g, pose[2 * k : 2 * k + 2], np.eye(3)[col], m.plant_vector(Mismatch())
                )
                kx.append(np.array(a))
                kz.append(np.array(b))
            inv = np.linalg.inv(phi)
            hit = self._bases[key] = (inv @ np.array(kx).reshape(5, -1), inv @ np.array(kz).reshape(5, -1))
        return hit

    def radius(self, gains: Sequence[GainSet], poses: Sequence[np.ndarray] | None = None) -> float:
        """The largest eigenvalue modulus over the poses (all of :attr:`poses` by default) and the columns
        each selection can take there."""
        out = -1.0
        keep = self._kept(gains)
        for pose in self.poses if poses is None else poses:
            for cols in itertools.product(*self.columns(pose)):
                try:
                    M = self.matrix(pose, gains, list(cols))
                    out = max(out, float(np.max(np.abs(np.linalg.eigvals(M[np.ix_(keep, keep)])))))
                except NoEquilibrium:
                    if not np.any(pose):  # straight, the arm rests where its segments do: never excluded
                        raise
        return out

    def _kept(self, gains: Sequence[GainSet]) -> list[int]:
        """The states that act: without C4's rate term (k_ω = 0) a segment's previous motor angles drive
        nothing (their eigenvalues are 0), as in closed_loop.py."""
        keep = list(range(self.nx))
        for k, g in enumerate(gains):
            z0 = self.nx + Z_STATES * k
            keep += list(range(z0, z0 + (7 if g.kw != 0 else 4)))
        return keep

    def radii(self, sets: Sequence[SegmentGains]) -> tuple[float, float]:
        """(the all-tracking arm's radius, the largest over every other combination of the segments' windup
        and tracking sets): each axis switches from windup to tracking on its own."""
        combos = list(itertools.product(*[(s.windup, s.tracking) for s in sets]))
        return self.radius(combos[-1]), max(self.radius(c) for c in combos[:-1])

    def mode(self, gains: Sequence[GainSet]) -> tuple[float, float, int, np.ndarray]:
        """(|λ|, Hz, segment, pose) of the least stable eigenvalue over the poses: its frequency, the segment
        whose joint moves most in it, and where."""
        best: tuple[float, float, int, np.ndarray] = (-1.0, 0.0, 0, self.poses[0])
        for pose in self.poses:
            w, v = np.linalg.eig(self.matrix(pose, gains, [c[0] for c in self.columns(pose)]))
            i = int(np.argmax(np.abs(w)))
            if abs(w[i]) > best[0]:
                joint = [np.linalg.norm(v[self.offsets[k] : self.offsets[k] + 2, i]) for k in range(self.n)]
                best = (
                    float(abs(w[i])),
                    float(abs(np.angle(w[i])) / (2 * np.pi * self.dt)),
                    int(np.argmax(joint)),
                    pose,
                )
        return best


FEATURE_GAINS = np.array(
    [[1.0, 0, 1, 0, 0], [1, 1, 1, 0, 0], [1, 0, 2, 0, 0], [1, 0, 1, 1, 0], [1, 0, 1, 0, 1]]
)


def _features(g: np.ndarray) -> np.ndarray:
    """(k_ps, k_ps k_p, k_ps k_i, k_ps k_d, k_ω) of the gain vector (GainSet.vector order)."""
    return np.array([g[0], g[0] * g[1], g[0] * g[2], g[0] * g[3], g[4]])


def poses(n: int, w: float) -> list[np.ndarray]:
    """The arm's certificate poses: straight (q = 0), every roll at ±w, every pitch at ±w, and both at
    ±w/√2."""
    roll, pitch = np.tile([1.0, 0.0], n), np.tile([0.0, 1.0], n)
    out = [np.zeros(2 * n)]
    for d in (roll, pitch, (roll + pitch) / np.sqrt(2)):
        out += [w * d, -w * d]
    return out
