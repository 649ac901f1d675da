"""The CasADi functions the closed-loop model (closed_loop.py) evaluates, built once per parameter
file: the linearised plant, the controller's step and the rest conditions, with their Jacobians.

Plant (continuous, the harness's assumptions without its non-smooth parts):

    D(θ) θ̈ + C(θ, θ̇) θ̇ + G(θ) = −J_Λ(θ) f,        f_n = K_L (λ_n(θ) − l_s(θ_s,n))     (eq. 5, 7)
    J ω̇_n = K_t I_n − h(θ_s,n) f_n,                  θ̇_s,n = ω_n                         (eq. 7)
    velocity mode: I_n = k_pd (c_n − ω_n) + ξ_n,     ξ̇_n = k_id (c_n − ω_n)     (the drive's PI, [drive])
    current mode:  I_n = c_n

with taut strings, no Coulomb friction, no dead zone and no limits (a linearisation sees
none of them). The plant is the generated ``triad_plant_parametric`` with its strings and
follower as a vector of numbers: payload mismatch scales m and I together (so D, C, G, which
they enter linearly), an [envelope] corner sets the follower's mass (its inertia scaled with
it) and centre-of-mass height; stiffness mismatch scales K_L.

Controller (discrete, period dt, the bundle's step): C1 with the trapezoidal integral
I⁺ = I + dt (e + e₋₁)/2, u = q̈ + k_p e + k_i I⁺ + k_d (q̇ − θ̇); C2 + C3 of the
*nominal* model; C4 c = k_ps (f_sel − f̂) − k_ω (ω̂ − ω_λ) with ω̂ the backward difference
of the encoder and ω_λ = −J_Λ θ̇ / h the motor rates the joint's motion asks for (k_ω = 0 in
velocity mode and for the paper's current-mode C4). The command
is held over the period (zero-order hold) and applied without delay, as in the harness.

Rest (q = θ₀ held, θ̇ = ω = 0): θ̈ = 0, ω̇ = 0, in velocity mode ξ̇ = 0 (c = 0), and the
integral's fixed point, e = 0 with k_i > 0, else v = k_i I = 0.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..functions.controller import motor_rate_reference
from ..functions.plant import PLANT_PARAMETERS
from ..model.plant_numbers import drive_gains, h_min
from ..params import Params

Functions = Mapping[str, ca.Function]


@dataclass(frozen=True)
class LoopFunctions:
    """The closed loop's CasADi functions. x = (θ, θ̇, θ_s, ω, [ξ]) the plant's state (ξ in velocity
    mode), c the motor command, z = (I, e₋₁, θ_s,₋₁) the controller's, g = (k_ps, k_p, k_i, k_d, k_ω),
    q the setpoint, col the selected allocation column one-hot, mis the plant vector
    (PLANT_PARAMETERS, followed by dpi in the adaptive case)."""

    velocity: bool  # control.output = "velocity": the drive's PI integral ξ is a state
    adaptive: bool  # control.adapt with an [envelope]: C2 + C3 of triad_cascade_adapt, dpi in mis
    nx: int  # states of x
    nz: int  # states of z
    plant: ca.Function  # (x, c, mis) -> (ẋ, ∂ẋ/∂x, ∂ẋ/∂c, f, h)
    free: ca.Function  # (θ, mis) -> θ̈ at rest with no tension: −D⁻¹ G
    mass: Callable[[np.ndarray, np.ndarray], ca.DM]  # (θ, mis) -> D(θ) of the plant
    ctrl: ca.Function  # (x, z, g, q, col, mis) -> (c, ∂c/∂x, ∂c/∂z, ∂z⁺/∂x, ∂z⁺/∂z, F)
    rate_ref: ca.Function  # x -> ∂ω_λ/∂θ̇
    partials: ca.Function  # (x, u, col, mis) -> (∂F_col/∂x, ∂F_col/∂u, ∂f/∂x) at fixed u
    alloc: ca.Function  # (θ, θ̇, u) -> F of the controller's own model (dpi = 0)
    model_tau: ca.Function  # (θ, θ̇, u, mis) -> C2's torque
    model_alloc: ca.Function  # (θ, θ̇, u, mis) -> C3's allocation F
    equilibrium: ca.Function  # (y, g, q, col, mis, has_i) -> (rest residual, its Jacobian in y, c)


def loop_functions(p: Params, functions: Functions) -> LoopFunctions:
    """The closed loop's functions of ``p`` from the generated ones (``functions`` by name); the rest's
    unknowns y = (θ, θ_s, [ξ], v = k_i I)."""
    velocity = p.control.output == "velocity"
    dt = p.control.dt
    h_f = functions["tsa_transmission"]
    ctrl: Callable = functions["triad_controller_model"]
    mo = p.motor
    kpd, kid = drive_gains(p)  # the file's [drive], as the plant

    theta, theta_dot = ca.SX.sym("theta", 2), ca.SX.sym("theta_dot", 2)
    theta_s, omega, xi = ca.SX.sym("theta_s", 3), ca.SX.sym("omega", 3), ca.SX.sym("xi", 3)
    cmd = ca.SX.sym("cmd", 3)
    # The plant: the generated triad_plant_parametric, its strings and follower a run-time vector
    # (PLANT_PARAMETERS), so that a mismatch corner or an [envelope] corner is a vector of numbers.
    # With control.adapt and an [envelope] the plant may be paired with C2 at its own follower (the
    # estimate converged): C2 + C3 of triad_cascade_adapt with dpi = pi_b(plant) - pi_b(model) appended to
    # the vector; otherwise the vector is the plant's alone and C2 is the controller's fixed model.
    adaptive = p.control.adapt and p.envelope is not None
    n_plant = len(PLANT_PARAMETERS)
    mis = ca.SX.sym("plant", n_plant + (9 if adaptive else 0))
    if adaptive:
        adapt, f_min0 = functions["triad_cascade_adapt"], p.string.f_min

        def ctrl(th: ca.SX, thd: ca.SX, u_: ca.SX, dpi: ca.SX = mis[n_plant:]) -> tuple[ca.SX, ca.SX, ca.SX]:
            tau_, F_, det_ = adapt(th, thd, u_, ca.DM.zeros(3), f_min0, ca.DM.zeros(2), dpi)[:3]
            return tau_, F_, det_

    plant_par = mis[:n_plant]
    x = ca.vertcat(theta, theta_dot, theta_s, omega, *([xi] if velocity else []))
    nx = x.numel()

    theta_ddot, f, h, _ = functions["triad_plant_parametric"](
        theta, theta_dot, theta_s, ca.DM.ones(3), plant_par
    )
    mass_p = functions["triad_mass_parametric"]

    def mass(th: np.ndarray, pv: np.ndarray) -> ca.DM:
        return mass_p(th, pv[:n_plant])

    free = ca.Function(
        "free",
        [theta, mis],
        [
            functions["triad_plant_parametric"](
                theta, ca.DM.zeros(2), ca.DM.zeros(3), ca.DM.zeros(3), plant_par
            )[0]
        ],
    )
    current = kpd * (cmd - omega) + xi if velocity else cmd
    omega_dot = (mo.torque_constant * current - h * f) / mo.inertia
    rhs = [theta_dot, theta_ddot, omega, omega_dot] + ([kid * (cmd - omega)] if velocity else [])
    xdot = ca.vertcat(*rhs)
    plant = ca.Function(
        "plant_lin", [x, cmd, mis], [xdot, ca.jacobian(xdot, x), ca.jacobian(xdot, cmd), f, h]
    )

    # Controller: z = (I, e_prev, theta_s_prev), gains g = (kps, kp, ki, kd, kw), q fixed.
    integral, e_prev, ts_prev = ca.SX.sym("I", 2), ca.SX.sym("e_prev", 2), ca.SX.sym("ts_prev", 3)
    z = ca.vertcat(integral, e_prev, ts_prev)
    nz = z.numel()
    g, q = ca.SX.sym("g", 5), ca.SX.sym("q", 2)
    col = ca.SX.sym("col_onehot", 3)
    e = q - theta
    i_next = integral + dt * (e + e_prev) / 2
    u = g[1] * e + g[2] * i_next - g[3] * theta_dot
    _tau, F, _det = ctrl(theta, theta_dot, u)
    f_sel = ca.mtimes(F, col)
    omega_hat = (theta_s - ts_prev) / dt
    h_ctrl = ca.vertcat(*[h_f(theta_s[n]) for n in range(3)])  # the controller's own model of h
    omega_lam = motor_rate_reference(functions["triad_jacobian"](theta), theta_dot, h_ctrl, h_min(p))
    c = g[0] * (f_sel - f) - g[4] * (omega_hat - omega_lam)
    rate_ref = ca.Function("rate_ref", [x], [ca.jacobian(omega_lam, theta_dot)])
    z_next = ca.vertcat(i_next, e, theta_s)
    ctrl_lin = ca.Function(
        "ctrl_lin",
        [x, z, g, q, col, mis],
        [c, ca.jacobian(c, x), ca.jacobian(c, z), ca.jacobian(z_next, x), ca.jacobian(z_next, z), F],
    )
    # Gain-free partials of the selected column at fixed u (the fast path of matrix()).
    u_in = ca.SX.sym("u_in", 2)
    F_u = ca.mtimes(ctrl(theta, theta_dot, u_in)[1], col)
    partials = ca.Function(
        "partials", [x, u_in, col, mis], [ca.jacobian(F_u, x), ca.jacobian(F_u, u_in), ca.jacobian(f, x)]
    )
    u_sym = ca.SX.sym("u", 2)
    # The columns the selection takes at rest: of the controller's own model (dpi = 0).
    alloc = ca.Function(
        "alloc",
        [theta, theta_dot, u_sym],
        [(ctrl(theta, theta_dot, u_sym, ca.DM.zeros(9)) if adaptive else ctrl(theta, theta_dot, u_sym))[1]],
    )
    # C2's torque and C3's allocation for the plant vector (its dpi in the adaptive case; unused otherwise).
    model_tau = ca.Function("model_tau", [theta, theta_dot, u_sym, mis], [ctrl(theta, theta_dot, u_sym)[0]])
    model_alloc = ca.Function(
        "model_alloc", [theta, theta_dot, u_sym, mis], [ctrl(theta, theta_dot, u_sym)[1]]
    )
    # Equilibrium unknowns y = (theta, theta_s, [xi], v = k_i I): residual and its Jacobian.
    v = ca.SX.sym("v", 2)
    u_eq = g[1] * e + v
    F_eq = ctrl(theta, ca.DM.zeros(2), u_eq)[1]
    c_eq = g[0] * (ca.mtimes(F_eq, col) - f)  # omega = 0: no rate term
    x_eq = ca.vertcat(theta, ca.DM.zeros(2), theta_s, ca.DM.zeros(3), *([xi] if velocity else []))
    xdot_eq = ca.substitute(xdot, ca.vertcat(x, cmd), ca.vertcat(x_eq, c_eq))
    y = ca.vertcat(theta, theta_s, *([xi] if velocity else []), v)
    # theta_ddot = 0, omega_dot = 0, (xi_dot = 0 <=> c = 0), and the integral's fixed point:
    # e = 0 when k_i > 0, otherwise v = 0.
    has_i = ca.SX.sym("has_i")
    res = ca.vertcat(xdot_eq[2:4], xdot_eq[7:10], *([c_eq] if velocity else []), has_i * e + (1 - has_i) * v)
    equilibrium = ca.Function("equilibrium", [y, g, q, col, mis, has_i], [res, ca.jacobian(res, y), c_eq])
    return LoopFunctions(
        velocity=velocity,
        adaptive=adaptive,
        nx=nx,
        nz=nz,
        plant=plant,
        free=free,
        mass=mass,
        ctrl=ctrl_lin,
        rate_ref=rate_ref,
        partials=partials,
        alloc=alloc,
        model_tau=model_tau,
        model_alloc=model_alloc,
        equilibrium=equilibrium,
    )
