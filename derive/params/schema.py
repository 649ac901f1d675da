"""Validation of a TOML document into :class:`~derive.params.types.Params`: the schema, its
checks, the defaults and the cross-key rules. Every failure is one :class:`ParamsError` line."""

from __future__ import annotations

import math
import re
from typing import Any

from .types import (Control, Drive, Envelope, Follower, Gains, Geometry, Limits, Motor, Observer, Params, ParamsError, Sensors,
                    StringParams)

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
    "observer": {"bandwidth_hz": (_POS, "Hz"), "threshold": (_POS, "N m"), "force_noise": (_NONNEG, "N"),
                 "rate_noise": (_NONNEG, "rad/s"), "comply_time": (_POS, "s")},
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
_TOP_LEVEL = {"name", "geometry", "follower", "string", "motor", "control", "limits", "drive", "sensors", "envelope",
              "observer"}
ENVELOPE_DEFAULTS = {"stiffness_scale": [0.8, 1.2]}
# imu_window, imu_order: measured best under 150 instructions (docs/firmware.md); angle_noise: the harness's noisy
# IMU (validate/experiments/scenarios.py IMU_NOISE, the paper's BNO080 as the harness models it)
SENSOR_DEFAULTS = {"imu_window": 5, "imu_order": 1, "angle_noise": 5e-4}
LIMIT_DEFAULTS = {"joint_angle": 0.7854, "motor_angle_min": 2.0 * math.pi, "slack_force": 0.5, "slack_time": 0.05,
                  "stuck_force": 1e-4, "stuck_change": 0.005, "f_min_rate": 1.0}
# Online f_min (tsa_controller_set_f_min): by default f_min may move within [F_MIN_LOW * f_min, F_MIN_HIGH * f_min],
# never below twice the slack threshold (a string at f_min must read clearly taut).
F_MIN_LOW, F_MIN_HIGH = 0.5, 1.5
CONTROL_DEFAULTS = {"feedforward": False, "gains": "manual", "kw": 0.0, "prefix": "tsa", "adapt": False,
                    "observer": False, "reject": False, "on_contact": "continue"}
CONTACT_REACTIONS = ("continue", "stop", "comply")
# The external-torque observer ([observer], optional): its bandwidth, and the sensor noise the contact threshold
# is derived from: the load cells' (N, std) and the joint rate's as the controller gets it (rad/s, std; 0: a rate
# sensor; the bundle's IMU estimator's is the angle noise times the norm of its rate weights); threshold (N m):
# a fixed threshold instead of the derived one; comply_time (s): on_contact = "comply" fades C1's position gains out
# (and, after clear_contact, back in) over it.
OBSERVER_DEFAULTS = {"bandwidth_hz": 10.0, "force_noise": 0.005, "rate_noise": 0.0, "threshold": None, "comply_time": 0.05}
_PREFIX = re.compile(r"[a-z][a-z0-9_]{0,15}")
_C_RESERVED = {"auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else", "enum",
               "extern", "float", "for", "goto", "if", "inline", "int", "long", "register", "restrict", "return",
               "short", "signed", "sizeof", "static", "struct", "switch", "typedef", "union", "unsigned", "void",
               "volatile", "while", "casadi"}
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
        raise ParamsError(key, raw if raw is not None else value,
                          f"a magnitude between {MIN_POSITIVE:g} and {MAX_MAGNITUDE:g} (or 0){unit_text}", source)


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
        ok = isinstance(value, list) and len(value) == 2 and all(_is_number(v) and math.isfinite(v) for v in value)
        if not ok or not value[0] <= value[1] or (kind == "range+" and value[0] <= 0):
            raise ParamsError(key, value, f"[min, max] with {'0 < ' if kind == 'range+' else ''}min <= max{unit_text}",
                              source)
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
            raise ParamsError(key, value, "a C identifier prefix: a lowercase letter, then up to 15 lowercase "
                              "letters, digits or '_', not a C keyword", source)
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
        ok = isinstance(value, list) and len(value) == 3 and all(
            isinstance(row, list) and len(row) == 3 and all(_is_number(v) for v in row) for row in value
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
            raise ParamsError(f"{path}.{key}", table[key], f"no such key (known: {', '.join(schema)})", source)
    values: dict[str, Any] = {}
    for key, (kind, unit) in schema.items():
        if key not in table:
            if defaults is not None and key in defaults:
                values[key] = defaults[key]
                continue
            raise ParamsError(f"{path}.{key}", None, f"a value (missing key){' in ' + unit if unit else ''}", source)
        values[key] = _check(f"{path}.{key}", table[key], kind, unit, source)
    return values


def _check_inertia(inertia: tuple, source: str) -> None:
    for i in range(3):
        for j in range(i + 1, 3):
            a, b = inertia[i][j], inertia[j][i]
            if abs(a - b) > 1e-12 * max(1.0, abs(a), abs(b)):
                raise ParamsError("follower.inertia", [list(r) for r in inertia], "a symmetric tensor", source)
    # Sylvester's criterion: all leading principal minors positive.
    m = inertia
    d1 = m[0][0]
    d2 = m[0][0] * m[1][1] - m[0][1] * m[1][0]
    d3 = (
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    )
    if not (d1 > 0 and d2 > 0 and d3 > 0):
        raise ParamsError("follower.inertia", [list(r) for r in inertia], "a positive-definite tensor", source)


def stroke_limit_ratio(count: int) -> float:
    """l_min / l_u from the helix-pitch condition q >= 2 n r_s (see derive.model.tsa.stroke_limit)."""
    return 1.0 / math.sqrt(1.0 + (math.pi / count) ** 2)


def rest_string_length(g: Geometry) -> float:
    """lambda_n(0) = sqrt((l1 + l2)^2) for all three strings (from eq. 3 at theta = 0)."""
    return g.l1 + g.l2


def parse(doc: dict, source: str = "", sha256: str = "") -> Params:
    """Validate a TOML document (already parsed) and build :class:`Params`."""
    for key in doc:
        if key not in _TOP_LEVEL:
            raise ParamsError(key, doc[key], f"no such key (known: {', '.join(sorted(_TOP_LEVEL))})", source)
    name = doc.get("name")
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "_-" for c in name):
        raise ParamsError("name", name, "a non-empty name of letters, digits, '_' or '-'", source)

    geometry = Geometry(**_read_section(doc, "geometry", source))
    fol = _read_section(doc, "follower", source)
    _check_inertia(fol["inertia"], source)
    follower = Follower(**fol)
    string = StringParams(**_read_section(doc, "string", source))
    motor = Motor(**_read_section(doc, "motor", source))
    raw_control = _section(doc, "control", source)
    auto = raw_control.get("gains") == "auto"
    if auto:
        given = [k for k in AUTO_GAIN_KEYS if k.split(".", 1)[1] in raw_control]
        if given:
            raise ParamsError("control.gains", "auto", f"no explicit gains beside it (remove {', '.join(given)})", source)
    ctl = _read_section(doc, "control", source, defaults={**CONTROL_DEFAULTS, **({"kps": None} if auto else {})})
    if auto:
        windup = tracking = None
        ctl["kw"] = None
    else:
        windup = Gains(**_read_section(doc, "control.windup", source))
        tracking = Gains(**_read_section(doc, "control.tracking", source))
    if ctl["kw"] and ctl["output"] != "current":
        raise ParamsError("control.kw", ctl["kw"], '0 unless control.output = "current" (a motor-rate term of current mode)', source)
    if ctl["deadband_h"] > ctl["deadband"]:
        raise ParamsError("control.deadband_h", ctl["deadband_h"], f"0 <= h <= control.deadband ({ctl['deadband']})", source)
    control = Control(windup=windup, tracking=tracking, **ctl)

    lu, rs, n = string.unwound_length, string.radius, string.count
    l_min = lu * stroke_limit_ratio(n)
    max_angle_default = math.sqrt(lu * lu - l_min * l_min) / rs
    slack_default = (_section(doc, "limits", source, optional=True) or {}).get("slack_force", LIMIT_DEFAULTS["slack_force"])
    f_min_min_default = string.f_min
    if _is_number(slack_default):
        f_min_min_default = min(string.f_min, max(F_MIN_LOW * string.f_min, 2.0 * float(slack_default)))
    lim = _read_section(doc, "limits", source, defaults={**LIMIT_DEFAULTS, "motor_angle_max": max_angle_default,
                                                          "f_min_min": f_min_min_default,
                                                          "f_min_max": F_MIN_HIGH * string.f_min})
    if lim["motor_angle_max"] > max_angle_default * (1 + 1e-12):
        raise ParamsError(
            "limits.motor_angle_max", lim["motor_angle_max"],
            f"at most the stroke-limit angle {max_angle_default:.6g} rad", source,
        )
    if lim["motor_angle_min"] >= lim["motor_angle_max"]:
        raise ParamsError("limits.motor_angle_min", lim["motor_angle_min"], "less than limits.motor_angle_max", source)
    if lim["f_min_min"] > string.f_min:
        raise ParamsError("limits.f_min_min", lim["f_min_min"], f"at most string.f_min = {string.f_min:g} N", source)
    if lim["f_min_max"] < string.f_min:
        raise ParamsError("limits.f_min_max", lim["f_min_max"], f"at least string.f_min = {string.f_min:g} N", source)
    if lim["f_min_min"] < string.f_min and lim["f_min_min"] <= lim["slack_force"]:
        raise ParamsError("limits.f_min_min", lim["f_min_min"],
                          f"more than limits.slack_force = {lim['slack_force']:g} N (a string at f_min must read taut)", source)
    periods = math.ceil(lim["slack_time"] * control.rate - 1e-9)
    if periods > 65535:   # the controller counts periods in 16 bits
        raise ParamsError("limits.slack_time", lim["slack_time"],
                          f"at most 65535 control periods ({65535 / control.rate:g} s at {control.rate:g} Hz)", source)
    limits = Limits(**lim)
    drive = Drive(**_read_section(doc, "drive", source, defaults=DRIVE_DEFAULTS))
    sensors = Sensors(**_read_section(doc, "sensors", source, defaults=SENSOR_DEFAULTS))
    if sensors.imu_order >= sensors.imu_window - 1:
        raise ParamsError("sensors.imu_order", sensors.imu_order,
                          f"less than sensors.imu_window - 1 = {sensors.imu_window - 1} (a smoothing fit)", source)

    envelope = None
    if "envelope" in doc:
        env = _read_section(doc, "envelope", source, defaults={"stiffness_scale": (0.8, 1.2)})
        envelope = Envelope(**env)
        if not env["mass"][0] <= follower.mass <= env["mass"][1]:
            raise ParamsError("envelope.mass", list(env["mass"]),
                              f"a range that contains follower.mass = {follower.mass:g} kg", source)
        if not env["com_z"][0] <= follower.com[2] <= env["com_z"][1]:
            raise ParamsError("envelope.com_z", list(env["com_z"]),
                              f"a range that contains follower.com[2] = {follower.com[2]:g} m", source)

    # The strings must hold f_min at theta = 0 with a length inside the stroke [l_min, l_u].
    working = rest_string_length(geometry) - string.f_min / string.stiffness
    if l_min <= working <= lu and rest_string_length(geometry) - limits.f_min_max / string.stiffness < l_min:
        raise ParamsError("limits.f_min_max", limits.f_min_max,
                          f"a tension that keeps the strings inside the stroke at theta = 0: at most "
                          f"K_L (lambda(0) - l_min) = {string.stiffness * (rest_string_length(geometry) - l_min):.6g} N", source)
    if not (l_min <= working <= lu):
        raise ParamsError(
            "string.unwound_length", lu,
            f"a length that spans the triad at theta = 0: lambda(0) - f_min/K_L = {working:.6g} m "
            f"must lie in [l_min, l_u] = [{l_min:.6g}, {lu:.6g}] m", source,
        )
    obs = _read_section(doc, "observer", source, defaults=OBSERVER_DEFAULTS)
    observer = Observer(**obs)
    if observer.bandwidth_hz >= control.rate / 4:
        raise ParamsError("observer.bandwidth_hz", observer.bandwidth_hz,
                          f"below a quarter of control.rate ({control.rate / 4:g} Hz): the observer's Euler step", source)
    if control.reject and not control.observer:
        raise ParamsError("control.reject", True, "control.observer = true beside it (it adds the observer's estimate)",
                          source)
    if control.on_contact != "continue" and not control.observer:
        raise ParamsError("control.on_contact", control.on_contact,
                          '"continue" unless control.observer = true (the contact flag is the observer\'s)', source)
    return Params(name, geometry, follower, string, motor, control, limits, drive, source, sha256, doc, sensors=sensors,
                  envelope=envelope, observer=observer)

