"""The schema of a parameter file: section -> key -> (kind, unit), the check of one value against its
kind (finite, in range, of the right shape), the defaults of the optional keys and tables, and the reading
of one table against it. Every failure is one :class:`ParamsError` line. The rules across keys and the
assembly of :class:`~derive.params.types.Params` are in :mod:`derive.params.rules`."""

from __future__ import annotations

import math
import re
from typing import Any

from .types import ParamsError

# ---------------------------------------------------------------------------
# Schema: section -> key -> (kind, expectation). Kinds are checked by _check.
# ---------------------------------------------------------------------------
_POS = "positive"
_NONNEG = "nonnegative"
_ANY = "finite"

_SCHEMA: dict[str, dict[str, tuple[str, str]]] = {
    "geometry": {"l1": (_POS, "m"), "l2": (_NONNEG, "m"), "r": (_POS, "m")},
    "follower": {
        "mass": (_POS, "kg"),
        "com": ("vec3", "m"),
        "inertia": ("mat3", "kg m^2"),
        "gravity": ("vec3", "m/s^2"),
    },
    "string": {
        "unwound_length": (_POS, "m"),
        "radius": (_POS, "m"),
        "count": ("int>=2", ""),
        "stiffness": (_POS, "N/m"),
        "f_min": (_POS, "N"),
    },
    "motor": {
        "inertia": (_POS, "kg m^2"),
        "coulomb_friction": (_NONNEG, "N m"),
        "torque_constant": (_POS, "N m/A"),
        "max_velocity": (_POS, "rad/s"),
        "max_acceleration": (_POS, "rad/s^2"),
        "max_current": (_POS, "A"),
        "stall_torque": (_POS, "N m"),
    },
    "control": {
        "rate": (_POS, "Hz"),
        "output": ("output", ""),
        "kps": (_POS, "(rad/s)/N or A/N"),
        "deadband": (_NONNEG, "rad/s"),
        "deadband_h": (_NONNEG, "rad/s"),
        "feedforward": ("bool", ""),
        "adapt": ("bool", ""),
        "gains": ("gains", ""),
        "prefix": ("prefix", ""),
        "kw": (_NONNEG, "A/(rad/s)"),
        "observer": ("bool", ""),
        "reject": ("bool", ""),
        "on_contact": ("contact", ""),
    },
    "control.windup": {"kp": (_NONNEG, "1/s^2"), "ki": (_NONNEG, "1/s^3"), "kd": (_NONNEG, "1/s")},
    "control.tracking": {"kp": (_NONNEG, "1/s^2"), "ki": (_NONNEG, "1/s^3"), "kd": (_NONNEG, "1/s")},
    "drive": {"velocity_bandwidth_hz": (_POS, "Hz"), "integral_corner_hz": (_NONNEG, "Hz")},
    "sensors": {"imu_window": ("window", ""), "imu_order": ("order", ""), "angle_noise": (_NONNEG, "rad")},
    "envelope": {"mass": ("range+", "kg"), "com_z": ("range", "m"), "stiffness_scale": ("range+", "")},
    "observer": {
        "bandwidth_hz": (_POS, "Hz"),
        "threshold": (_POS, "N m"),
        "force_noise": (_NONNEG, "N"),
        "rate_noise": (_NONNEG, "rad/s"),
        "comply_time": (_POS, "s"),
    },
    "limits": {
        "joint_angle": (_POS, "rad"),
        "motor_angle_min": (_NONNEG, "rad"),
        "motor_angle_max": (_POS, "rad"),
        "slack_force": (_NONNEG, "N"),
        "slack_time": (_POS, "s"),
        "stuck_force": (_POS, "N"),
        "stuck_change": (_POS, "N"),
        "f_min_min": (_POS, "N"),
        "f_min_max": (_POS, "N"),
        "f_min_rate": (_POS, "N/s"),
    },
}
_OPTIONAL_SECTIONS = {"limits", "drive", "sensors", "envelope", "observer"}
_TOP_LEVEL = {
    "name",
    "geometry",
    "follower",
    "string",
    "motor",
    "control",
    "limits",
    "drive",
    "sensors",
    "envelope",
    "observer",
}
ENVELOPE_DEFAULTS = {"stiffness_scale": [0.8, 1.2]}
# imu_window, imu_order: measured best under 150 instructions (docs/firmware.md); angle_noise: the
# harness's noisy IMU (validate/experiments/scenarios.py IMU_NOISE, the paper's BNO080 as the harness
# models it)
SENSOR_DEFAULTS = {"imu_window": 5, "imu_order": 1, "angle_noise": 5e-4}
LIMIT_DEFAULTS = {
    "joint_angle": 0.7854,
    "motor_angle_min": 2.0 * math.pi,
    "slack_force": 0.5,
    "slack_time": 0.05,
    "stuck_force": 1e-4,
    "stuck_change": 0.005,
    "f_min_rate": 1.0,
}
# Online f_min (tsa_controller_set_f_min): by default f_min may move within
# [F_MIN_LOW * f_min, F_MIN_HIGH * f_min], never below twice the slack threshold (a string at f_min must
# read clearly taut).
F_MIN_LOW, F_MIN_HIGH = 0.5, 1.5
CONTROL_DEFAULTS = {
    "feedforward": False,
    "gains": "manual",
    "kw": 0.0,
    "prefix": "tsa",
    "adapt": False,
    "observer": False,
    "reject": False,
    "on_contact": "continue",
}
CONTACT_REACTIONS = ("continue", "stop", "comply")
# The external-torque observer ([observer], optional): its bandwidth, and the sensor noise the contact
# threshold is derived from: the load cells' (N, std) and the joint rate's as the controller gets it
# (rad/s, std; 0: a rate sensor; the bundle's IMU estimator's is the angle noise times the norm of its
# rate weights); threshold (N m): a fixed threshold instead of the derived one; comply_time (s):
# on_contact = "comply" fades C1's position gains out (and, after clear_contact, back in) over it.
OBSERVER_DEFAULTS = {
    "bandwidth_hz": 10.0,
    "force_noise": 0.005,
    "rate_noise": 0.0,
    "threshold": None,
    "comply_time": 0.05,
}
_PREFIX = re.compile(r"[a-z][a-z0-9_]{0,15}")
_C_RESERVED = {
    "auto",
    "break",
    "case",
    "char",
    "const",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "float",
    "for",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "struct",
    "switch",
    "typedef",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
    "casadi",
}
GAIN_MODES = ("manual", "auto")
AUTO_GAIN_KEYS = ("control.kps", "control.kw", "control.windup", "control.tracking")
DRIVE_DEFAULTS = {"velocity_bandwidth_hz": 100.0, "integral_corner_hz": 10.0}
OUTPUT_MODES = ("velocity", "current")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


# No quantity of this device comes near these; beyond them the model's arithmetic overflows.
MAX_MAGNITUDE = 1e9
MIN_POSITIVE = 1e-12


def _check_magnitude(key: str, value: Any, unit_text: str, source: str, raw: Any = None) -> None:
    if abs(value) > MAX_MAGNITUDE or (value != 0 and abs(value) < MIN_POSITIVE):
        raise ParamsError(
            key,
            raw if raw is not None else value,
            f"a magnitude between {MIN_POSITIVE:g} and {MAX_MAGNITUDE:g} (or 0){unit_text}",
            source,
        )


def _check(key: str, value: Any, kind: str, unit: str, source: str) -> Any:
    unit_text = f" in {unit}" if unit else ""
    if kind in (_POS, _NONNEG, _ANY):
        if not _is_number(value):
            raise ParamsError(key, value, f"a number{unit_text}", source)
        if not math.isfinite(value):
            raise ParamsError(key, value, f"a finite number{unit_text}", source)
        _check_magnitude(key, value, unit_text, source)
        if kind == _POS and value <= 0:
            raise ParamsError(key, value, f"a positive number{unit_text}", source)
        if kind == _NONNEG and value < 0:
            raise ParamsError(key, value, f"a non-negative number{unit_text}", source)
        return float(value)
    if kind == "int>=2":
        if not isinstance(value, int) or isinstance(value, bool) or not 2 <= value <= 64:
            raise ParamsError(key, value, "an integer number of strings from 2 to 64", source)
        return value
    if kind in ("window", "order"):
        lo, hi = (3, 255) if kind == "window" else (1, 5)
        if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
            raise ParamsError(key, value, f"an integer from {lo} to {hi}", source)
        return value
    if kind in ("range", "range+"):
        ok = (
            isinstance(value, list)
            and len(value) == 2
            and all(_is_number(v) and math.isfinite(v) for v in value)
        )
        if not ok or not value[0] <= value[1] or (kind == "range+" and value[0] <= 0):
            raise ParamsError(
                key,
                value,
                f"[min, max] with {'0 < ' if kind == 'range+' else ''}min <= max{unit_text}",
                source,
            )
        for v in value:
            _check_magnitude(key, v, unit_text, source, value)
        return (float(value[0]), float(value[1]))
    if kind == "bool":
        if not isinstance(value, bool):
            raise ParamsError(key, value, "true or false", source)
        return value
    if kind == "gains":
        if value not in GAIN_MODES:
            raise ParamsError(key, value, 'one of "manual", "auto"', source)
        return value
    if kind == "prefix":
        if not isinstance(value, str) or not _PREFIX.fullmatch(value) or value in _C_RESERVED:
            raise ParamsError(
                key,
                value,
                "a C identifier prefix: a lowercase letter, then up to 15 lowercase "
                "letters, digits or '_', not a C keyword",
                source,
            )
        return value
    if kind == "contact":
        if value not in CONTACT_REACTIONS:
            raise ParamsError(key, value, f"one of {', '.join(repr(r) for r in CONTACT_REACTIONS)}", source)
        return value
    if kind == "output":
        if value not in OUTPUT_MODES:
            raise ParamsError(key, value, 'one of "velocity", "current"', source)
        return value
    if kind == "vec3":
        if not isinstance(value, list) or len(value) != 3 or not all(_is_number(v) for v in value):
            raise ParamsError(key, value, f"a list of 3 numbers{unit_text}", source)
        if not all(math.isfinite(v) for v in value):
            raise ParamsError(key, value, f"3 finite numbers{unit_text}", source)
        for v in value:
            _check_magnitude(key, v, unit_text, source, value)
        return tuple(float(v) for v in value)
    if kind == "mat3":
        ok = (
            isinstance(value, list)
            and len(value) == 3
            and all(
                isinstance(row, list) and len(row) == 3 and all(_is_number(v) for v in row) for row in value
            )
        )
        if not ok:
            raise ParamsError(key, value, f"a 3x3 list of lists of numbers{unit_text}", source)
        if not all(math.isfinite(v) for row in value for v in row):
            raise ParamsError(key, value, f"a 3x3 matrix of finite numbers{unit_text}", source)
        for row in value:
            for v in row:
                _check_magnitude(key, v, unit_text, source, value)
        return tuple(tuple(float(v) for v in row) for row in value)
    raise AssertionError(kind)


def _section(doc: dict, path: str, source: str, optional: bool = False) -> dict:
    node: Any = doc
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            if optional:
                return {}
            raise ParamsError(path, None, f"a [{path}] table", source)
        node = node[part]
    if not isinstance(node, dict):
        raise ParamsError(path, node, f"a [{path}] table", source)
    return node


def _read_section(doc: dict, path: str, source: str, defaults: dict | None = None) -> dict[str, Any]:
    table = _section(doc, path, source, optional=path in _OPTIONAL_SECTIONS)
    schema = _SCHEMA[path]
    subtables = {p.split(".", 1)[1] for p in _SCHEMA if p.startswith(path + ".")}
    for key in table:
        if key not in schema and key not in subtables:
            raise ParamsError(
                f"{path}.{key}", table[key], f"no such key (known: {', '.join(schema)})", source
            )
    values: dict[str, Any] = {}
    for key, (kind, unit) in schema.items():
        if key not in table:
            if defaults is not None and key in defaults:
                values[key] = defaults[key]
                continue
            raise ParamsError(
                f"{path}.{key}", None, f"a value (missing key){' in ' + unit if unit else ''}", source
            )
        values[key] = _check(f"{path}.{key}", table[key], kind, unit, source)
    return values
