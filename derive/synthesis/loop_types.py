"""What the closed-loop model is evaluated for: a gain set, a plant against the controller's model (a
mismatch or an [envelope] corner) as the generated plant's parameter vector, the failure to rest, and what
the search returns (AutoGains)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..params import Gains

if TYPE_CHECKING:
    from ..params import Params


class NoEquilibrium(ValueError):
    """The plant cannot rest at a grid point with the loop closed: its tensions need a string length
    outside the stroke window (or Newton found no rest state inside it)."""


@dataclass(frozen=True)
class GainSet:
    """One set of loop gains: C4's k_ps ((rad/s)/N or A/N) and k_ω (A per rad/s, current mode),
    C1's k_p (1/s²), k_i (1/s³), k_d (1/s)."""

    kps: float
    kp: float
    ki: float
    kd: float
    kw: float = 0.0

    def vector(self) -> np.ndarray:
        return np.array([self.kps, self.kp, self.ki, self.kd, self.kw])


@dataclass(frozen=True)
class Mismatch:
    """The plant against the controller's model: K_L and payload (mass and inertia) factors, or an
    [envelope] corner: the follower's mass (kg; its inertia scaled with it) and com_z (m)."""

    stiffness: float = 1.0
    payload: float = 1.0
    mass: float | None = None
    com_z: float | None = None
    adapted: bool = False  # C2's model is this plant's follower (control.adapt: the estimate converged to it)
    drive: float = (
        1.0  # the drive's equivalent gain under command noise (criteria.drive_noise_gain; 1: unsaturated)
    )


def plant_vector(nominal: np.ndarray, mis: Mismatch) -> np.ndarray:
    """PLANT_PARAMETERS (derive.functions.plant) of the plant ``mis`` from the file's ``nominal`` vector: K_L
    scaled; the follower's mass and inertia scaled by the payload factor (D, C, G scale with them), or, at an
    [envelope] corner, its mass set with the inertia scaled alike (a payload of the same shape) and com_z set.
    """
    v = np.array(nominal, float)
    v[0] *= mis.stiffness
    scale = mis.payload if mis.mass is None else mis.mass / v[3]
    v[3] *= scale
    v[7:13] *= scale
    if mis.com_z is not None:
        v[6] = mis.com_z
    return v


def plant_base_parameters(p: Params, mis: Mismatch) -> np.ndarray:
    """pi_b (derive.model.regressor) of the follower of the plant ``mis``: the file's follower with its mass
    and inertia scaled by the payload factor, or at an [envelope] corner its mass (inertia scaled alike) and
    com_z set."""
    from ..model.regressor import payload_base_parameters

    mass = p.follower.mass * mis.payload if mis.mass is None else mis.mass
    return payload_base_parameters(p, mass, mis.com_z)


@dataclass(frozen=True)
class AutoGains:
    """The search's result (tuning.synthesize): the gains, the robust spectral radius they reach and how they
    were found."""

    kps: float
    kw: float
    windup: Gains
    tracking: Gains
    omega: float
    robust_radius: float
    searched: int
    limit: str = ""
    trials: tuple = field(default=(), repr=False)
    windup_ratio: float = 0.5
    motor_damping: float = 0.7  # ζ_m of k_ω (current mode)
    c1_damping: float = 1.0  # ζ of C1's pole pair (1: the triple pole)
    noise_margin: float = 1.0  # the tier of criterion 3 that admitted the gains (x the noise bound)
    drive_noise_gain: float = 1.0  # N of that tier's check (criteria.drive_noise_gain; 1 in the first tier)
