"""ctypes binding of the generated controller bundle's public C API (tsa_controller_*)."""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from derive.constants import FAULT_NAMES

from . import clib

# bit i of tsa_output.faults is FAULT_BITS[i] (rendered into tsa_config.h from the same tuple)
FAULT_BITS = FAULT_NAMES


def _structs(real):
    class Setpoint(ctypes.Structure):
        _fields_ = [("q", real * 2), ("qd", real * 2), ("qdd", real * 2)]

    class Measurement(ctypes.Structure):
        _fields_ = [
            ("theta", real * 2),
            ("theta_dot", real * 2),
            ("force", real * 3),
            ("motor_angle", real * 3),
        ]

    class Output(ctypes.Structure):
        _fields_ = [
            ("motor_command", real * 3),
            ("torque", real * 2),
            ("force_setpoint", real * 3),
            ("faults", ctypes.c_uint32),
            ("tracking", ctypes.c_uint8 * 2),
            ("contact", ctypes.c_uint8),
            ("external_torque", real * 2),
        ]

    return Setpoint, Measurement, Output


@dataclass
class StepResult:
    motor_command: np.ndarray
    torque: np.ndarray
    force_setpoint: np.ndarray
    faults: int
    tracking: tuple[int, int]
    contact: int = 0  # the observer's contact flag (0 without it)
    external_torque: np.ndarray | None = None  # its estimate of tau_ext, N m (the C bundle's only)


def detect_prefix(c_dir: Path) -> str:
    """The bundle's ``[control] prefix``, from its one ``PREFIX_controller.h``."""
    heads = sorted(Path(c_dir).glob("*_controller.h"))
    if len(heads) != 1:
        raise ValueError(
            f"{c_dir}: expected one *_controller.h of a generated bundle, found {[h.name for h in heads]}"
        )
    return heads[0].name.removesuffix("_controller.h")


def detect_precision(c_dir: Path) -> str:
    prefix = detect_prefix(c_dir)
    text = (Path(c_dir) / f"{prefix}_types.h").read_text()
    return "float" if f"typedef float {prefix}_real;" in text else "double"


class CController:
    """The compiled bundle's controller: ``init()``, then ``step(q, qd, qdd, theta, theta_dot, force,
    motor_angle)``."""

    def __init__(
        self, c_dir: Path, extra_sources: list[Path] = (), overrides: dict[str, float] | None = None
    ) -> None:
        """overrides: compile-time overrides, e.g. {"TSA_TRACKING_KP": 1000.0} (gains, tuning only) or
        {"TSA_FEEDFORWARD": True} (a bool: the feedforward switch)."""
        self.c_dir = Path(c_dir)
        self.prefix = p = detect_prefix(c_dir)
        self.precision = detect_precision(c_dir)
        self.real = ctypes.c_double if self.precision == "double" else ctypes.c_float
        macro = lambda k: p.upper() + k[3:] if k.startswith("TSA_") else k  # noqa: E731 (canonical -> bundle)
        flags = [
            f"-D{macro(k)}={int(v)}" if isinstance(v, bool) else f"-D{macro(k)}=(({p}_real){float(v)!r})"
            for k, v in sorted((overrides or {}).items())
        ]
        self.lib = ctypes.CDLL(
            str(
                clib.build_shared(
                    Path(c_dir), extra_sources, name="controller", flags_for={f"{p}_controller.c": flags}
                )
            )
        )
        self.Setpoint, self.Measurement, self.Output = _structs(self.real)
        self._size, self._init = self.symbol("controller_size"), self.symbol("controller_init")
        self._step = self.symbol("controller_step")
        self._size.restype = ctypes.c_size_t
        self._step.restype = ctypes.c_uint32
        self._mem = ctypes.create_string_buffer(self._size())
        self.init()

    def symbol(self, name: str):
        """The bundle's C function ``PREFIX_name``."""
        return getattr(self.lib, f"{self.prefix}_{name}")

    def init(self) -> None:
        self._init(self._mem)

    def set_f_min(self, f_min: float) -> int:
        """PREFIX_controller_set_f_min: 0, or -1 for a value outside [f_min_min, f_min_max]."""
        fn = self.symbol("controller_set_f_min")
        fn.restype, fn.argtypes = ctypes.c_int, [ctypes.c_void_p, self.real]
        return fn(self._mem, f_min)

    def pretensioned(self) -> bool:
        """PREFIX_controller_pretensioned: every string has reached its pretension target."""
        fn = self.symbol("controller_pretensioned")
        fn.restype, fn.argtypes = ctypes.c_int, [ctypes.c_void_p]
        return bool(fn(self._mem))

    def external_torque(self) -> np.ndarray:
        """PREFIX_controller_external_torque: the observer's estimate of tau_ext (N m; 0 without it)."""
        fn = self.symbol("controller_external_torque")
        out = (self.real * 2)()
        fn.restype, fn.argtypes = None, [ctypes.c_void_p, ctypes.c_void_p]
        fn(self._mem, out)
        return np.array(out[:], float)

    def clear_contact(self) -> None:
        """PREFIX_controller_clear_contact: unlatch the contact flag."""
        fn = self.symbol("controller_clear_contact")
        fn.restype, fn.argtypes = None, [ctypes.c_void_p]
        fn(self._mem)

    def set_torque_offset(self, offset) -> int:
        """PREFIX_controller_set_torque_offset: 0, or -1 for a non-finite offset."""
        fn = self.symbol("controller_set_torque_offset")
        fn.restype = ctypes.c_int
        return fn(self._mem, (self.real * 2)(*offset))

    def adapt_estimate(self) -> np.ndarray | None:
        """PREFIX_controller_adapt_estimate (pi_b, a bundle with the adaptation), else None."""
        try:
            fn = self.symbol("controller_adapt_estimate")
        except AttributeError:
            return None
        out = (self.real * 9)()
        fn(self._mem, out)
        return np.array(out[:])

    def f_min(self) -> float:
        """PREFIX_controller_f_min: the f_min in use now, N."""
        fn = self.symbol("controller_f_min")
        fn.restype, fn.argtypes = self.real, [ctypes.c_void_p]
        return float(fn(self._mem))

    def step(self, q, qd, qdd, theta, theta_dot, force, motor_angle) -> StepResult:
        sp = self.Setpoint((self.real * 2)(*q), (self.real * 2)(*qd), (self.real * 2)(*qdd))
        m = self.Measurement(
            (self.real * 2)(*theta),
            (self.real * 2)(*theta_dot),
            (self.real * 3)(*force),
            (self.real * 3)(*motor_angle),
        )
        out = self.Output()
        rc = self._step(self._mem, ctypes.byref(sp), ctypes.byref(m), ctypes.byref(out))
        assert rc == out.faults
        return StepResult(
            np.array(out.motor_command[:]),
            np.array(out.torque[:]),
            np.array(out.force_setpoint[:]),
            int(out.faults),
            (out.tracking[0], out.tracking[1]),
            int(out.contact),
            np.array(out.external_torque[:]),
        )


class CImuEstimator:
    """The bundle's joint-angle estimator (PREFIX_imu_estimator_*) of a compiled CController."""

    def __init__(self, controller: CController) -> None:
        c = controller
        self.real = c.real
        self._init, self._step = c.symbol("imu_estimator_init"), c.symbol("imu_estimator_step")
        size = c.symbol("imu_estimator_size")
        size.restype = ctypes.c_size_t
        self._mem = ctypes.create_string_buffer(size())
        self.init()

    def init(self) -> None:
        self._init(self._mem)

    def step(self, raw_theta) -> tuple[np.ndarray, np.ndarray]:
        raw = (self.real * 2)(*raw_theta)
        theta, theta_dot = (self.real * 2)(), (self.real * 2)()
        self._step(self._mem, raw, theta, theta_dot)
        return np.array(theta[:]), np.array(theta_dot[:])
