"""The large-signal release of the linearised loop (criterion 4, criteria.Evaluator.transient_ok and
release_ok): the joint let go off its setpoint from rest, the one-period map X⁺ = M X of closed_loop.py
stepped with, in current mode, the drive's current clamp in the loop (transient); and the bundle's startup
itself (handoff, the synthesis' last tier with a soft start): held where the pretension left it, the windup
set with C1's spring k_p e + k_i ∫e scaled by s_k = k / n over the soft start's n periods, the tracking set
from the error's first zero crossing on.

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

TRANSIENT_BLOCK = 50  # periods of a release propagated by one stacked product at most (propagate)
FIRST_BLOCK = 4  # periods of a clamp pattern's first block


def transient(
    model: ClosedLoopModel,
    theta0: np.ndarray,
    gains: GainSet,
    col: int,
    offset: np.ndarray,
    steps: int,
    limit: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(commands c_k, steps x 3; joint deviations θ_k − θ₀, steps x 2) of the linearised loop released
    from rest at θ₀ + offset with q = θ₀ (the joint displaced, strings at their rest lengths). With
    ``limit`` the plant receives each command clamped to ±limit (the current clamp of a current-mode drive:
    c* + δc saturated, c* the equilibrium's command); the commands returned are the controller's, before
    the clamp."""
    M = model.matrix(theta0, gains, col)
    K = model.command_rows(theta0, gains, col)
    X = np.zeros(M.shape[0])
    X[0:2] = offset
    if gains.ki > 0:
        X[model.nx + 2 : model.nx + 4] = -offset  # e₋₁ = q − θ
    if limit is None:
        return propagate(M, K, X, steps, None)
    return propagate(M, K, X, steps, _clamp(model, theta0, gains, col, limit))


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
    held start (held_state), the windup set with C1's spring fading in over fade_steps periods, and from the
    first period whose error has crossed zero (e_k e_(k−1) ≤ 0 on an axis) the tracking set, its integral
    rescaled by k_i,windup / k_i,tracking (the bumpless switch), both axes at once (the bundle switches each
    axis at its own crossing); the current clamp at ±limit throughout."""
    sets = [_sprung(model, theta0, g, col) for g in (windup, tracking)]
    M, K, M0, K0 = sets[0]
    X = held_state(model, theta0, windup, col, offset, M.shape[0])
    clamp = _clamp(model, theta0, windup, col, limit)
    dev = np.empty((steps, 2))
    switched = False
    for k in range(steps):
        dev[k] = X[0:2]
        if not switched and k > 0 and np.any(dev[k] * dev[k - 1] <= 0.0):
            switched = True
            M, K, M0, K0 = sets[1]
            if windup.ki > 0 and tracking.ki > 0:
                X[model.nx : model.nx + 2] *= windup.ki / tracking.ki
        if switched and k >= fade_steps:  # the rest is the tracking set's constant map
            dev[k:] = propagate(M, K, X, steps - k, clamp)[1]
            break
        s = min(k / fade_steps, 1.0) if fade_steps > 0 else 1.0
        X = _clamped_step(M0 + s * (M - M0), K0 + s * (K - K0), X, *clamp)
    return dev


def _sprung(
    model: ClosedLoopModel, theta0: np.ndarray, gains: GainSet, col: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(M, K, M₀, K₀): the map and command rows of ``gains`` and of the same set with k_p = k_i = 0, the
    latter extrapolated from k_p, k_i halved (the module docstring: affine; the same states act)."""
    M, K = model.matrix(theta0, gains, col), model.command_rows(theta0, gains, col)
    half = replace(gains, kp=gains.kp / 2, ki=gains.ki / 2)
    return M, K, 2.0 * model.matrix(theta0, half, col) - M, 2.0 * model.command_rows(theta0, half, col) - K


def _clamp(
    model: ClosedLoopModel, theta0: np.ndarray, gains: GainSet, col: int, limit: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """(B, c*, limit) of propagate: B_d on the plant's rows, c* the equilibrium's command."""
    Bd = model.linear_plant(theta0, gains, col, Mismatch())[4]
    B = np.zeros((model.matrix(theta0, gains, col).shape[0], 3))
    B[: model.nx] = Bd
    return B, model.equilibrium_command(theta0, gains, col), limit


def _clamped_step(
    M: np.ndarray, K: np.ndarray, X: np.ndarray, B: np.ndarray, c_star: np.ndarray, limit: float
) -> np.ndarray:
    """X⁺ = M X + B (sat(c* + K X) − c* − K X): one period of the hand-off's fade, whose map changes every
    period (propagate steps the constant maps in blocks)."""
    u = c_star + K @ X
    return M @ X + B @ (np.clip(u, -limit, limit) - u)


def propagate(
    M: np.ndarray, K: np.ndarray, X: np.ndarray, steps: int, clamp: tuple | None
) -> tuple[np.ndarray, np.ndarray]:
    """(c_k = K X_k, X_k[0:2]) for k < steps of X_{k+1} = M X_k, or with ``clamp`` = (B, c*, limit)
    X_{k+1} = M X_k + B (sat(c* + c_k) − c* − c_k), sat the clamp to ±limit.

    While the clamp's pattern (which commands it holds at +limit, at −limit, or not at all) stays the same,
    the map is affine: with S the clamped rows, X⁺ = (M − B_S K_S) X + B_S (±limit − c*_S), and with no row
    clamped it is M itself. So a block of periods is one stacked product with that map's powers and offsets
    (_AffineMap; the same numbers as stepping, to rounding) instead of Python-level steps, kept up to the
    first period whose pattern differs; the next block starts there with its own. A pattern's blocks start
    at FIRST_BLOCK periods and double up to TRANSIENT_BLOCK while they run to their end (a chattering clamp
    changes its pattern every few periods: its powers are not computed further than they are used)."""
    B, c_star, limit = clamp if clamp is not None else (np.zeros((M.shape[0], 3)), np.zeros(3), np.inf)
    maps: dict[tuple[int, ...], _AffineMap] = {}
    out, dev = np.empty((steps, 3)), np.empty((steps, 2))
    k = 0
    while k < steps:
        pattern = tuple(_pattern(c_star + K @ X, limit).tolist())
        if pattern not in maps:
            maps[pattern] = _AffineMap(M, K, B, c_star, limit, pattern)
        m = maps[pattern]
        n = min(m.block, steps - k)
        powers, offsets = m.upto(n)
        xs = powers[:n] @ X + offsets[:n]  # X_k … X_(k+n−1) while the pattern holds
        cs = xs @ K.T
        differs = np.flatnonzero(np.any(_pattern(c_star + cs, limit) != pattern, axis=1))
        # at least the first period: its pattern is the map's (a rounding of K X against X Kᵀ aside)
        j = max(int(differs[0]), 1) if differs.size else n
        out[k : k + j], dev[k : k + j] = cs[:j], xs[:j, 0:2]
        if j < n:
            X = xs[j]
        else:
            X = powers[n] @ X + offsets[n]
            m.block = min(2 * m.block, TRANSIENT_BLOCK)
        k += j
    return out, dev


def _pattern(u: np.ndarray, limit: float) -> np.ndarray:
    """+1 where a command is above +limit, −1 below −limit, 0 inside (the clamp's pattern, on the last
    axis)."""
    return (u > limit).astype(np.int8) - (u < -limit).astype(np.int8)


class _AffineMap:
    """X⁺ = A X + d under a fixed clamp pattern: A = M − B_S K_S, d = B_S (s_S limit − c*_S), S the clamped
    rows and s their signs; X_j = A^j X_0 + Q_j with Q_0 = 0, Q_(j+1) = A Q_j + d, the powers and offsets
    computed as far as a block needs them (upto)."""

    def __init__(
        self,
        M: np.ndarray,
        K: np.ndarray,
        B: np.ndarray,
        c_star: np.ndarray,
        limit: float,
        pattern: tuple[int, ...],
    ) -> None:
        S = [i for i, s in enumerate(pattern) if s != 0]
        self.A, self.d = M, np.zeros(M.shape[0])
        if S:
            self.A = M - B[:, S] @ K[S]
            self.d = B[:, S] @ (np.array([pattern[i] for i in S]) * limit - c_star[S])
        self.powers = np.empty((TRANSIENT_BLOCK + 1, *M.shape))
        self.offsets = np.empty((TRANSIENT_BLOCK + 1, M.shape[0]))
        self.powers[0], self.offsets[0] = np.eye(M.shape[0]), 0.0
        self.filled, self.block = 0, FIRST_BLOCK

    def upto(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(A⁰ … A^n, Q_0 … Q_n)."""
        for j in range(self.filled, n):
            self.powers[j + 1] = self.A @ self.powers[j]
            self.offsets[j + 1] = self.A @ self.offsets[j] + self.d
        self.filled = max(self.filled, n)
        return self.powers[: n + 1], self.offsets[: n + 1]
