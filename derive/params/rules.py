"""The rules of a parameter file beyond one key's kind, and the assembly of :class:`Params`: the inertia
tensor symmetric positive definite (Sylvester's criterion), the stroke limit l_min / l_u of eq. 2 (the
helix-pitch condition), the strings' rest length lambda_n(0) of eq. 3, and the cross-key rules (gains,
deadband, limits, stroke, observer). Every failure is one :class:`ParamsError` line; the per-key checks,
defaults and the schema itself are in :mod:`derive.params.schema`."""

from __future__ import annotations

import math
from typing import Any

from .schema import (
    _TOP_LEVEL,
    AUTO_GAIN_KEYS,
    LIMIT_DEFAULTS,
    _is_number,
    _read_section,
    _section,
)
from .sections import (
    F_MIN_HIGH,
    F_MIN_LOW,
    TABLES,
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
from .types import Params, ParamsError


def _check_inertia(inertia: tuple, source: str) -> None:
    for i in range(3):
        for j in range(i + 1, 3):
            a, b = inertia[i][j], inertia[j][i]
            if abs(a - b) > 1e-12 * max(1.0, abs(a), abs(b)):
                raise ParamsError(
                    "follower.inertia", [list(r) for r in inertia], "a symmetric tensor", source
                )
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
        raise ParamsError(
            "follower.inertia", [list(r) for r in inertia], "a positive-definite tensor", source
        )


def stroke_limit_ratio(count: int) -> float:
    """l_min / l_u from the helix-pitch condition q >= 2 n r_s (see derive.model.tsa.stroke_limit)."""
    return 1.0 / math.sqrt(1.0 + (math.pi / count) ** 2)


def rest_string_length(g: Geometry) -> float:
    """lambda_n(0) = sqrt((l1 + l2)^2) for all three strings (from eq. 3 at theta = 0)."""
    return g.l1 + g.l2


def _table(doc: dict, path: str, source: str) -> Any:
    """Table ``path`` of ``doc`` as its declared dataclass (derive/params/sections.py TABLES)."""
    return TABLES[path](**_read_section(doc, path, source))


def parse(doc: dict, source: str = "", sha256: str = "") -> Params:
    """Validate a TOML document (already parsed) and build :class:`Params`."""
    for key in doc:
        if key not in _TOP_LEVEL:
            raise ParamsError(key, doc[key], f"no such key (known: {', '.join(sorted(_TOP_LEVEL))})", source)
    name = doc.get("name")
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "_-" for c in name):
        raise ParamsError("name", name, "a non-empty name of letters, digits, '_' or '-'", source)

    geometry: Geometry = _table(doc, "geometry", source)
    follower: Follower = _table(doc, "follower", source)
    _check_inertia(follower.inertia, source)
    string: StringParams = _table(doc, "string", source)
    motor: Motor = _table(doc, "motor", source)
    raw_control = _section(doc, "control", source)
    auto = raw_control.get("gains") == "auto"
    if auto:
        given = [k for k in AUTO_GAIN_KEYS if k.split(".", 1)[1] in raw_control]
        if given:
            raise ParamsError(
                "control.gains", "auto", f"no explicit gains beside it (remove {', '.join(given)})", source
            )
    ctl = _read_section(doc, "control", source, computed={"kps": None} if auto else None)
    if auto:
        windup = tracking = None
        ctl["kw"] = None
    else:
        windup = _table(doc, "control.windup", source)
        tracking = _table(doc, "control.tracking", source)
    if ctl["kw"] and ctl["output"] != "current":
        raise ParamsError(
            "control.kw",
            ctl["kw"],
            '0 unless control.output = "current" (a motor-rate term of current mode)',
            source,
        )
    if ctl["deadband_h"] > ctl["deadband"]:
        raise ParamsError(
            "control.deadband_h", ctl["deadband_h"], f"0 <= h <= control.deadband ({ctl['deadband']})", source
        )
    control: Control = TABLES["control"](windup=windup, tracking=tracking, **ctl)

    lu, rs, n = string.unwound_length, string.radius, string.count
    l_min = lu * stroke_limit_ratio(n)
    max_angle_default = math.sqrt(lu * lu - l_min * l_min) / rs
    slack_default = (_section(doc, "limits", source, optional=True) or {}).get(
        "slack_force", LIMIT_DEFAULTS["slack_force"]
    )
    f_min_min_default = string.f_min
    if _is_number(slack_default):
        f_min_min_default = min(string.f_min, max(F_MIN_LOW * string.f_min, 2.0 * float(slack_default)))
    lim = _read_section(
        doc,
        "limits",
        source,
        computed={
            "motor_angle_max": max_angle_default,
            "f_min_min": f_min_min_default,
            "f_min_max": F_MIN_HIGH * string.f_min,
        },
    )
    if lim["motor_angle_max"] > max_angle_default * (1 + 1e-12):
        raise ParamsError(
            "limits.motor_angle_max",
            lim["motor_angle_max"],
            f"at most the stroke-limit angle {max_angle_default:.6g} rad",
            source,
        )
    if lim["motor_angle_min"] >= lim["motor_angle_max"]:
        raise ParamsError(
            "limits.motor_angle_min", lim["motor_angle_min"], "less than limits.motor_angle_max", source
        )
    if lim["f_min_min"] > string.f_min:
        raise ParamsError(
            "limits.f_min_min", lim["f_min_min"], f"at most string.f_min = {string.f_min:g} N", source
        )
    if lim["f_min_max"] < string.f_min:
        raise ParamsError(
            "limits.f_min_max", lim["f_min_max"], f"at least string.f_min = {string.f_min:g} N", source
        )
    if lim["f_min_min"] < string.f_min and lim["f_min_min"] <= lim["slack_force"]:
        raise ParamsError(
            "limits.f_min_min",
            lim["f_min_min"],
            f"more than limits.slack_force = {lim['slack_force']:g} N (a string at f_min must read taut)",
            source,
        )
    periods = math.ceil(lim["slack_time"] * control.rate - 1e-9)
    if periods > 65535:  # the controller counts periods in 16 bits
        raise ParamsError(
            "limits.slack_time",
            lim["slack_time"],
            f"at most 65535 control periods ({65535 / control.rate:g} s at {control.rate:g} Hz)",
            source,
        )
    limits: Limits = TABLES["limits"](**lim)
    drive: Drive = _table(doc, "drive", source)
    sensors: Sensors = _table(doc, "sensors", source)
    if sensors.imu_order >= sensors.imu_window - 1:
        raise ParamsError(
            "sensors.imu_order",
            sensors.imu_order,
            f"less than sensors.imu_window - 1 = {sensors.imu_window - 1} (a smoothing fit)",
            source,
        )

    envelope: Envelope | None = None
    if "envelope" in doc:
        envelope = env = _table(doc, "envelope", source)
        if not env.mass[0] <= follower.mass <= env.mass[1]:
            raise ParamsError(
                "envelope.mass",
                list(env.mass),
                f"a range that contains follower.mass = {follower.mass:g} kg",
                source,
            )
        if not env.com_z[0] <= follower.com[2] <= env.com_z[1]:
            raise ParamsError(
                "envelope.com_z",
                list(env.com_z),
                f"a range that contains follower.com[2] = {follower.com[2]:g} m",
                source,
            )

    # The strings must hold f_min at theta = 0 with a length inside the stroke [l_min, l_u].
    working = rest_string_length(geometry) - string.f_min / string.stiffness
    if l_min <= working <= lu and rest_string_length(geometry) - limits.f_min_max / string.stiffness < l_min:
        raise ParamsError(
            "limits.f_min_max",
            limits.f_min_max,
            f"a tension that keeps the strings inside the stroke at theta = 0: at most "
            f"K_L (lambda(0) - l_min) = {string.stiffness * (rest_string_length(geometry) - l_min):.6g} N",
            source,
        )
    if not (l_min <= working <= lu):
        raise ParamsError(
            "string.unwound_length",
            lu,
            f"a length that spans the triad at theta = 0: lambda(0) - f_min/K_L = {working:.6g} m "
            f"must lie in [l_min, l_u] = [{l_min:.6g}, {lu:.6g}] m",
            source,
        )
    observer: Observer = _table(doc, "observer", source)
    if observer.bandwidth_hz >= control.rate / 4:
        raise ParamsError(
            "observer.bandwidth_hz",
            observer.bandwidth_hz,
            f"below a quarter of control.rate ({control.rate / 4:g} Hz): the observer's Euler step",
            source,
        )
    if control.reject and not control.observer:
        raise ParamsError(
            "control.reject",
            True,
            "control.observer = true beside it (it adds the observer's estimate)",
            source,
        )
    if control.on_contact != "continue" and not control.observer:
        raise ParamsError(
            "control.on_contact",
            control.on_contact,
            '"continue" unless control.observer = true (the contact flag is the observer\'s)',
            source,
        )
    return Params(
        name,
        geometry,
        follower,
        string,
        motor,
        control,
        limits,
        drive,
        source,
        sha256,
        doc,
        sensors=sensors,
        envelope=envelope,
        observer=observer,
    )
