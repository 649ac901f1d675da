"""Beyond the paper (Section V-E, "robustness of the control system to external forces"): the terms of
the generalized-momentum observer (De Luca et al.; Haddadin et al., "Robot Collisions: A Survey on
Detection, Isolation, and Identification", 2017), from the derivation of eq. 5.

With eq. 5 as the plant, D(θ) θ̈ + C(θ, θ̇) θ̇ + G(θ) = τ_act + τ_ext, and the actuators' torque
measured through the load cells, τ_act = −J_Λ(θ) f (eq. 6), the generalized momentum p = D(θ) θ̇ obeys

    ṗ = Ḋ θ̇ + D θ̈ = τ_act + τ_ext + n(θ, θ̇),   n = Ḋ(θ, θ̇) θ̇ − h(θ, θ̇),  h = C(θ, θ̇) θ̇ + G(θ),

with Ḋ = Σ_k ∂D/∂θ_k θ̇_k by the chain rule (no property of C assumed; for eq. 5's Christoffel C,
Ḋ = C + Cᵀ and n = Cᵀ θ̇ − G, which tests/test_observer.py checks). The residual

    r = K_O (p(t) − p(0) − ∫₀ᵗ (τ_act + n + r) ds)

then obeys ṙ = K_O (τ_ext − r): a first-order estimate of the external torque without θ̈.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import sympy as sp

from . import symbols as S

if TYPE_CHECKING:
    from ..params import Params


def momentum(D: sp.Matrix, theta_dot: sp.Matrix = S.theta_dot) -> sp.Matrix:
    """p = D(θ) θ̇ (kg m² rad/s), a 2x1 column."""
    return D * theta_dot


def momentum_drift(
    D: sp.Matrix, bias: sp.Matrix, theta: sp.Matrix = S.theta, theta_dot: sp.Matrix = S.theta_dot
) -> sp.Matrix:
    """n(θ, θ̇) = Ḋ θ̇ − h(θ, θ̇) (N m), h = C θ̇ + G the model's bias torque: ṗ − τ_act − τ_ext, the part of ṗ
    the model knows."""
    D_dot = sum((D.diff(theta[k]) * theta_dot[k] for k in range(len(theta))), sp.zeros(*D.shape))
    return D_dot * theta_dot - bias


# The contact threshold's ingredients (observer_constants): how far the residual may stray on a healthy joint.
NOISE_SIGMAS = 6.0  # the load-cell noise's share: this many standard deviations of the filtered residual
PAYLOAD_UNCERTAINTY = (
    0.2  # without [envelope]: the follower's mass known to +-20 % (the certificate's robust case)
)
GRID_HALF_WIDTH = 0.2  # rad: the gravity-torque error is bounded over |theta_i| <= this
THRESHOLD_FLOOR = 1e-3  # N m: never below this (the goals' resolution)


def observer_constants(p: Params) -> dict[str, float]:
    """K_O = 2 pi [observer] bandwidth_hz (1/s) and the contact threshold (N m, per axis the larger):

        threshold = NOISE_SIGMAS σ_r + max_θ |G_plant(θ) − G(θ)|  (at least THRESHOLD_FLOOR),

    σ_r: the load cells' noise σ_f through τ_act = −J_Λ f (σ_f ‖J_Λ,i(0)‖ per axis) and the residual's
    discrete first-order filter (α = K_O dt: variance ratio α / (2 − α)), and the rate's noise σ_θ̇ through
    K_O p = K_O D θ̇ unfiltered (K_O ‖D_i(0)‖ σ_θ̇), added in quadrature; the second term the gravity
    torque a payload the model does not know exerts, over the corners of [envelope] (mass, com_z) or a
    ±PAYLOAD_UNCERTAINTY mass without it, on the grid |θ_i| <= GRID_HALF_WIDTH. ``[observer] threshold``
    replaces the sum."""
    import numpy as np

    from . import assemble

    p = p.controller_view()  # the observer's D and G are the controller's model
    model = assemble.build()
    values = S.values(p)
    k_o = 2.0 * np.pi * p.observer.bandwidth_hz
    J0 = np.array(model.jacobian.xreplace({**values, S.theta[0]: 0.0, S.theta[1]: 0.0}).evalf(), float)
    alpha = k_o * p.control.dt
    D0 = np.array(model.mass.xreplace({**values, S.theta[0]: 0.0, S.theta[1]: 0.0}).evalf(), float)
    sigma_r = np.hypot(
        p.observer.force_noise * np.linalg.norm(J0, axis=1) * np.sqrt(alpha / (2.0 - alpha)),
        k_o * np.linalg.norm(D0, axis=1) * p.observer.rate_noise,
    )
    G = sp.lambdify(
        [S.theta, S.m, S.rho[2]],
        model.gravity.xreplace({k: v for k, v in values.items() if k not in (S.m, S.rho[2])}),
        "numpy",
    )
    m, com_z = p.follower.mass, p.follower.com[2]
    env = p.envelope
    corners = (
        [(mc, cz) for mc in env.mass for cz in env.com_z]
        if env is not None
        else [(m * (1 - PAYLOAD_UNCERTAINTY), com_z), (m * (1 + PAYLOAD_UNCERTAINTY), com_z)]
    )
    grid = np.linspace(-GRID_HALF_WIDTH, GRID_HALF_WIDTH, 9)
    model_error = np.zeros(2)
    for a in grid:
        for b in grid:
            nominal = np.array(G([a, b], m, com_z), float).ravel()
            for mc, cz in corners:
                model_error = np.maximum(
                    model_error, np.abs(np.array(G([a, b], mc, cz), float).ravel() - nominal)
                )
    derived = float(np.max(NOISE_SIGMAS * sigma_r + model_error))
    threshold = p.observer.threshold if p.observer.threshold is not None else max(derived, THRESHOLD_FLOOR)
    return {
        "gain": float(k_o),
        "threshold": float(threshold),
        "noise_sigma": float(np.max(sigma_r)),
        "model_error": float(np.max(model_error)),
    }
