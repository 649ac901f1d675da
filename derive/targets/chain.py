"""``python -m derive chain``: the multi-segment arm (Section V-F, Fig. 27).

Consumes: a chain parameter file (derive/params/chain.py). Produces, atomically, in OUT:

- ``c/chain_model.{c,h}``: the chain model (derive/functions/chain.py) as CasADi C;
- ``python/``: the same functions as CasADi files with a loader;
- ``plant/chain_host_model.{c,h}``: the harness's chain plant under string tensions (host only);
- ``segment_k/``: segment k's single-joint output (``derive generate``'s, prefix ``segk``, its
  ``params.toml`` beside it): its file with the distal segments lumped onto its follower at q = 0,
  and the gains synthesized for that;
- ``primary/``: the primary controller (templates/primary/), generated C under the firmware rules;
- ``chain.json``: the segments, their gains and lumped bodies, the functions' sizes, generation time.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from copy import deepcopy
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ..codegen.c_literals import c_literal
from ..codegen.casadi_c import casadi_c
from ..codegen.jinja_env import TemplateFile
from ..codegen.render import render
from ..codegen.stamp import stamp
from ..functions import build_functions
from ..functions import chain as chain_fns
from ..params import MIN_POSITIVE, Params, dump_params, parse_as_file, patched
from ..params.chain import ChainParams
from ..staging import move_into, staged
from ..synthesis.arm_gains import Stabilised, stabilise, windup_bound
from ..synthesis.certificate import gain_sets
from ..synthesis.coupled import CoupledArm, SegmentGains
from ..synthesis.loop_types import NoEquilibrium
from ..synthesis.resolve import SynthesisError, resolve
from .python_loader import write_python
from .rigid_body import triple

PRIMARY_FILES = (
    TemplateFile("primary/arm_types.h.jinja", "arm_types.h"),
    TemplateFile("primary/arm_config.h.jinja", "arm_config.h"),
    TemplateFile("primary/arm_primary.h.jinja", "arm_primary.h"),
    TemplateFile("primary/arm_primary.c.jinja", "arm_primary.c"),
    TemplateFile("primary/README.md.jinja", "README.md"),
)
IK_GAIN = 50.0  # 1/s: the tip error's decay rate in the closed-loop inverse kinematics
IK_DAMPING = 1e-3  # m: lambda of the damped least squares
IK_NULL_GAIN = 1.0  # 1/s: the redundant joints' pull towards the straight arm
JOINT_LIMIT_MARGIN = 0.9  # the primary keeps |q| <= this x the segment's limits.joint_angle


@dataclass(frozen=True)
class Lumped:
    """A rigid body in a follower frame: mass (kg), centre of mass (m), inertia about it (kg m^2)."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]


def lumped_bodies(chain: ChainParams) -> list[Lumped]:
    """For each segment k: its follower and every distal follower as one rigid body at q = 0, in
    F_k (at q = 0 every frame has the base's axes, so only positions along z differ)."""
    z_origin, z_com = [], []
    z = 0.0
    for k, seg in enumerate(chain.segments):
        z += seg.geometry.l1 + seg.geometry.l2
        z_origin.append(z)
        z_com.append(np.array([0.0, 0.0, z]) + np.array(seg.follower.com))
        if k + 1 < chain.n:
            z += chain.spacing[k]
    out = []
    for k in range(chain.n):
        bodies = chain.segments[k:]
        m = sum(s.follower.mass for s in bodies)
        c = sum(s.follower.mass * z_com[k + j] for j, s in enumerate(bodies)) / m
        inertia = np.zeros((3, 3))
        for j, s in enumerate(bodies):
            d = z_com[k + j] - c
            inertia += np.array(s.follower.inertia) + s.follower.mass * (d @ d * np.eye(3) - np.outer(d, d))
        com_fk = c - np.array([0.0, 0.0, z_origin[k]])
        inertia = 0.5 * (inertia + inertia.T)
        # Rounding residue of the sums (a com of 3e-17 m) is zero: the loader refuses magnitudes below 1e-12.
        com_fk = np.where(np.abs(com_fk) < MIN_POSITIVE, 0.0, com_fk)
        inertia = np.where(np.abs(inertia) < MIN_POSITIVE, 0.0, inertia)
        out.append(Lumped(float(m), triple(com_fk), tuple(triple(r) for r in inertia)))
    return out


def lumped_follower(follower: dict, lumped: Lumped) -> dict:
    """A segment file's [follower] table with its mass, centre of mass and inertia those of the lumped
    body."""
    return {
        **follower,
        "mass": lumped.mass,
        "com": list(lumped.com),
        "inertia": [list(r) for r in lumped.inertia],
    }


def segment_params(chain: ChainParams, k: int, lumped: Lumped) -> Params:
    """Segment k's bundle: its file with the follower replaced by the lumped body (its own and every
    distal follower at q = 0), prefix seg{k+1}, and the gains synthesized for it. Its C2 then knows
    the distal inertia and gravity at the nominal pose; the primary's coupling torque adds what
    changes with the pose and the tilt of its base."""
    seg = chain.segments[k]
    prefix = f"seg{k + 1}"
    doc = deepcopy(seg.raw)
    doc["name"] = f"{chain.name}_{prefix}"
    ctl = doc.setdefault("control", {})
    ctl["prefix"] = prefix
    for key in ("kps", "kw", "windup", "tracking"):
        ctl.pop(key, None)
    ctl["gains"] = "auto"
    doc["follower"] = lumped_follower(doc["follower"], lumped)
    designed = resolve(parse_as_file(doc, f"{Path(chain.source).name}#segment_{k + 1}"))
    c = designed.control
    ctl.update({"gains": "manual", "kps": c.kps, "windup": vars(c.windup), "tracking": vars(c.tracking)})
    if c.kw:
        ctl["kw"] = c.kw
    return parse_as_file(doc, f"{Path(chain.source).name}#segment_{k + 1}")


MISMATCH = (
    0.8,
    1.2,
)  # the corners of the coupled arm's mismatch report: K_L and payload factors, every segment


def _corner_plant(chain: ChainParams, stiffness: float, payload: float) -> ca.Function:
    """The arm's chain_plant with every segment's K_L and follower (mass and inertia) scaled: the synthesis's
    mismatch corners (tuning.py criterion 2), for the whole arm at once."""
    segs = []
    for seg in chain.segments:
        fo = seg.follower
        segs.append(
            parse_as_file(
                patched(
                    seg.raw,
                    {
                        "string.stiffness": seg.string.stiffness * stiffness,
                        "follower.mass": fo.mass * payload,
                        "follower.inertia": [[v * payload for v in row] for row in fo.inertia],
                    },
                ),
                seg.source,
            )
        )
    csx = chain_fns.build_chain(segs, list(chain.spacing))
    return next(s.function for s in chain_fns.build_plant(csx) if s.name == "chain_plant")


def with_segment_gains(p: Params, sets: SegmentGains) -> Params:
    """p (a segment's bundle file) with the coupled arm's gains (derive.synthesis.coupled.stabilise)."""
    if sets == SegmentGains(**gain_sets(p)):
        return p
    doc = deepcopy(p.raw)
    w, t = sets.windup, sets.tracking
    doc["control"].update(
        {
            "kps": float(t.kps),
            "windup": {"kp": float(w.kp), "ki": float(w.ki), "kd": float(w.kd)},
            "tracking": {"kp": float(t.kp), "ki": float(t.ki), "kd": float(t.kd)},
        }
    )
    return parse_as_file(doc, p.source)


def _corner_radii(arm: CoupledArm, sets: tuple[SegmentGains, ...], plant: ca.Function) -> dict:
    """The coupled arm's radii with the gain sets ``sets`` on a mismatch corner's plant; a corner whose arm
    cannot rest inside the stroke window at a pose is reported so (radii None), not raised: the report is
    not required (arm_1_19 of the arm zoo, certified on its nominal plant, ended derive chain in a
    traceback there)."""
    try:
        t, w = arm.on_plant(plant).radii(sets)
    except NoEquilibrium as err:
        return {"tracking_radius": None, "windup_radius": None, "no_rest": str(err)}
    return {"tracking_radius": t, "windup_radius": w}


def coupled_refusal(c: Stabilised, dt: float) -> str:
    """The one line of an arm whose segments hold alone but not together."""
    _, hz, k, pose = c.mode
    where = "straight" if not any(pose) else f"at q = ({', '.join(f'{v + 0.0:.3g}' for v in pose)}) rad"
    return (
        "the arm: every segment's loop holds on a fixed base with its distal segments lumped, but not "
        f"coupled on the arm: best spectral radius {c.tracking:.6g} >= 1 with every segment tracking, "
        f"{c.windup:.6g} with a windup set (bound {windup_bound(dt):.6g}), over {c.searched} scalings of C1 "
        f"and k_ps down; at rest {where}, a {hz:.3g} Hz mode moves segment {k + 1}'s joint most "
        "(docs/arm.md, The coupled certificate)"
    )


def primary_constants(chain: ChainParams) -> list[dict]:
    limit = JOINT_LIMIT_MARGIN * min(s.limits.joint_angle for s in chain.segments)
    rows = [
        ("ARM_IK_GAIN", IK_GAIN, "1/s", "closed-loop inverse kinematics: the tip error's decay rate"),
        ("ARM_IK_DAMPING", IK_DAMPING, "m", "damped least squares: lambda"),
        ("ARM_IK_NULL_GAIN", IK_NULL_GAIN, "1/s", "the redundant joints' pull towards the straight arm"),
        (
            "ARM_JOINT_LIMIT",
            limit,
            "rad",
            f"|q_i| limit of the setpoints ({JOINT_LIMIT_MARGIN} x limits.joint_angle)",
        ),
    ]
    return [{"name": n, "value": v, "unit": u, "doc": d} for n, v, u, d in rows]


def generate_chain(
    chain: ChainParams, out: Path, precision: str = "double", progress: Callable[[str], None] | None = None
) -> dict:
    """Write every output of the chain into ``out`` (atomically: a failure leaves nothing)."""
    from ..codegen.config import CodegenConfig
    from ..generate import generate

    with staged(out) as staging:
        lumped = lumped_bodies(chain)
        bundles = []
        for k in range(chain.n):
            if progress:
                progress(f"segment {k + 1}: gains")
            bundles.append(segment_params(chain, k, lumped[k]))
        t0 = time.perf_counter()
        csx = chain_fns.build_chain(list(chain.segments), list(chain.spacing))
        specs = chain_fns.build(csx)
        plant_specs = chain_fns.build_plant(csx)
        model_time = time.perf_counter() - t0
        if progress:
            progress("the segments' loops coupled on the arm")
        arm = CoupledArm(
            next(s.function for s in plant_specs if s.name == "chain_plant"),
            bundles,
            [{s.name: s.function for s in build_functions(b)} for b in bundles],
        )
        coupled = stabilise(arm)
        if not coupled.holds:
            raise SynthesisError(chain.source or chain.name, None, coupled_refusal(coupled, arm.dt))
        mismatched = {
            f"K_L x {k:g}, payload x {m:g}": _corner_radii(arm, coupled.sets, _corner_plant(chain, k, m))
            for k in MISMATCH
            for m in MISMATCH
        }
        bundles = [with_segment_gains(b, g) for b, g in zip(bundles, coupled.sets, strict=True)]
        primary_specs = chain_fns.build_primary(csx, bundles)
        for sub, basename, fns, origin in (
            ("c", "chain_model", specs, "derive/functions/chain.py"),
            ("plant", "chain_host_model", plant_specs, "derive/functions/chain.py (plant)"),
            ("primary", "arm_model", primary_specs, "derive/functions/chain.py (primary)"),
        ):
            real, types = ("arm_real", "arm_types.h") if sub == "primary" else ("chain_real", "chain_types.h")
            (staging / sub).mkdir(parents=True, exist_ok=True)
            c_code, h_code = casadi_c(
                [s.function for s in fns], basename, precision, real=real, types_header=types
            )
            head = stamp(chain, precision, "c", f"CasADi's CodeGenerator, {origin}")
            (staging / sub / f"{basename}.c").write_text(head + c_code)
            (staging / sub / f"{basename}.h").write_text(head + h_code)
            if sub != "primary":
                (staging / sub / "chain_types.h").write_text(
                    stamp(chain, precision, "c", "derive/targets/chain.py")
                    + f"#ifndef CHAIN_TYPES_H\n#define CHAIN_TYPES_H\ntypedef {precision} "
                    f"chain_real;\n#endif\n"
                )
        write_python(chain, precision, specs + plant_specs + primary_specs, staging / "python")
        ctx = {
            "chain_name": chain.name,
            "n": chain.n,
            "precision": precision,
            "sqrt": "sqrtf" if precision == "float" else "sqrt",
            "rate": f"{chain.primary_rate:g}",
            "dt": c_literal(1.0 / chain.primary_rate, precision),
            "segment_rate": f"{chain.rate:g}",
            "segment_periods": chain.primary_periods,
            "constants": [
                {**c, "literal": c_literal(c["value"], precision)} for c in primary_constants(chain)
            ],
            "segments": [s.name for s in chain.segments],
            "spacing": list(chain.spacing),
        }
        render(PRIMARY_FILES, ctx, staging / "primary", chain, precision)
        seg_info = []
        for k, bundle_p in enumerate(bundles):
            if progress:
                progress(f"segment {k + 1}: bundle")
            generate(bundle_p, staging / f"segment_{k + 1}", CodegenConfig(precision))
            (staging / f"segment_{k + 1}" / "params.toml").write_text(
                stamp(chain, precision, "#", "derive/targets/chain.py") + dump_params(bundle_p.raw)
            )
            g = bundle_p.control
            seg_info.append(
                {
                    "file": chain.segment_files[k],
                    "prefix": bundle_p.control.prefix,
                    "lumped": vars(lumped[k]),
                    "gains": {
                        "kps": g.kps,
                        "kw": g.kw,
                        "windup": vars(g.windup),
                        "tracking": vars(g.tracking),
                    },
                }
            )
        info = {
            "name": chain.name,
            "segments": seg_info,
            "spacing": list(chain.spacing),
            "n": chain.n,
            "coupled": {
                "tracking_radius_alone": coupled.tracking_alone,
                "windup_radius_alone": coupled.windup_alone,
                "tracking_radius": coupled.tracking,
                "windup_radius": coupled.windup,
                "slowest_time_constant_s": -1.0 / (chain.rate * math.log(coupled.tracking)),
                "windup_bound": windup_bound(1.0 / chain.rate),
                "poses_rad": [[round(float(v), 9) for v in q] for q in arm.poses],
                "scales": [{"c1_pole": a, "kps": b} for a, b in coupled.scales],
                "searched": coupled.searched,
                "fixed_base_robust_radius": list(coupled.fixed_base),
                # reported, not required: the arm's plant at the corners of +-20 % K_L x payload
                "mismatch": mismatched,
            },
            "rate_hz": chain.rate,
            "primary_rate_hz": chain.primary_rate,
            "primary_periods": chain.primary_periods,
            "model_generation_s": model_time,
            "functions": {
                s.name: {"instructions": int(s.function.n_instructions())}
                for s in specs + plant_specs + primary_specs
            },
        }
        (staging / "chain.json").write_text(json.dumps(info, indent=1) + "\n")
        move_into(staging, Path(out))
        return info
