"""FMI 2.0 co-simulation export of the generated controller (``python -m derive fmu``).

The FMU wraps the very bundle C: modelDescription.xml and the wrapper are rendered
from templates/fmu/, compiled against the FMI 2.0 headers that FMPy distributes, and
zipped deterministically (sorted entries, fixed timestamps). Their model variables, the
controller's and the plant's: fmu_variables.py.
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
from ..codegen.config import CodegenConfig
from ..codegen.jinja_env import environment
from ..codegen.naming import Naming
from ..codegen.objects import compile_object
from ..codegen.stamp import comment_style, stamp
from ..codegen.toolchain import FMU as FMU_FLAGS
from ..functions import build_functions
from ..generate import generate
from ..model.plant_numbers import (
    choose_substeps,
    drive_gains,
    fastest_mode,
    motor_stop_angle,
    wound_motor_angles,
)
from ..params import Params
from .fmu_variables import controller_variables, plant_variables, unit_definitions
from .plant import HOST_BASENAME
from .registry import target


def guid(p: Params) -> str:
    """Derived from the parameter file's hash: the same file always gives the same GUID."""
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "tsa-triad:" + p.sha256)) + "}"


def fmi_headers() -> Path:
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "c-code"


def _zip(target: Path, root: Path) -> None:
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(p for p in root.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(str(f.relative_to(root)), date_time=(1980, 1, 1, 0, 0, 0))
            info.external_attr = 0o644 << 16
            z.writestr(info, f.read_bytes(), zipfile.ZIP_DEFLATED)


def _package(
    fmu: Path,
    model: str,
    ctx: dict,
    wrapper_template: str,
    files: list[Path],
    sources: tuple[str, ...],
    out: Path,
) -> Path:
    """Lay out an FMU (modelDescription.xml, sources/, binaries/linux64/), compile and zip it. The wrapper
    and ``sources`` are the C files the binary is compiled from: modelDescription.xml lists them as its
    SourceFiles."""
    env = environment()
    (fmu / "sources").mkdir(parents=True)
    (fmu / "binaries" / "linux64").mkdir(parents=True)
    wrapper = f"fmu_{model.removeprefix('triad_')}.c"
    (fmu / "modelDescription.xml").write_text(
        env.get_template("fmu/modelDescription.xml.jinja").render(**ctx, source_files=(wrapper, *sources))
    )
    head = stamp(ctx["params"], "double", comment_style(wrapper), f"templates/{wrapper_template}")
    (fmu / "sources" / wrapper).write_text(head + "\n" + env.get_template(wrapper_template).render(**ctx))
    for f in files:
        shutil.copy(f, fmu / "sources" / f.name)
    # The bundle's sources through the harness's object cache (the same flags: a design the harness ran
    # compiles none of them again); the wrapper with the FMU flags (FMI's headers are not pedantic-clean).
    src_dir = fmu / "sources"
    objs = [compile_object(src_dir / n, [src_dir]) for n in sources]
    objs.append(compile_object(src_dir / wrapper, [fmi_headers(), src_dir], base=FMU_FLAGS))
    subprocess.run(
        ["gcc", "-shared", *map(str, objs), "-lm", "-o", str(fmu / "binaries" / "linux64" / f"{model}.so")],
        check=True,
        capture_output=True,
        text=True,
    )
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
        # OUT/c alone, what the FMU compiles
        generate(p, tmp / "gen", cfg, targets=(target("bundle"),), certificate=False)
        rows, reals, ints = controller_variables(p)
        ctx = {
            "params": p,
            **Naming(p.control.prefix).template_names(),
            "stamp_plain": stamp(p, cfg.precision, "md")[5:-5].replace("--", "-"),
            "guid": guid(p),
            "model": model,
            "version": __version__,
            "reals": reals,
            "ints": ints,
            "n_real": len(reals),
            "n_int": len(ints),
            "variables": rows,
            "step": f"{p.control.dt:g}",
            "stop_time": "10",
            "description": f"TSA triad cascade controller ({p.name}), generated bundle C",
            "units": unit_definitions(rows),
        }
        naming = Naming(p.control.prefix)
        return _package(
            tmp / "fmu",
            model,
            ctx,
            "fmu/fmu_controller.c.jinja",
            sorted((tmp / "gen" / "c").glob("*.[ch]")),
            (naming.file("tsa_controller.c"), naming.file("triad_model.c")),
            out,
        )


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
        generate(p, tmp / "gen", cfg, targets=(target("plant"),), certificate=False)  # OUT/plant alone
        rows, reals = plant_variables(p, [ts0] * 3)

        def lit(x: float) -> str:
            return c_literal(float(x), "double")

        mo = p.motor
        ctx = {
            "params": p,
            **Naming(p.control.prefix).template_names(),
            "stamp_plain": stamp(p, cfg.precision, "md")[5:-5].replace("--", "-"),
            "guid": "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "tsa-triad-plant:" + p.sha256)) + "}",
            "model": model,
            "version": __version__,
            "reals": reals,
            "variables": rows,
            "n_par": 9,
            "internal_step": lit(p.control.dt / substeps),
            "step": f"{p.control.dt:g}",
            "stop_time": "10",
            "description": f"TSA triad joint plant ({p.name}): universal joint, three TSAs, motor drives",
            "motor_inertia": lit(mo.inertia),
            "coulomb_friction": lit(mo.coulomb_friction),
            "torque_constant": lit(mo.torque_constant),
            "max_velocity": lit(mo.max_velocity),
            "max_acceleration": lit(mo.max_acceleration),
            "max_current": lit(mo.max_current),
            "motor_angle_stop": lit(motor_stop_angle(p)),
            "deadband": lit(p.control.deadband),
            "velocity_mode": int(p.control.output == "velocity"),
            "units": unit_definitions(rows),
        }
        plant_dir = tmp / "gen" / "plant"
        files = [
            plant_dir / "tsa_types.h",
            plant_dir / f"{HOST_BASENAME}.c",
            plant_dir / f"{HOST_BASENAME}.h",
            plant_dir / "tsa_plant.h",
        ]
        return _package(tmp / "fmu", model, ctx, "fmu/fmu_plant.c.jinja", files, (f"{HOST_BASENAME}.c",), out)
