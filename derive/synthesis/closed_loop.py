"""The one-period closed-loop map of plant + controller, linearised at an equilibrium.

The plant (eq. 5, 7 with taut strings, in velocity mode the drive's PI of [drive]; no Coulomb
friction, dead zone or limits: a linearisation sees none of them) and the controller's step (C1
with the trapezoidal integral, C2 + C3 of the *nominal* model, C4), their equations and their
CasADi functions: loop_functions.py. The command is held over the period (zero-order hold) and
applied without delay, as in the harness.

Discretisation: the exact zero-order hold of the linearised plant, [A_d B_d] from
expm([[A, B], [0, 0]] dt). Closed loop on X = (x, z), z = (I, e₋₁, θ_s,₋₁):

    X⁺ = M X,  M = [[A_d + B_d K_x, B_d K_z], [Z_x, Z_z]].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import scipy.linalg

from ..functions.plant import plant_parameters
from ..model.allocation import select_column
from ..model.plant_numbers import motor_angles_for_lengths
from ..model.regressor import base_parameters_of
from ..params import Params
from .loop_functions import Functions, loop_functions
from .loop_types import GainSet, Mismatch, NoEquilibrium, plant_base_parameters, plant_vector

NOMINAL = Mismatch()  # the plant of the controller's model (the default of every method's ``mis``)


class ClosedLoopModel:
    """Builds the CasADi expressions once per parameter file; evaluates the linearisation
    for any gains, mismatch, joint angle and allocation column."""

    def __init__(self, p: Params, functions: Functions) -> None:
        self.p = p
        self.dt = p.control.dt
        self._lam, self._h = functions["triad_lambda"], functions["tsa_transmission"]
        self._cache: dict = {}
        self._columns: dict = {}
        self._warm: dict = {}
        self._rest: dict = {}
        self._plant_nominal = np.array(plant_parameters(p))
        self._pi_model = base_parameters_of(p.controller_view())
        fn = loop_functions(p, functions)
        self.velocity, self.adaptive, self.nx, self.nz = fn.velocity, fn.adaptive, fn.nx, fn.nz
        self._plant, self._free_p, self._mass_p, self._ctrl = fn.plant, fn.free, fn.mass, fn.ctrl
        self._rate_ref, self._partials, self._alloc = fn.rate_ref, fn.partials, fn.alloc
        self._model_tau, self._model_alloc, self._eq = fn.model_tau, fn.model_alloc, fn.equilibrium

    # ------------------------------------------------------------------
    def column_candidates(self, theta0: np.ndarray, tol: float = 1e-6) -> list[int]:
        """The allocation columns the selection can take at rest at theta0: the one it selects,
        plus any tied with it (at θ = 0 all three give f_min, and any may be selected)."""
        key = (tuple(np.round(theta0, 12)), tol)
        if key not in self._columns:
            self._columns[key] = self._column_candidates(theta0, tol)
        return self._columns[key]

    def _column_candidates(self, theta0: np.ndarray, tol: float) -> list[int]:
        F = np.array(self._alloc(theta0, np.zeros(2), np.zeros(2)))
        chosen = select_column(F, self.p.string.f_min, 1e-9)
        cols = [chosen] if chosen is not None else []
        for i in range(3):
            if i not in cols and np.allclose(
                F[:, i], F[:, chosen if chosen is not None else i], rtol=tol, atol=tol * self.p.string.f_min
            ):
                cols.append(i)
        return sorted(cols)

    def rest_tensions(self, theta0: np.ndarray, col: int, mis: Mismatch = NOMINAL) -> np.ndarray:
        """Column col of the allocation at rest at theta0, N: the tensions the plant of payload factor s
        needs, τ = s G(θ₀). The controller's model asks for G(θ₀) + D u, and its integral settles at the
        u that supplies the rest, u* = (s − 1) D⁻¹ G(θ₀) (s = 1: u* = 0). With an [envelope] the model is its
        design point (Params.controller_view), not the file's follower: u* ≠ 0 for the nominal plant too."""
        z2 = np.zeros(2)
        pv = self.plant_vector(mis)
        # C2's model is the plant's follower: u* = 0
        if mis.adapted or (
            mis.payload == 1.0 and mis.mass is None and mis.com_z is None and self.p.envelope is None
        ):
            return np.array(self._model_alloc(theta0, z2, z2, pv))[:, col]
        g = np.array(self._model_tau(theta0, z2, z2, pv)).ravel()
        d = np.column_stack([np.array(self._model_tau(theta0, z2, e, pv)).ravel() - g for e in np.eye(2)])
        # the plant's G = −D_p θ̈ with no tension and at rest
        g_plant = -np.array(self._mass_p(theta0, pv)) @ np.array(self._free_p(theta0, pv)).ravel()
        return np.array(self._model_alloc(theta0, z2, np.linalg.solve(d, g_plant - g), pv))[:, col]

    def plant_vector(self, mis: Mismatch) -> np.ndarray:
        """PLANT_PARAMETERS of the plant ``mis`` (see plant_vector); in the adaptive case followed by dpi, the
        pi_b C2 adds to its model's: the plant's own minus the model's when ``mis.adapted``, else 0."""
        v = plant_vector(self._plant_nominal, mis)
        if not self.adaptive:
            return v
        dpi = plant_base_parameters(self.p, mis) - self._pi_model if mis.adapted else np.zeros(9)
        return np.concatenate([v, dpi])

    def rest_motor_angles(self, theta0: np.ndarray, col: int, mis: Mismatch = NOMINAL) -> np.ndarray | None:
        """Motor angles that hold the rest tensions of the plant ``mis`` at theta0 (eq. 1 inverted), or None
        when a string cannot (rest_check says why: its length λ − f/K_L outside the stroke window, or its
        torque h f beyond what its motor holds, K_t I_s). Gain-free: cached per (θ₀, column, plant)."""
        key = (tuple(np.round(theta0, 12)), col, mis)
        if key not in self._rest:
            self._rest[key] = self.rest_check(theta0, col, mis)[0]
        return self._rest[key]

    def rest_check(
        self, theta0: np.ndarray, col: int, mis: Mismatch = NOMINAL
    ) -> tuple[np.ndarray | None, str]:
        """(motor angles holding the rest tensions at theta0, ""), or (None, why not, in the user's terms)."""
        p = self.p
        f = self.rest_tensions(theta0, col, mis)
        ls = np.array(self._lam(theta0)).ravel() - f / (p.string.stiffness * mis.stiffness)
        # also catches the huge tensions of a near-singular allocation
        if not np.all((ls > 0) & (ls < p.string.unwound_length)):
            return None, "a string's rest length lies outside (0, string.unwound_length)"
        ts = motor_angles_for_lengths(p, ls)
        lo, hi = p.limits.motor_angle_min, p.limits.motor_angle_max
        if np.any(out := (ts < lo) | (ts > hi)):
            n = int(np.argmax(out))
            return (
                None,
                f"string {n + 1} needs a motor angle of {ts[n]:.4g} rad, outside limits.motor_angle_min..max "
                f"[{lo:g}, {hi:.4g}] rad",
            )
        torque, most = self.holding_torques(ts, f), p.motor.torque_constant * p.motor.max_current
        if np.any(torque > most):  # that motor is back-driven at its current limit
            n = int(np.argmax(torque))
            return None, (
                f"motor {n + 1} would hold its string ({f[n]:.3g} N) with {1e3 * torque[n]:.3g} mN m, more "
                f"than motor.torque_constant x motor.max_current = {1e3 * most:.3g} mN m"
            )
        return ts, ""

    def holding_torques(self, theta_s: np.ndarray, f: np.ndarray) -> np.ndarray:
        """N m: h(θ_s) f, the torque each motor holds its string with at rest (eq. 7 at ω̇ = 0)."""
        return np.array([float(self._h(t)) for t in theta_s]) * np.asarray(f)

    def _rest_state(
        self, theta0: np.ndarray, gains: GainSet, col: int, mis: Mismatch
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x*, u*, e*) with q = theta0 held: Newton on the rest conditions, from the motor angles
        that hold the nominal rest tensions (warm-started from the last solution nearby in the gains).
        With integral action e* = 0 (set exactly once converged: θ* = q) and u* = v* = k_i I*; without
        it v* = 0 and u* = k_p e*."""
        p = self.p
        onehot = np.eye(3)[col]
        mvec = self.plant_vector(mis)
        ts = self.rest_motor_angles(theta0, col, mis)
        if ts is None:
            raise NoEquilibrium(
                f"theta = {list(theta0)}, {mis}: the rest tensions lie outside the stroke window"
            )
        y = np.concatenate([theta0, ts, *([np.zeros(3)] if self.velocity else []), np.zeros(2)])
        if self.velocity:  # the drive's integral holds the load: K_t xi = h f
            _, _, _, f, h = (np.array(a).ravel() for a in self._plant(self._x_of(y), np.zeros(3), mvec))
            y[5:8] = h * f / p.motor.torque_constant
        warm_key = (tuple(np.round(theta0, 12)), col, mis, gains.ki > 0)
        y = self._warm.get(warm_key, y).copy()  # the last solution nearby in the gains
        g = gains.vector()
        has_i = 1.0 if gains.ki > 0 else 0.0
        converged = False
        for _ in range(30):
            r, jac, _ = self._eq(y, g, theta0, onehot, mvec, has_i)
            r = np.array(r).ravel()
            step = np.linalg.solve(np.array(jac), r)
            y = y - step
            if np.max(np.abs(step)) < 1e-13 * max(1.0, np.max(np.abs(y))):
                converged = True
                break
        ts = y[2:5]
        lim = p.limits
        # Newton may cross the fold of eq. 1 at θ_s = 0 onto the mirrored branch (h < 0: C4's force loop
        # then feeds back positively): outside the stroke window, not an operating point.
        if (
            not (np.all(np.isfinite(y)) and converged)
            or np.any(ts < lim.motor_angle_min * (1 - 1e-9))
            or np.any(ts > lim.motor_angle_max * (1 + 1e-9))
        ):
            raise NoEquilibrium(
                f"theta = {list(theta0)}, {mis}: no equilibrium inside the stroke window (motor angles "
                f"{np.round(ts, 3).tolist()} rad)"
            )
        self._warm[warm_key] = y
        if gains.ki > 0:
            y = y.copy()
            y[:2] = theta0
        e = theta0 - y[:2]
        return self._x_of(y), y[-2:] + gains.kp * e, e

    def rest_load_torques(
        self, theta0: np.ndarray, gains: GainSet, col: int, mis: Mismatch = NOMINAL
    ) -> np.ndarray:
        """N m: h f, the string torque each motor holds at the equilibrium with q = theta0."""
        x = self.linear_plant(theta0, gains, col, mis)[0]
        _, _, _, f, h = (np.array(a).ravel() for a in self._plant(x, np.zeros(3), self.plant_vector(mis)))
        return h * f

    def _x_of(self, y: np.ndarray) -> np.ndarray:
        parts = [y[:2], np.zeros(2), y[2:5], np.zeros(3)]
        if self.velocity:
            parts.append(y[5:8])
        return np.concatenate(parts)

    def linear_plant(self, theta0: np.ndarray, gains: GainSet, col: int, mis: Mismatch) -> tuple:
        """Cached (x*, u*, e*, A_d, B_d, F_x, F_u, f_x, B_d (F_x − f_x), B_d F_u, B_d W) at the
        equilibrium: u* C1's output at rest, F_x and F_u the selected column's partials at fixed u,
        f_x the plant tension's, W = ∂ω_λ/∂θ̇ the rate reference's. The rest depends on the gains only
        through k_ps in current mode (the motor's load current is a force error; in velocity mode
        c* = 0 and f = f_sel) and through k_p without integral action (e* = u*/k_p; with it e* = 0).
        A and B do not depend on the command (it enters xdot linearly): taken at c = 0."""
        key = (
            tuple(np.round(theta0, 12)),
            col,
            mis,
            gains.ki > 0,
            None if self.velocity else gains.kps,
            None if gains.ki > 0 else gains.kp,
        )
        hit = self._cache.get(key)
        if hit is None:
            # the rest does not see the drive's gain
            x, v, e = self._rest_state(theta0, gains, col, replace(mis, drive=1.0))
            mvec = self.plant_vector(mis)
            _, A, B, _, _ = (np.array(a) for a in self._plant(x, np.zeros(3), mvec))
            # the drive's current (and so the motor's acceleration) at its equivalent gain
            if mis.drive != 1.0:
                B[7:10] *= mis.drive
                if self.velocity:  # I = k_pd (c - omega) + xi: the omega and xi columns of the omega_dot rows
                    A[7:10, 7:13] *= mis.drive
            nx, nu = self.nx, 3
            aug = np.zeros((nx + nu, nx + nu))
            aug[:nx, :nx], aug[:nx, nx:] = A, B
            phi = scipy.linalg.expm(aug * self.dt)
            Fx, Fu, fx = (np.array(a) for a in self._partials(x, v, np.eye(3)[col], mvec))
            Ad, Bd = phi[:nx, :nx], phi[:nx, nx:]
            W = np.array(self._rate_ref(x))  # ∂ω_λ/∂θ̇ (at rest ω_λ depends on nothing else)
            hit = self._cache[key] = (x, v, e, Ad, Bd, Fx, Fu, fx, Bd @ (Fx - fx), Bd @ Fu, Bd @ W)
        return hit

    def _state(self, gains: GainSet, x: np.ndarray, v: np.ndarray, e: np.ndarray) -> np.ndarray:
        integral = (v - gains.kp * e) / gains.ki if gains.ki > 0 else np.zeros(2)
        return np.concatenate([integral, e, x[4:7]])

    def matrix_casadi(
        self, theta0: np.ndarray, gains: GainSet, col: int, mis: Mismatch = NOMINAL
    ) -> np.ndarray:
        """M from CasADi's Jacobians of the controller step (the reference for matrix())."""
        x, v, e, Ad, Bd, *_ = self.linear_plant(theta0, gains, col, mis)
        z = self._state(gains, x, v, e)
        mvec = self.plant_vector(mis)
        _, kx, kz, zx, zz, _ = (
            np.array(a) for a in self._ctrl(x, z, gains.vector(), theta0, np.eye(3)[col], mvec)
        )
        keep = self._kept(gains)
        return np.block([[Ad + Bd @ kx, Bd @ kz], [zx, zz]])[np.ix_(keep, keep)]

    def matrix(self, theta0: np.ndarray, gains: GainSet, col: int, mis: Mismatch = NOMINAL) -> np.ndarray:
        """M of the one-period closed-loop map at the equilibrium with q = theta0 (matrices() of one case)."""
        return self.matrices([(theta0, col, mis)], gains)[0]

    def matrices(self, cases: Sequence[tuple[np.ndarray, int, Mismatch]], gains: GainSet) -> np.ndarray:
        """M at each (theta0, col, mis) of ``cases``, stacked, on the states that act (_kept): assembled from
        the cached gain-free partials (equal to matrix_casadi; tested), all cases in one elementwise pass."""
        hits = [self.linear_plant(th, gains, col, mis) for th, col, mis in cases]
        Ad, Bd, BdF, BdFu, BdW = (np.stack([h[k] for h in hits]) for k in (3, 4, 8, 9, 10))
        nx, dt = self.nx, self.dt
        kps, kp, ki, kd, kw = gains.vector()
        n = nx + 7
        M = np.zeros((len(hits), n, n))
        # x-rows: A_d + B_d K_x, with K_x = k_ps (F_x − f_x + F_u u_x) − k_ω/dt on the motor angles.
        M[:, :nx, :nx] = Ad + kps * BdF
        M[:, :nx, 0:2] -= (kps * (kp + ki * dt / 2)) * BdFu
        M[:, :nx, 2:4] -= (kps * kd) * BdFu
        M[:, :nx, 2:4] += kw * BdW  # C4's rate reference ω_λ = −J_Λ θ̇ / h
        M[:, :nx, 4:7] -= (kw / dt) * Bd
        # B_d K_z: the integral and the previous error through u, the previous motor angles through ω̂.
        M[:, :nx, nx : nx + 2] = (kps * ki) * BdFu
        M[:, :nx, nx + 2 : nx + 4] = (kps * ki * dt / 2) * BdFu
        M[:, :nx, nx + 4 : nx + 7] = (kw / dt) * Bd
        # z-rows: I⁺ = I + dt (e + e₋₁)/2, e₋₁⁺ = e = q − θ, θ_s,₋₁⁺ = θ_s.
        eye2 = np.eye(2)
        M[:, nx : nx + 2, 0:2] = -dt / 2 * eye2
        M[:, nx : nx + 2, nx : nx + 2] = eye2
        M[:, nx : nx + 2, nx + 2 : nx + 4] = dt / 2 * eye2
        M[:, nx + 2 : nx + 4, 0:2] = -eye2
        M[:, nx + 4 : nx + 7, 4:7] = np.eye(3)
        keep = self._kept(gains)
        return M[:, keep][:, :, keep]

    def command_rows(
        self, theta0: np.ndarray, gains: GainSet, col: int, mis: Mismatch = NOMINAL
    ) -> np.ndarray:
        """K with c = K X (the linearised C4 command in the coordinates of matrix())."""
        x, v, e, Ad, Bd, *_ = self.linear_plant(theta0, gains, col, mis)
        z = self._state(gains, x, v, e)
        mvec = self.plant_vector(mis)
        _, kx, kz, *_ = (np.array(a) for a in self._ctrl(x, z, gains.vector(), theta0, np.eye(3)[col], mvec))
        K = np.hstack([kx, kz])
        return K[:, self._kept(gains)]

    def equilibrium_command(self, theta0: np.ndarray, gains: GainSet, col: int) -> np.ndarray:
        """c*, C4's command at the nominal plant's rest at theta0 (release.transient clamps c* + δc)."""
        x, v, e, *_ = self.linear_plant(theta0, gains, col, NOMINAL)
        z = self._state(gains, x, v, e)
        c = self._ctrl(x, z, gains.vector(), theta0, np.eye(3)[col], self.plant_vector(NOMINAL))[0]
        return np.array(c).ravel()

    def _kept(self, gains: GainSet) -> list[int]:
        """The states of X that act: the integral and previous errors only with k_i > 0, the
        previous motor angles only with k_ω ≠ 0 (otherwise they drive nothing)."""
        keep = list(range(self.nx))
        keep += [self.nx + i for i in range(4)] if gains.ki > 0 else []
        keep += [self.nx + 4 + i for i in range(3)] if gains.kw != 0 else []
        return keep

    def spectral_radius(self, theta0: np.ndarray, gains: GainSet, mis: Mismatch = NOMINAL) -> float:
        """The largest eigenvalue modulus of M over the columns the selection can take at theta0."""
        cases = [(theta0, col, mis) for col in self.column_candidates(theta0)]
        return float(np.max(np.abs(np.linalg.eigvals(self.matrices(cases, gains)))))

    def feasible(self, theta0: np.ndarray, mis: Mismatch = NOMINAL) -> bool:
        """Every candidate column's rest tensions can be held inside the stroke window at theta0."""
        return all(
            self.rest_motor_angles(theta0, col, mis) is not None for col in self.column_candidates(theta0)
        )
