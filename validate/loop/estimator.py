"""The Python reference of the bundle's joint-angle estimator (tsa_imu_estimator_step), written from
its specification (bundle README, "Joint-angle estimator"): the same weights, a plain list as the window."""

from __future__ import annotations

import numpy as np

from derive.model.imu_estimator import weights_of
from derive.params import Params


class ReferenceImuEstimator:
    def __init__(self, p: Params) -> None:
        self.w_theta, self.w_rate = weights_of(p)
        self.window, self.rate = p.sensors.imu_window, p.control.rate
        self.init()

    def init(self) -> None:
        self.samples: list[np.ndarray] = []

    def step(self, raw_theta) -> tuple[np.ndarray, np.ndarray]:
        raw = np.asarray(raw_theta, float)
        last = self.samples[-1] if self.samples else None
        self.samples = (self.samples + [raw])[-self.window :]
        if len(self.samples) < self.window:
            return raw.copy(), np.zeros(2) if last is None else (raw - last) * self.rate
        x = np.stack(self.samples)  # oldest first
        return self.w_theta @ x, self.w_rate @ x
