"""``DIR/<name>.xml`` (MJCF, MuJoCo) and ``DIR/<name>.urdf`` (URDF: ROS, Pinocchio): the joint
where robotics engineers simulate.

Consumes: a validated parameter set (its rigid-body numbers, :mod:`.rigid_body`). Produces: one
file per format, rendered from templates/mjcf/ and templates/urdf/, written atomically (a bad
parameter file has failed in ``derive.params`` before anything is written).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from ..codegen.jinja_env import TemplateFile
from ..codegen.render import render
from ..params import Params
from .rigid_body import number, rigid_joint, vec

MJCF_TIMESTEP = 1e-4     # s: the exported model's own step (the harness's MuJoCo plant sets its own)


def _write(p: Params, template: str, suffix: str, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    ctx = {"j": rigid_joint(p), "vec": vec, "number": number, "timestep": number(MJCF_TIMESTEP)}
    with tempfile.TemporaryDirectory(prefix=".export-", dir=str(out)) as tmp:
        (name,) = render((TemplateFile(template, f"{p.name}{suffix}"),), ctx, Path(tmp), p, "double")
        target = out / name
        (Path(tmp) / name).replace(target)
    return target


def write_mjcf(p: Params, out: Path) -> Path:
    return _write(p, "mjcf/model.xml.jinja", ".xml", out)


def write_urdf(p: Params, out: Path) -> Path:
    return _write(p, "urdf/model.urdf.jinja", ".urdf", out)
