"""The joint-angle estimator of the bundle (Section V-D, Fig. 26: the prototype smoothed its
accelerometer angle by a Savitzky-Golay filter): causal, the least-squares polynomial of order
``[sensors] imu_order`` through the newest ``imu_window`` samples, evaluated at the newest one for the
angle and differentiated there for the rate. Its weights (``pos = window - 1``) come from SciPy."""

from __future__ import annotations

import numpy as np
import scipy.signal

from ..params import Params


def weights(window: int, order: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(angle weights, rate weights (1/s)), oldest sample first: theta = w0 . x, theta_dot = w1 . x."""
    w0 = scipy.signal.savgol_coeffs(window, order, deriv=0, pos=window - 1, use="dot")
    w1 = scipy.signal.savgol_coeffs(window, order, deriv=1, delta=dt, pos=window - 1, use="dot")
    return np.asarray(w0, float), np.asarray(w1, float)


def weights_of(p: Params) -> tuple[np.ndarray, np.ndarray]:
    return weights(p.sensors.imu_window, p.sensors.imu_order, p.control.dt)
