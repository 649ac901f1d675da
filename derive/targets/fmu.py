"""FMI 2.0 co-simulation export of the generated controller (``python -m derive fmu``).

The FMU wraps the very bundle C: modelDescription.xml and the wrapper are rendered
from templates/fmu/, compiled against the FMI 2.0 headers that FMPy distributes, and
zipped deterministically (sorted entries, fixed timestamps).
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import uuid
import zipfile
from pathlib import Path

import numpy as np

from .. import __version__
from ..codegen.c_literals import c_literal
from ..constants import FAULT_NAMES
from ..codegen.config import CodegenConfig
from ..codegen.jinja_env import environment
from ..codegen.naming import Naming
from ..codegen.stamp import comment_style, stamp
from ..codegen.toolchain import FMU as FMU_FLAGS
from ..functions import build_functions
from ..generate import generate
from ..model.plant_numbers import choose_substeps, drive_gains, fastest_mode, motor_stop_angle, wound_motor_angles
from ..params import Params
from .bundle import constants
from .plant import HOST_BASENAME
from .registry import target

# FMI unit name -> BaseUnit exponents (SI).
UNITS = {
    "rad": 'rad="1"', "rad/s": 'rad="1" s="-1"', "rad/s2": 'rad="1" s="-2"', "N": 'kg="1" m="1" s="-2"',
    "N.m": 'kg="1" m="2" s="-2"', "A": 'A="1"', "m": 'm="1"', "kg": 'kg="1"', "kg.m2": 'kg="1" m="2"',
    "m/s2": 'm="1" s="-2"', "N/m": 'kg="1" s="-2"', "N.m/A": 'kg="1" m="2" s="-2" A="-1"', "Hz": 's="-1"',
    "s": 's="1"', "1/s": 's="-1"', "1/s2": 's="-2"', "1/s3": 's="-3"', "rad/(s.N)": 'rad="1" kg="-1" m="-1" s="1"',
    "A/N": 'A="1" kg="-1" m="-1" s="2"', "1": "",
}
UNIT_OF = {"m": "m", "kg": "kg", "kg m^2": "kg.m2", "m/s^2": "m/s2", "N/m": "N/m", "N": "N", "N m": "N.m",
           "N m/A": "N.m/A", "rad/s": "rad/s", "rad/s^2": "rad/s2", "A": "A", "Hz": "Hz", "s": "s", "1/s^2": "1/s2",
           "1/s^3": "1/s3", "1/s": "1/s", "rad": "rad", "(rad/s)/N": "rad/(s.N)", "A/N": "A/N"}


def guid(p: Params) -> str:
    """Derived from the parameter file's hash: the same file always gives the same GUID."""
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "tsa-triad:" + p.sha256)) + "}"


def fmi_headers() -> Path:
    import fmpy
    return Path(fmpy.__file__).resolve().parent / "c-code"


def controller_variables(p: Params) -> tuple[list[dict], list[dict], list[dict]]:
    """(all variables in index order, the Real ones, the Integer ones) with their C expressions."""
    cmd_unit = "rad/s" if p.control.output == "velocity" else "A"
    rows: list[dict] = []

    def add(name: str, causality: str, c_expr: str, unit: str, doc: str, type_: str = "Real",
            variability: str | None = None, initial: str | None = None, start: object = None) -> None:
        rows.append({"name": name, "causality": causality, "c_expr": c_expr, "unit": unit, "doc": doc, "type": type_,
                     "variability": variability or ("continuous" if causality == "input" else "discrete"),
                     "initial": initial, "start": start})

    for field, n, unit, doc in (("q", 2, "rad", "setpoint angle"), ("qd", 2, "rad/s", "setpoint rate"),
                                ("qdd", 2, "rad/s2", "setpoint acceleration")):
        for i in range(n):
            add(f"{field}[{i + 1}]", "input", f"s->sp.{field}[{i}]", unit, f"{doc}, axis {i + 1} (roll, pitch)", start=0.0)
    for field, n, unit, doc in (("theta", 2, "rad", "measured joint angle"), ("theta_dot", 2, "rad/s", "measured joint rate"),
                                ("force", 3, "N", "load cell tension (top, left, right)"),
                                ("motor_angle", 3, "rad", "motor encoder angle (top, left, right)")):
        for i in range(n):
            add(f"{field}[{i + 1}]", "input", f"s->m.{field}[{i}]", unit, f"{doc}, {i + 1}", start=0.0)
    for field, n, unit, doc in (("motor_command", 3, cmd_unit, "motor command (top, left, right)"),
                                ("torque", 2, "N.m", "C2 joint torque"), ("force_setpoint", 3, "N", "C3 tension setpoint")):
        for i in range(n):
            add(f"{field}[{i + 1}]", "output", f"s->out.{field}[{i}]", unit, f"{doc}, {i + 1}", initial="exact", start=0.0)
    add("faults", "output", "s->out.faults", "", "latched fault bits (0 = healthy): "
        + ", ".join(f"{1 << i} {name}" for i, name in enumerate(FAULT_NAMES)), "Integer", initial="exact", start=0)
    for i in range(2):
        add(f"tracking[{i + 1}]", "output", f"s->out.tracking[{i}]", "", f"axis {i + 1}: 0 windup, 1 tracking", "Integer",
            initial="exact", start=0)
    naming = Naming(p.control.prefix)
    for c in constants(p):
        add(c["name"].removeprefix("TSA_").lower(), "calculatedParameter", naming.macro(c["name"]), UNIT_OF.get(c["unit"], ""),
            f"{c['doc']} ({c['unit']})", variability="fixed", initial="calculated")
    reals = [r for r in rows if r["type"] == "Real"]
    ints = [r for r in rows if r["type"] == "Integer"]
    for i, r in enumerate(reals):
        r["vr"] = i
    for i, r in enumerate(ints):
        r["vr"] = i
    for i, r in enumerate(rows):
        r["index"] = i + 1
    return rows, reals, ints


def _zip(target: Path, root: Path) -> None:
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(p for p in root.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(str(f.relative_to(root)), date_time=(1980, 1, 1, 0, 0, 0))
            info.external_attr = 0o644 << 16
            z.writestr(info, f.read_bytes(), zipfile.ZIP_DEFLATED)


def _package(fmu: Path, model: str, ctx: dict, wrapper_template: str, files: list[Path], sources: tuple[str, ...],
             out: Path) -> Path:
    """Lay out an FMU (modelDescription.xml, sources/, binaries/linux64/), compile and zip it. The wrapper and
    ``sources`` are the C files the binary is compiled from: modelDescription.xml lists them as its SourceFiles."""
    env = environment()
    (fmu / "sources").mkdir(parents=True)
    (fmu / "binaries" / "linux64").mkdir(parents=True)
    wrapper = f"fmu_{model.removeprefix('triad_')}.c"
    (fmu / "modelDescription.xml").write_text(
        env.get_template("fmu/modelDescription.xml.jinja").render(**ctx, source_files=(wrapper, *sources)))
    head = stamp(ctx["params"], "double", comment_style(wrapper), f"templates/{wrapper_template}")
    (fmu / "sources" / wrapper).write_text(head + "\n" + env.get_template(wrapper_template).render(**ctx))
    for f in files:
        shutil.copy(f, fmu / "sources" / f.name)
    srcs = [fmu / "sources" / n for n in (wrapper, *sources)]
    subprocess.run(["gcc", *FMU_FLAGS,
                    "-I", str(fmi_headers()), "-I", str(fmu / "sources"), *map(str, srcs), "-lm",
                    "-o", str(fmu / "binaries" / "linux64" / f"{model}.so")], check=True, capture_output=True, text=True)
    out.mkdir(parents=True, exist_ok=True)
    target = out / f"{model}.fmu"
    _zip(target, fmu)
    return target


def build_controller_fmu(p: Params, out: Path) -> Path:
    """triad_controller.fmu for linux64 in ``out`` (p resolved: every gain a number)."""
    model = "triad_controller"
    cfg = CodegenConfig("double")
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        generate(p, tmp / "gen", cfg, targets=(target("bundle"),))       # OUT/c alone: what the FMU compiles
        rows, reals, ints = controller_variables(p)
        ctx = {"params": p, **Naming(p.control.prefix).template_names(), "stamp_plain": stamp(p, cfg.precision, "md")[5:-5].replace("--", "-"),
               "guid": guid(p), "model": model, "version": __version__, "reals": reals, "ints": ints,
               "n_real": len(reals), "n_int": len(ints), "variables": rows, "step": f"{p.control.dt:g}",
               "stop_time": "10", "description": f"TSA triad cascade controller ({p.name}), generated bundle C",
               "units": [{"name": u, "base": UNITS[u]} for u in sorted({r["unit"] for r in rows if r["unit"]})]}
        naming = Naming(p.control.prefix)
        return _package(tmp / "fmu", model, ctx, "fmu/fmu_controller.c.jinja", sorted((tmp / "gen" / "c").glob("*.[ch]")),
                        (naming.file("tsa_controller.c"), naming.file("triad_model.c")), out)


def plant_variables(p: Params, theta_s0: list[float]) -> tuple[list[dict], list[dict]]:
    cmd_unit = "rad/s" if p.control.output == "velocity" else "A"
    rows: list[dict] = []

    def add(name: str, causality: str, c_expr: str, unit: str, doc: str, variability: str,
            initial: str | None = None, start: object = None) -> None:
        rows.append({"name": name, "causality": causality, "c_expr": c_expr, "unit": unit, "doc": doc, "type": "Real",
                     "variability": variability, "initial": initial, "start": start})

    for i in range(3):
        add(f"motor_command[{i + 1}]", "input", f"s->command[{i}]", cmd_unit, f"motor command {i + 1} (top, left, right)",
            "continuous", start=0.0)
    for field, c, n, unit, doc in (("theta", "x.theta", 2, "rad", "joint angle (roll, pitch)"),
                                   ("theta_dot", "x.theta_dot", 2, "rad/s", "joint rate"),
                                   ("force", "x.force", 3, "N", "string tension (top, left, right)"),
                                   ("motor_angle", "x.theta_s", 3, "rad", "motor angle")):
        for i in range(n):
            add(f"{field}[{i + 1}]", "output", f"s->{c}[{i}]", unit, f"{doc}, {i + 1}", "continuous", initial="calculated")
    pars = [("velocity_bandwidth", "Hz", "the motor controller's velocity-loop bandwidth ([drive])", p.drive.velocity_bandwidth_hz),
            ("integral_corner", "Hz", "its PI integral corner ([drive])", p.drive.integral_corner_hz),
            *[(f"theta0[{i + 1}]", "rad", "initial joint angle", 0.0) for i in range(2)],
            *[(f"theta_dot0[{i + 1}]", "rad/s", "initial joint rate", 0.0) for i in range(2)],
            *[(f"theta_s0[{i + 1}]", "rad", "initial motor angle (default: strings at f_min)", theta_s0[i]) for i in range(3)]]
    for k, (name, unit, doc, start) in enumerate(pars):
        add(name, "parameter", f"s->par[{k}]", unit, doc, "fixed", initial="exact", start=repr(float(start)))
    for i, r in enumerate(rows):
        r["vr"] = i
        r["index"] = i + 1
    return rows, rows


def build_plant_fmu(p: Params, out: Path) -> Path:
    """triad_plant.fmu for linux64: the plant of templates/plant/ with its own internal step."""
    model = "triad_plant"
    cfg = CodegenConfig("double")
    fns = {s.name: s.function for s in build_functions(p)}
    kp, _ = drive_gains(p)
    substeps = choose_substeps(p, fastest_mode(p, fns["triad_jacobian"], fns["triad_mass"], kp))
    ts0 = float(wound_motor_angles(p, [np.array(fns["triad_lambda"](np.zeros(2))).ravel()[0]])[0])
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        generate(p, tmp / "gen", cfg, targets=(target("plant"),))        # OUT/plant alone
        rows, reals = plant_variables(p, [ts0] * 3)
        lit = lambda x: c_literal(float(x), "double")  # noqa: E731
        mo = p.motor
        ctx = {"params": p, **Naming(p.control.prefix).template_names(), "stamp_plain": stamp(p, cfg.precision, "md")[5:-5].replace("--", "-"),
               "guid": "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "tsa-triad-plant:" + p.sha256)) + "}",
               "model": model, "version": __version__, "reals": reals, "variables": rows, "n_par": 9,
               "internal_step": lit(p.control.dt / substeps), "step": f"{p.control.dt:g}", "stop_time": "10",
               "description": f"TSA triad joint plant ({p.name}): universal joint, three TSAs, motor drives",
               "motor_inertia": lit(mo.inertia), "coulomb_friction": lit(mo.coulomb_friction),
               "torque_constant": lit(mo.torque_constant), "max_velocity": lit(mo.max_velocity),
               "max_acceleration": lit(mo.max_acceleration), "max_current": lit(mo.max_current),
               "motor_angle_stop": lit(motor_stop_angle(p)), "deadband": lit(p.control.deadband),
               "velocity_mode": int(p.control.output == "velocity"),
               "units": [{"name": u, "base": UNITS[u]} for u in sorted({r["unit"] for r in rows if r["unit"]})]}
        plant_dir = tmp / "gen" / "plant"
        files = [plant_dir / "tsa_types.h", plant_dir / f"{HOST_BASENAME}.c", plant_dir / f"{HOST_BASENAME}.h",
                 plant_dir / "tsa_plant.h"]
        return _package(tmp / "fmu", model, ctx, "fmu/fmu_plant.c.jinja", files, (f"{HOST_BASENAME}.c",), out)
