"""The follower's inertial regressor: tau = Y_b(theta, theta_dot, theta_ddot) pi_b, the model's own inverse
dynamics (eq. 5, derive/model/dynamics.py) written in the parameters it is linear in.

The follower turns about the fixed pivot, so its dynamics are linear in pi = (m, h, J_O): the mass m, the
first moments h = m c (c = (0, 0, l_2) + rho, the centre of mass, follower frame at the pivot) and the six
entries of the inertia about the pivot J_O = I_c + m (|c|^2 E - c c^T). Substituting rho = h / m - (0, 0, l_2)
and I_c = J_O - m (|c|^2 E - c c^T) into the model's tau = D u + C theta_dot + G (derived about the centre of
mass) gives tau in (h, J_O, m); its m-terms cancel (the parallel-axis theorem: m J_v^T J_v is the m (|c|^2 E -
c c^T) part of the inertia's), so Y_b = d tau / d pi_b, reduced exactly (sin^2 = 1 - cos^2), holds for any m.
m does not enter (a fixed pivot). The base parameters, the identifiable combinations, were found by a QR
decomposition with column pivoting of Y stacked at random states (``base_parameter_rank``): rank 9 under any
non-zero gravity, and no combination of columns is needed, so pi_b = (h_1, h_2, h_3, J_xx, J_yy, J_zz, J_xy,
J_xz, J_yz): the first moments and the pivot inertia, each a physical quantity on its own. With zero gravity h
drops out (rank 6).

What the model's tau holds beyond Y_b pi_b (``known_torque``: a joint term with a parameter of its own, a
declared damping say; 0 for eq. 5) is the torque the adaptation and the identification subtract from the
measured one. Cross-check (tests/test_identify.py): Y_b equals the Euler-Lagrange derivation of the pivot
Lagrangian 1/2 w_b^T J_O w_b + g^T R h, a second method, symbolically.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from . import symbols as S

if TYPE_CHECKING:
    from ..params import Params

h = sp.Matrix(sp.symbols("h_1 h_2 h_3", real=True))
J_xx, J_yy, J_zz, J_xy, J_xz, J_yz = sp.symbols("J_xx J_yy J_zz J_xy J_xz J_yz", real=True)
BASE_SYMBOLS = (*h, J_xx, J_yy, J_zz, J_xy, J_xz, J_yz)
BASE_NAMES = ("h_1", "h_2", "h_3", "J_xx", "J_yy", "J_zz", "J_xy", "J_xz", "J_yz")
BASE_UNITS = ("kg m",) * 3 + ("kg m^2",) * 6


def pivot_inertia_matrix() -> sp.Matrix:
    return sp.Matrix([[J_xx, J_xy, J_xz], [J_xy, J_yy, J_yz], [J_xz, J_yz, J_zz]])


@lru_cache(maxsize=1)
def _in_base_parameters() -> tuple[sp.Matrix, sp.Matrix]:
    """The model's inverse dynamics with rho and I_c written in (h, J_O, m), and Y_b = d tau / d pi_b."""
    from .assemble import build
    from .kinematics import reduce_trig_squares

    c = h / S.m
    centre = pivot_inertia_matrix() - S.m * ((c.T * c)[0, 0] * sp.eye(3) - c * c.T)
    sub = {S.rho[i]: c[i] - (S.l2 if i == 2 else 0) for i in range(3)}
    sub.update({S.inertia[i, j]: centre[i, j] for i in range(3) for j in range(i, 3)})
    tau = build().inverse_dynamics.xreplace(sub)
    # each column is free of m (the parallel-axis theorem), so m = 1 in it is exact
    Y = sp.Matrix(
        2,
        len(BASE_SYMBOLS),
        lambda i, k: reduce_trig_squares(sp.diff(tau[i], BASE_SYMBOLS[k]).xreplace({S.m: 1}), list(S.theta)),
    )
    return tau, Y


@lru_cache(maxsize=1)
def regressor() -> sp.Matrix:
    """Y_b (2x9): tau = Y_b(theta, theta_dot, u = theta_ddot) pi_b + known_torque(); gravity symbolic."""
    return _in_base_parameters()[1]


@lru_cache(maxsize=1)
def known_torque() -> sp.Matrix:
    """tau - Y_b pi_b (2x1, N m): the model's joint torque that is not the follower's inertia, a term with
    a parameter of its own (0 for eq. 5). Raises where it still holds a base parameter or the mass: a term
    not linear in pi_b, which the adaptation and the identification cannot take."""
    from .kinematics import reduce_trig_squares

    tau, Y = _in_base_parameters()
    rest = (tau - Y * sp.Matrix(BASE_SYMBOLS)).applyfunc(lambda e: reduce_trig_squares(e, list(S.theta)))
    left = rest.free_symbols & {*BASE_SYMBOLS, S.m}
    if left:
        raise ValueError(
            f"the joint's inverse dynamics is not linear in the base parameters: tau - Y_b pi_b still holds "
            f"{sorted(map(str, left))} (derive/model/README.md)"
        )
    return rest


def adapt_signals() -> tuple[int, ...]:
    """The entries of Y_b (2 x 9, column-major: i + 2 k) that are not 0 in the derivation: the only ones the
    adaptation's low-pass has to follow (an entry that is 0 stays 0 in it, from its start at 0)."""
    Y = regressor()
    return tuple(i + 2 * k for k in range(Y.cols) for i in range(Y.rows) if Y[i, k] != 0)


def base_parameters(mass: float, com_follower: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """pi_b of a follower: mass (kg), centre of mass in the follower frame at the pivot (m), inertia about
    the centre of mass in follower axes (kg m^2)."""
    c = np.asarray(com_follower, float)
    J = np.asarray(inertia_com, float) + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([*(mass * c), J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]])


def base_parameters_of(p: Params) -> np.ndarray:
    """pi_b of a parameter file's follower (c = (0, 0, l_2) + rho)."""
    f = p.follower
    return base_parameters(f.mass, np.array([0.0, 0.0, p.geometry.l2]) + np.array(f.com), np.array(f.inertia))


def payload_base_parameters(p: Params, mass: float, com_z: float | None = None) -> np.ndarray:
    """pi_b of the parameter file's follower carrying another total mass (kg; its inertia scaled alike, a
    payload of the same shape) and, when given, another centre-of-mass height com_z (m, rho_z): an [envelope]
    corner."""
    f = p.follower
    scale = mass / f.mass
    rho_z = f.com[2] if com_z is None else com_z
    return base_parameters(
        mass, np.array([f.com[0], f.com[1], p.geometry.l2 + rho_z]), scale * np.array(f.inertia)
    )


def prior_scale(p: Params) -> tuple[float, float]:
    """The adaptation's prior standard deviations (sigma_h kg m, sigma_J kg m^2), from the joint: the largest
    payload it is declared to carry (the follower's mass, or [envelope]'s largest) placed at the follower's
    reach L, the farthest of its anchor points (sqrt(l_2^2 + r^2) from the pivot) and its centres of mass (the
    file's, and [envelope]'s com_z): sigma_h = m L, sigma_J = m L^2 plus the largest principal inertia about
    the pivot of the file's follower and of [envelope]'s corners. So a joint's prior scales with its own
    payload: constants sized for one joint let the estimate of a joint ten times lighter wander across every
    payload it could hold (docs/identification.md)."""
    f, g, env = p.follower, p.geometry, p.envelope
    mass = max(env.mass) if env is not None else f.mass
    heights = [f.com[2], *(env.com_z if env is not None else ())]
    reach = max(math.hypot(g.l2, g.r), *(math.hypot(f.com[0], f.com[1], g.l2 + z) for z in heights))
    pis = [base_parameters_of(p)]
    if env is not None:
        pis += [payload_base_parameters(p, m, c) for m in env.mass for c in env.com_z]
    inertia = max(float(np.max(np.linalg.eigvalsh(_pivot_inertia(pi)))) for pi in pis)
    return mass * reach, mass * reach**2 + inertia


def _pivot_inertia(pi_b: np.ndarray) -> np.ndarray:
    J = pi_b[3:]
    return np.array([[J[0], J[3], J[4]], [J[3], J[1], J[5]], [J[4], J[5], J[2]]])


def prior_sigma(p: Params) -> np.ndarray:
    """The adaptation's prior standard deviation of each component of pi_b (prior_scale)."""
    sigma_h, sigma_j = prior_scale(p)
    return np.array([sigma_h] * 3 + [sigma_j] * 6)


def envelope_bounds(p: Params, sigma: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The adaptation's projection box with an [envelope] (None without): per component of pi_b, the least and
    the largest over the envelope's corners (mass x com_z) and its design point, widened by margin x sigma
    (the prior standard deviations), so that the estimate C2 uses is always a payload the user declared."""
    env = p.envelope
    if env is None:
        return None
    pis = np.array(
        [payload_base_parameters(p, m, c) for m in env.mass for c in env.com_z]
        + [payload_base_parameters(p, env.design_mass, env.design_com_z)]
    )
    return pis.min(axis=0) - margin * sigma, pis.max(axis=0) + margin * sigma


def used_bounds(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """Where the adaptation's used estimate can be (a no-op clamp, a bound on its state for make prove): it
    starts at the file's pi_b and moves towards targets in the projection box (the file's pi_b +- ADAPT_RANGE
    sigma, or the [envelope]'s), inertias at least ADAPT_J_MIN; the hull, widened by sigma. The bundle clamps
    there with an [envelope]; without one it computes the hull from its run-time tuning (a firmware build's
    own ADAPT_SIGMA_* move it), within this one at the defaults."""
    from .. import constants as K

    pi_file = base_parameters_of(p.controller_view()).astype(float)
    sigma = prior_sigma(p)
    box = envelope_bounds(p, sigma, K.ADAPT_ENVELOPE_MARGIN)
    if box is None:
        box = (pi_file - K.ADAPT_RANGE * sigma, pi_file + K.ADAPT_RANGE * sigma)
    lo, hi = np.minimum(box[0], pi_file), np.maximum(box[1], pi_file)
    hi[3:6] = np.maximum(hi[3:6], K.ADAPT_J_MIN)
    return lo - sigma, hi + sigma


def follower_from_base(pi_b: np.ndarray, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """(centre of mass in the follower frame, inertia about it) that reproduce pi_b with ``mass``."""
    pi_b = np.asarray(pi_b, float)
    c = pi_b[:3] / mass
    return c, _pivot_inertia(pi_b) - mass * (c @ c * np.eye(3) - np.outer(c, c))


def base_parameter_rank(gravity: Sequence[float], samples: int = 60, seed: int = 0) -> tuple[int, list[str]]:
    """Rank of Y stacked at random states for a gravity vector (QR with column pivoting), and the
    parameters in pivot order: how the base set was found and when it shrinks."""
    import scipy.linalg

    f = sp.lambdify([*S.theta, *S.theta_dot, *S.u, *S.gravity], regressor(), "numpy")
    rng = np.random.default_rng(seed)
    W = np.vstack([np.array(f(*rng.uniform(-1, 1, 6), *gravity), float) for _ in range(samples)])
    _, r, piv = scipy.linalg.qr(W, pivoting=True)
    d = np.abs(np.diag(r))
    return int(np.sum(d > 1e-10 * d[0])), [BASE_NAMES[k] for k in piv]
