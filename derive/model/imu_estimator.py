"""The joint-angle estimator of the bundle (Section V-D, Fig. 26: the prototype smoothed its
accelerometer angle by a Savitzky-Golay filter): causal, the least-squares polynomial of order
``[sensors] imu_order`` through the newest ``imu_window`` samples, evaluated at the newest one for the
angle and differentiated there for the rate (Savitzky-Golay weights at ``pos = window - 1``; the tests
check them against scipy.signal.savgol_coeffs, whose import costs every `derive` process a second)."""

from __future__ import annotations

import numpy as np

from ..params import Params


def weights(window: int, order: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(angle weights, rate weights (1/s)), oldest sample first: theta = w0 . x, theta_dot = w1 . x.

    The samples at s_j = j - (window - 1) periods (j = 0 the oldest, s = 0 the newest); the least-squares
    polynomial c = (V^T V)^-1 V^T x with V_jk = s_j^k, k <= order; its value at s = 0 is c_0 and its
    derivative c_1 / dt, so w0 and w1 are the first two rows of (V^T V)^-1 V^T, computed in rationals
    (each weight correctly rounded, the same bits on every machine)."""
    import sympy

    V = sympy.Matrix(window, order + 1, lambda j, k: sympy.Integer(j - (window - 1)) ** k)
    rows = (V.T * V).inv() * V.T
    w0 = np.array([float(v) for v in rows.row(0)])
    w1 = np.array([float(v) for v in rows.row(1)]) / dt if order >= 1 else np.zeros(window)
    return w0, w1


def weights_of(p: Params) -> tuple[np.ndarray, np.ndarray]:
    return weights(p.sensors.imu_window, p.sensors.imu_order, p.control.dt)
