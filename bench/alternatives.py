"""What a user would write without this toolchain, for the benchmark: the model through
``sympy.lambdify`` with NumPy, and a plain NumPy closed loop (the same plant as
validate/loop/csrc/sil_loop.c, one explicit Python loop). Written once, by hand."""

from __future__ import annotations

import math

import numpy as np
import sympy as sp

from derive import model
from derive.model import allocation
from derive.model import symbols as S
from derive.model.plant_numbers import motor_stop_angle
from derive.params import Params
from validate.loop.plant import PlantConfig


class LambdifyModel:
    """The controller's model functions via sympy.lambdify (NumPy), with the generated
    loader's ``load(name)`` interface so the Python reference cascade can run on it."""

    def __init__(self, p: Params) -> None:
        M = model.build()
        nums = {k: sp.Float(v) for k, v in S.values(p).items()}
        th, td, u = list(S.theta), list(S.theta_dot), list(S.u)
        cols = allocation.force_columns(M.jacobian, M.inverse_dynamics, S.f_min)
        F = sp.Matrix(allocation.force_matrix_entries(M.jacobian, M.inverse_dynamics, S.f_min, columns=cols))
        dets = [d for _, d in cols]
        self.p = p
        self._cm = sp.lambdify(
            [th, td, u],
            [M.inverse_dynamics.xreplace(nums), F.xreplace(nums), sp.Matrix(dets).xreplace(nums)],
            "numpy",
            cse=True,
        )
        self._lam = sp.lambdify([th], M.string_lengths.xreplace(nums), "numpy", cse=True)
        self._J = sp.lambdify([th], M.jacobian.xreplace(nums), "numpy", cse=True)
        self._D = sp.lambdify([th], M.mass.xreplace(nums), "numpy", cse=True)
        self._bias = sp.lambdify([th, td], M.bias.xreplace(nums), "numpy", cse=True)
        self._ls = sp.lambdify([S.theta_s], M.string_length.xreplace(nums), "numpy")
        self._h = sp.lambdify([S.theta_s], M.transmission.xreplace(nums), "numpy")

    def load(self, name: str):
        if name == "triad_controller_model":
            return lambda th, td, u: self._cm(list(th), list(td), list(u))
        if name == "triad_lambda":
            return lambda th: self._lam(list(th))
        if name == "tsa_string_length":
            return lambda ts: self._ls(float(ts))
        raise KeyError(name)


def numpy_closed_loop(
    plant: PlantConfig, lm: LambdifyModel, controller, q, qd, qdd, substeps: int, theta_s0: np.ndarray
) -> np.ndarray:
    """The closed loop of validate/loop/csrc/sil_loop.c (semi-implicit Euler, drive PI with the
    proportional term implicit, Karnopp friction, eq. 8 limits), written in NumPy.
    Returns the joint angles after each control period."""
    p = plant.params
    mo = p.motor
    dt = p.control.dt / substeps
    kp, ki = plant.drive_gains()
    stop = motor_stop_angle(p)
    th, td = np.zeros(2), np.zeros(2)
    ts, w, z = np.array(theta_s0, float), np.zeros(3), np.zeros(3)
    out = np.zeros((len(q), 2))

    def tensions(th, ts):
        lam = np.array(lm._lam(list(th)), float).ravel()
        ls = np.sqrt(
            (p.string.unwound_length - p.string.radius * ts)
            * (p.string.unwound_length + p.string.radius * ts)
        )
        return p.string.stiffness * np.maximum(0.0, lam - ls)

    for k in range(len(q)):
        f = tensions(th, ts)
        r = controller.step(q[k], qd[k], qdd[k], th, td, f, ts)
        cmd = r.motor_command
        for _ in range(substeps):
            f = tensions(th, ts)
            J = np.array(lm._J(list(th)), float)
            D = np.array(lm._D(list(th)), float)
            bias = np.array(lm._bias(list(th), list(td)), float).ravel()
            acc = np.linalg.solve(D, -J @ f - bias)
            h = ts * p.string.radius**2 / np.sqrt(p.string.unwound_length**2 - (ts * p.string.radius) ** 2)
            for n in range(3):
                a = dt / mo.inertia
                load = h[n] * f[n]
                target = 0.0 if abs(cmd[n]) < p.control.deadband else cmd[n]
                current = kp * target + z[n]
                drive = mo.torque_constant * kp
                net_rest = mo.torque_constant * current - load
                fric = mo.coulomb_friction * (np.sign(w[n]) if w[n] != 0 else np.sign(net_rest))
                saturated = False
                if w[n] == 0.0 and abs(net_rest) <= mo.coulomb_friction:
                    w1 = 0.0
                else:
                    w1 = (w[n] + a * (mo.torque_constant * current - load - fric)) / (1 + a * drive)
                    i1 = kp * (target - w1) + z[n]
                    if abs(i1) > mo.max_current:
                        saturated = True
                        w1 = w[n] + a * (mo.torque_constant * math.copysign(mo.max_current, i1) - load - fric)
                    if w[n] != 0.0 and w1 * w[n] < 0 and abs(net_rest) <= mo.coulomb_friction:
                        w1 = 0.0
                if not saturated:
                    z[n] += dt * ki * (target - w1)
                w1 = w[n] + np.clip(w1 - w[n], -mo.max_acceleration * dt, mo.max_acceleration * dt)
                w[n] = np.clip(w1, -mo.max_velocity, mo.max_velocity)
                ts[n] += dt * w[n]
                if abs(ts[n]) > stop:
                    ts[n], w[n] = math.copysign(stop, ts[n]), 0.0
            td = td + dt * acc
            th = th + dt * td
        out[k] = th
    return out
