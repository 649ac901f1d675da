"""The model variables of the two FMUs (FMI 2.0 ScalarVariables, modelDescription.xml and the wrappers
of templates/fmu/): each a row of name, causality, variability, initial, start, unit, the C expression
the wrapper reads or writes it through, and its value reference (numbered per type) and index (1-based,
in row order).

The controller's: the setpoint (q, q̇, q̈) and the measurements as inputs, C4's motor command, C2's torque,
C3's tension setpoint, the fault bits and the windup flags as outputs, the bundle's constants as calculated
parameters. The plant's: the motor commands as inputs, joint angle, rate, string tensions and motor angles as
outputs, the drive's bandwidths and the initial state as parameters. Units are FMI unit names with their SI
base-unit exponents (UNITS); the bundle's unit strings map onto them through UNIT_OF.
"""

from __future__ import annotations

from typing import Any

from ..codegen.naming import Naming
from ..constants import FAULT_NAMES
from ..params import Params
from .bundle import constants

# FMI unit name -> BaseUnit exponents (SI).
UNITS = {
    "rad": 'rad="1"',
    "rad/s": 'rad="1" s="-1"',
    "rad/s2": 'rad="1" s="-2"',
    "N": 'kg="1" m="1" s="-2"',
    "N.m": 'kg="1" m="2" s="-2"',
    "A": 'A="1"',
    "m": 'm="1"',
    "kg": 'kg="1"',
    "kg.m2": 'kg="1" m="2"',
    "m/s2": 'm="1" s="-2"',
    "N/m": 'kg="1" s="-2"',
    "N.m/A": 'kg="1" m="2" s="-2" A="-1"',
    "Hz": 's="-1"',
    "s": 's="1"',
    "1/s": 's="-1"',
    "1/s2": 's="-2"',
    "1/s3": 's="-3"',
    "rad/(s.N)": 'rad="1" kg="-1" m="-1" s="1"',
    "A/N": 'A="1" kg="-1" m="-1" s="2"',
    "1": "",
}
UNIT_OF = {
    "m": "m",
    "kg": "kg",
    "kg m^2": "kg.m2",
    "m/s^2": "m/s2",
    "N/m": "N/m",
    "N": "N",
    "N m": "N.m",
    "N m/A": "N.m/A",
    "rad/s": "rad/s",
    "rad/s^2": "rad/s2",
    "A": "A",
    "Hz": "Hz",
    "s": "s",
    "1/s^2": "1/s2",
    "1/s^3": "1/s3",
    "1/s": "1/s",
    "rad": "rad",
    "(rad/s)/N": "rad/(s.N)",
    "A/N": "A/N",
}


def unit_definitions(rows: list[dict]) -> list[dict]:
    """The UnitDefinitions of modelDescription.xml: every unit the variables ``rows`` use, sorted by name,
    with its BaseUnit exponents."""
    return [{"name": u, "base": UNITS[u]} for u in sorted({r["unit"] for r in rows if r["unit"]})]


def variable(
    name: str,
    causality: str,
    c_expr: str,
    unit: str,
    doc: str,
    *,
    type_: str = "Real",
    variability: str | None = None,
    initial: str | None = None,
    start: object = None,
) -> dict:
    """One FMU variable's row: its C expression and unit; an input is continuous and anything else discrete
    unless ``variability`` says otherwise."""
    return {
        "name": name,
        "causality": causality,
        "c_expr": c_expr,
        "unit": unit,
        "doc": doc,
        "type": type_,
        "variability": variability or ("continuous" if causality == "input" else "discrete"),
        "initial": initial,
        "start": start,
    }


def controller_variables(p: Params) -> tuple[list[dict], list[dict], list[dict]]:
    """(all variables in index order, the Real ones, the Integer ones) with their C expressions."""
    cmd_unit = "rad/s" if p.control.output == "velocity" else "A"
    rows: list[dict] = []

    def add(name: str, causality: str, c_expr: str, unit: str, doc: str, **kw: Any) -> None:
        rows.append(variable(name, causality, c_expr, unit, doc, **kw))

    for field, n, unit, doc in (
        ("q", 2, "rad", "setpoint angle"),
        ("qd", 2, "rad/s", "setpoint rate"),
        ("qdd", 2, "rad/s2", "setpoint acceleration"),
    ):
        for i in range(n):
            add(
                f"{field}[{i + 1}]",
                "input",
                f"s->sp.{field}[{i}]",
                unit,
                f"{doc}, axis {i + 1} (roll, pitch)",
                start=0.0,
            )
    for field, n, unit, doc in (
        ("theta", 2, "rad", "measured joint angle"),
        ("theta_dot", 2, "rad/s", "measured joint rate"),
        ("force", 3, "N", "load cell tension (top, left, right)"),
        ("motor_angle", 3, "rad", "motor encoder angle (top, left, right)"),
    ):
        for i in range(n):
            add(f"{field}[{i + 1}]", "input", f"s->m.{field}[{i}]", unit, f"{doc}, {i + 1}", start=0.0)
    for field, n, unit, doc in (
        ("motor_command", 3, cmd_unit, "motor command (top, left, right)"),
        ("torque", 2, "N.m", "C2 joint torque"),
        ("force_setpoint", 3, "N", "C3 tension setpoint"),
    ):
        for i in range(n):
            add(
                f"{field}[{i + 1}]",
                "output",
                f"s->out.{field}[{i}]",
                unit,
                f"{doc}, {i + 1}",
                initial="exact",
                start=0.0,
            )
    add(
        "faults",
        "output",
        "s->out.faults",
        "",
        "latched fault bits (0 = healthy): "
        + ", ".join(f"{1 << i} {name}" for i, name in enumerate(FAULT_NAMES)),
        type_="Integer",
        initial="exact",
        start=0,
    )
    for i in range(2):
        add(
            f"tracking[{i + 1}]",
            "output",
            f"s->out.tracking[{i}]",
            "",
            f"axis {i + 1}: 0 windup, 1 tracking",
            type_="Integer",
            initial="exact",
            start=0,
        )
    naming = Naming(p.control.prefix)
    for c in constants(p):
        add(
            c["name"].removeprefix("TSA_").lower(),
            "calculatedParameter",
            naming.macro(c["name"]),
            UNIT_OF.get(c["unit"], ""),
            f"{c['doc']} ({c['unit']})",
            variability="fixed",
            initial="calculated",
        )
    reals = [r for r in rows if r["type"] == "Real"]
    ints = [r for r in rows if r["type"] == "Integer"]
    for i, r in enumerate(reals):
        r["vr"] = i
    for i, r in enumerate(ints):
        r["vr"] = i
    for i, r in enumerate(rows):
        r["index"] = i + 1
    return rows, reals, ints


def plant_variables(p: Params, theta_s0: list[float]) -> tuple[list[dict], list[dict]]:
    """(all variables in index order, the Real ones: all of them) of the plant FMU, ``theta_s0`` the motor
    angles its initial-state parameters start at."""
    cmd_unit = "rad/s" if p.control.output == "velocity" else "A"
    rows: list[dict] = []

    def add(name: str, causality: str, c_expr: str, unit: str, doc: str, **kw: Any) -> None:
        rows.append(variable(name, causality, c_expr, unit, doc, **kw))

    for i in range(3):
        add(
            f"motor_command[{i + 1}]",
            "input",
            f"s->command[{i}]",
            cmd_unit,
            f"motor command {i + 1} (top, left, right)",
            variability="continuous",
            start=0.0,
        )
    for field, c, n, unit, doc in (
        ("theta", "x.theta", 2, "rad", "joint angle (roll, pitch)"),
        ("theta_dot", "x.theta_dot", 2, "rad/s", "joint rate"),
        ("force", "x.force", 3, "N", "string tension (top, left, right)"),
        ("motor_angle", "x.theta_s", 3, "rad", "motor angle"),
    ):
        for i in range(n):
            add(
                f"{field}[{i + 1}]",
                "output",
                f"s->{c}[{i}]",
                unit,
                f"{doc}, {i + 1}",
                variability="continuous",
                initial="calculated",
            )
    pars = [
        (
            "velocity_bandwidth",
            "Hz",
            "the motor controller's velocity-loop bandwidth ([drive])",
            p.drive.velocity_bandwidth_hz,
        ),
        ("integral_corner", "Hz", "its PI integral corner ([drive])", p.drive.integral_corner_hz),
        *[(f"theta0[{i + 1}]", "rad", "initial joint angle", 0.0) for i in range(2)],
        *[(f"theta_dot0[{i + 1}]", "rad/s", "initial joint rate", 0.0) for i in range(2)],
        *[
            (f"theta_s0[{i + 1}]", "rad", "initial motor angle (default: strings at f_min)", theta_s0[i])
            for i in range(3)
        ],
    ]
    for k, (name, unit, doc, start) in enumerate(pars):
        add(
            name,
            "parameter",
            f"s->par[{k}]",
            unit,
            doc,
            variability="fixed",
            initial="exact",
            start=repr(float(start)),
        )
    for i, r in enumerate(rows):
        r["vr"] = i
        r["index"] = i + 1
    return rows, rows
