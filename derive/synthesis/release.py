"""The large-signal release of the linearised loop (criterion 4, criteria.Evaluator.transient_ok and
release_ok): the joint let go off its setpoint from rest, the one-period map X⁺ = M X of closed_loop.py
stepped with, in current mode, the drive's current clamp in the loop, and with the bundle's soft start
(control.soft_start), over whose first n periods C1's spring k_p e + k_i ∫e is scaled by s_k = k / n; and
the bundle's startup itself (handoff): held where the pretension left it, the windup set faded in, the
tracking set from the error's first zero crossing on.

M and K are affine in (k_p, k_i) scaled together (both enter C1's output u linearly, and with k_i > 0 the
equilibrium does not depend on them: e* = 0, k_i I* = u*), so M(s) = M(1) + 2 (1 − s) (M(½) − M(1)) from
two evaluations of the model, and likewise K(s).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from .loop_types import GainSet, Mismatch, NoEquilibrium

if TYPE_CHECKING:
    from .closed_loop import ClosedLoopModel

TRANSIENT_BLOCK = 50  # periods of a release propagated by one stacked product (propagate)


def transient(
    model: ClosedLoopModel,
    theta0: np.ndarray,
    gains: GainSet,
    col: int,
    offset: np.ndarray,
    steps: int,
    limit: float | None = None,
    fade_steps: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """(commands c_k, steps x 3; joint deviations θ_k − θ₀, steps x 2) of the linearised loop released
    from rest at θ₀ + offset with q = θ₀ (the joint displaced, strings at their rest lengths). With
    ``limit`` the plant receives each command clamped to ±limit (the current clamp of a current-mode drive:
    c* + δc saturated, c* the equilibrium's command); the commands returned are the controller's, before
    the clamp. With ``fade_steps`` = n > 0, C1's k_p and k_i are scaled by k / n in period k < n (the soft
    start, as the bundle's joint PID does from the hand-off on)."""
    M = model.matrix(theta0, gains, col)
    K = model.command_rows(theta0, gains, col)
    X = np.zeros(M.shape[0])
    X[0:2] = offset
    if gains.ki > 0:
        X[model.nx + 2 : model.nx + 4] = -offset  # e₋₁ = q − θ
    fade = None
    if fade_steps > 0 and (gains.kp > 0 or gains.ki > 0):
        half = replace(gains, kp=gains.kp / 2, ki=gains.ki / 2)  # the same states act (k_i > 0 or not)
        M_half, K_half = model.matrix(theta0, half, col), model.command_rows(theta0, half, col)
        fade = (2.0 * M_half - M, 2.0 * K_half - K, fade_steps)
    if limit is None:
        return propagate(M, K, X, steps, None, fade)
    B = np.zeros((M.shape[0], 3))
    B[: model.nx] = model.linear_plant(theta0, gains, col, Mismatch())[4]
    return propagate(M, K, X, steps, (B, model.equilibrium_command(theta0, gains, col), limit), fade)


def held_state(
    model: ClosedLoopModel, theta0: np.ndarray, gains: GainSet, col: int, offset: np.ndarray, n: int
) -> np.ndarray:
    """X of the bundle's hand-off, the joint held at θ₀ + offset until its pretension ended: the strings
    wound to the tensions that hold the follower at rest there (the pretension's targets, column ``col`` at
    u = 0), the motors at rest, C1's integral and previous error 0 (NoEquilibrium when no motor angles hold
    those tensions)."""
    at, there = model.rest_motor_angles(theta0, col), model.rest_motor_angles(theta0 + offset, col)
    if at is None or there is None:
        raise NoEquilibrium(f"theta = {list(theta0 + offset)}: no motor angles hold the follower there")
    X = np.zeros(n)
    X[0:2], X[4:7] = offset, there - at
    if gains.kw != 0:  # the previous motor angles (ω̂'s difference) are the present ones
        first = model.nx + (4 if gains.ki > 0 else 0)
        X[first : first + 3] = there - at
    return X


def propagate(
    M: np.ndarray,
    K: np.ndarray,
    X: np.ndarray,
    steps: int,
    clamp: tuple | None,
    fade: tuple | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(c_k = K X_k, X_k[0:2]) for k < steps of X_{k+1} = M X_k, or with ``clamp`` = (B, c*, limit)
    X_{k+1} = M X_k + B (sat(c* + c_k) − c* − c_k), sat the clamp to ±limit. With ``fade`` = (M₀, K₀, n)
    the map of period k < n is M₀ + (k/n)(M − M₀), its command rows K₀ + (k/n)(K − K₀).

    Where the clamp does not act the map is linear, so a block of TRANSIENT_BLOCK periods is one stacked
    product with M⁰ … M^(b−1) (the same numbers as stepping, to rounding) instead of b Python-level steps.
    A block is kept up to the period where the clamp acts; from there the release is stepped one period at
    a time until a period without the clamp. The fade's periods are stepped."""
    B, c_star, limit = clamp if clamp is not None else (np.zeros((M.shape[0], 3)), np.zeros(3), np.inf)
    out, dev = np.empty((steps, 3)), np.empty((steps, 2))
    k = 0
    if fade is not None:
        M0, K0, n = fade
        dM, dK = M - M0, K - K0
        while k < min(n, steps):
            s = k / n
            c = (K0 + s * dK) @ X
            out[k], dev[k] = c, X[0:2]
            u = c_star + c
            X = (M0 + s * dM) @ X
            if np.any(np.abs(u) > limit):
                X += B @ (np.clip(u, -limit, limit) - u)
            k += 1
    if k < steps:
        out[k:], dev[k:] = _blocked(M, K, X, steps - k, B, c_star, limit)
    return out, dev


def _blocked(
    M: np.ndarray, K: np.ndarray, X: np.ndarray, steps: int, B: np.ndarray, c_star: np.ndarray, limit: float
) -> tuple[np.ndarray, np.ndarray]:
    """propagate's constant map, by blocks of TRANSIENT_BLOCK periods where the clamp does not act."""
    b = min(TRANSIENT_BLOCK, steps)
    powers = np.empty((b + 1, *M.shape))
    powers[0] = np.eye(M.shape[0])
    for j in range(b):
        powers[j + 1] = M @ powers[j]
    out, dev = np.empty((steps, 3)), np.empty((steps, 2))
    k, stepping = 0, False
    while k < steps:
        if stepping:
            c = K @ X
            out[k], dev[k] = c, X[0:2]
            u = c_star + c
            X = M @ X
            if np.any(np.abs(u) > limit):
                X += B @ (np.clip(u, -limit, limit) - u)
            else:
                stepping = False
            k += 1
            continue
        n = min(b, steps - k)
        xs = powers[:n] @ X  # X_k … X_(k+n−1) if the clamp does not act
        cs = xs @ K.T
        hit = np.flatnonzero(np.any(np.abs(c_star + cs) > limit, axis=1))
        j = int(hit[0]) if hit.size else n
        out[k : k + j], dev[k : k + j] = cs[:j], xs[:j, 0:2]
        if j == n:
            X = powers[n] @ X
        else:
            X, stepping = xs[j], True
        k += j
    return out, dev


def handoff(
    model: ClosedLoopModel,
    theta0: np.ndarray,
    windup: GainSet,
    tracking: GainSet,
    col: int,
    offset: np.ndarray,
    steps: int,
    limit: float,
    fade_steps: int,
) -> np.ndarray:
    """Joint deviations θ_k − θ₀ (steps x 2) of the bundle's startup after the pretension, linearised: the
    held start (held_state), the windup set with C1's spring fading in, and from the first period
    whose error has crossed zero (e_k e_(k−1) ≤ 0 on an axis) the tracking set, its integral rescaled by
    k_i,windup / k_i,tracking (the bumpless switch), both axes at once (the bundle switches each axis at its
    own crossing)."""
    Mw, Kw = model.matrix(theta0, windup, col), model.command_rows(theta0, windup, col)
    Mt, Kt = model.matrix(theta0, tracking, col), model.command_rows(theta0, tracking, col)
    fades = []
    for M, K, g in ((Mw, Kw, windup), (Mt, Kt, tracking)):
        half = replace(g, kp=g.kp / 2, ki=g.ki / 2)
        fades.append(
            (2.0 * model.matrix(theta0, half, col) - M, 2.0 * model.command_rows(theta0, half, col) - K)
        )
    X = held_state(model, theta0, windup, col, offset, Mw.shape[0])
    B = np.zeros((Mw.shape[0], 3))
    B[: model.nx] = model.linear_plant(theta0, windup, col, Mismatch())[4]
    c_star = model.equilibrium_command(theta0, windup, col)
    dev = np.empty((steps, 2))
    M, K, (M0, K0) = Mw, Kw, fades[0]
    switched = False
    for k in range(steps):
        dev[k] = X[0:2]
        if not switched and k > 0 and np.any(dev[k] * dev[k - 1] <= 0.0):
            switched = True
            M, K, (M0, K0) = Mt, Kt, fades[1]
            if windup.ki > 0 and tracking.ki > 0:
                X[model.nx : model.nx + 2] *= windup.ki / tracking.ki
        if switched and k >= fade_steps:  # the rest is the tracking set's constant map
            dev[k:] = propagate(M, K, X, steps - k, (B, c_star, limit))[1]
            break
        s = min(k / fade_steps, 1.0) if fade_steps > 0 else 1.0
        c = (K0 + s * (K - K0)) @ X
        u = c_star + c
        X = (M0 + s * (M - M0)) @ X
        if np.any(np.abs(u) > limit):
            X += B @ (np.clip(u, -limit, limit) - u)
    return dev
