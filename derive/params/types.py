"""The typed parameter set (SI units) and its error: what every stage downstream receives. Its tables and
their keys are declared in :mod:`derive.params.sections`."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from .sections import (
    FAULT_CHECK_ONLY,
    Control,
    Drive,
    Envelope,
    Follower,
    Geometry,
    Limits,
    Motor,
    Observer,
    Sensors,
    StringParams,
)


class ParamsError(ValueError):
    """A parameter file is invalid; ``str(err)`` is the one-line user message."""

    def __init__(self, key: str, value: Any, expected: str, source: str = "") -> None:
        self.key, self.value, self.expected = key, value, expected
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{key} = {_show(value)}: expected {expected}")


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _scaled(row: tuple[float, float, float], scale: float) -> tuple[float, float, float]:
    return scale * row[0], scale * row[1], scale * row[2]


@dataclass(frozen=True)
class Params:
    """One parameter file, validated. ``sha256`` is the hash of the file's bytes."""

    name: str
    geometry: Geometry
    follower: Follower
    string: StringParams
    motor: Motor
    control: Control
    limits: Limits
    drive: Drive = Drive()
    source: str = ""
    sha256: str = ""
    raw: dict = field(default_factory=dict, repr=False, compare=False)
    sensors: Sensors = Sensors()
    envelope: Envelope | None = None
    observer: Observer = Observer()

    def content_key(self) -> str:
        """Every field (each number exactly, as repr writes it) but the file's name, where it was read from
        and the [limits] keys of FAULT_CHECK_ONLY: what the model's functions and the certificate are a
        function of, for their caches' keys (a renamed copy or a variant with other fault thresholds finds
        them)."""
        limits = replace(self.limits, **{k: 0.0 for k in FAULT_CHECK_ONLY})
        return repr(replace(self, name="", source="", sha256="", limits=limits))

    def controller_view(self) -> Params:
        """The follower the controller's model assumes (C2, C3, the feedforward, the observer, the
        adaptation's prior). Without an [envelope] it is the file's; with one it is the envelope's design
        point (mass Envelope.design_mass with the file's inertia scaled by it, a payload of the same shape,
        and com_z Envelope.design_com_z), so that no declared payload is far from the model: for a 60-330 g
        envelope the pivot inertia the model assumes is within 6x of every corner's, against 28x from the bare
        follower, and C1's PID (whose (s + omega)^3 placement needs the plant's inertia within 9x of the
        model's) holds them all. The plant, the joint's model functions and the file's own follower are
        unchanged."""
        env = self.envelope
        if env is None:
            return self
        f = self.follower
        scale = env.design_mass / f.mass
        follower = replace(
            f,
            mass=env.design_mass,
            com=(f.com[0], f.com[1], env.design_com_z),
            inertia=tuple(_scaled(row, scale) for row in f.inertia),
        )
        return replace(self, follower=follower)
