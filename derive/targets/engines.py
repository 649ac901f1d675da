"""``DIR/<name>.xml`` (MJCF, MuJoCo) and ``DIR/<name>.urdf`` (URDF: ROS, Pinocchio): the joint
where robotics engineers simulate.

Consumes: a validated parameter set (its rigid-body numbers, :mod:`.rigid_body`). Produces: one
file per format, rendered from templates/mjcf/ and templates/urdf/, written atomically (a bad
parameter file has failed in ``derive.params`` before anything is written). A chain file (the
multi-segment arm) gives the nested arm: ``write_chain_mjcf``, ``write_chain_urdf``.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..codegen.jinja_env import TemplateFile
from ..codegen.render import render
from ..params import Params
from ..params.chain import ChainParams
from .rigid_body import Anchor, RigidJoint, number, rigid_joint, vec

MJCF_TIMESTEP = 1e-4  # s: the exported model's own step (the harness's MuJoCo plant sets its own)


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


@dataclass(frozen=True)
class ChainSegment:
    """One segment of an arm export: its joint's numbers, its prefix, where its base sits in its parent."""

    prefix: str
    j: RigidJoint
    parent: str  # URDF: the parent link
    offset: float  # m along the parent's z (its frame at the previous pivot): 0 for segment 1, else the
    # previous follower's l2 + the spacing

    def base_site(self, a: Anchor) -> tuple[float, float, float]:
        return (a.base[0], a.base[1], a.base[2] + self.offset)


def chain_segments(chain: ChainParams) -> list[ChainSegment]:
    out = []
    for k, seg in enumerate(chain.segments):
        prefix = f"seg{k + 1}_"
        if k == 0:
            parent, off = "base_link", 0.0
        else:
            prev = chain.segments[k - 1]
            parent, off = f"seg{k}_follower", prev.geometry.l2 + chain.spacing[k - 1]
        out.append(ChainSegment(prefix, rigid_joint(seg), parent, off))
    return out


def _write_chain(chain: ChainParams, template: str, suffix: str, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    ctx = {
        "name": chain.name,
        "segs": chain_segments(chain),
        "gravity": chain.gravity,
        "vec": vec,
        "number": number,
        "timestep": number(MJCF_TIMESTEP),
    }
    with tempfile.TemporaryDirectory(prefix=".export-", dir=str(out)) as tmp:
        (name,) = render((TemplateFile(template, f"{chain.name}{suffix}"),), ctx, Path(tmp), chain, "double")
        target = out / name
        (Path(tmp) / name).replace(target)
    return target


def write_chain_mjcf(chain: ChainParams, out: Path) -> Path:
    """The arm as nested MuJoCo bodies: per segment two hinges, its inertial, its strings as tendons."""
    return _write_chain(chain, "mjcf/chain.xml.jinja", ".xml", out)


def write_chain_urdf(chain: ChainParams, out: Path) -> Path:
    """The arm as a URDF chain: per segment a fixed base frame, roll, a massless link, pitch, the follower."""
    return _write_chain(chain, "urdf/chain.urdf.jinja", ".urdf", out)
