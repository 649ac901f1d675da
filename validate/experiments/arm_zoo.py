"""The arm zoo (``python -m validate zoo --arms N``): arms of joints drawn from the design space.

For every arm of ``derive.arm_space.sample_arms`` (segments with followers up to 250 g and
``control.gains = "auto"``, every segment able to hold its lumped load at rest), as a user would run it:
``derive chain`` (the CLI, in-process: its exit code and its one line), then ``validate chain``'s
closed loop on the compiled chain plant (the tip circle). An arm's status:

- ``held``: generated, fault-free, tip and joints within :data:`GOALS` (issue 27's goals for sampled arms);
- ``generated``: generated, but the closed loop faulted or missed a goal (the metrics say which);
- ``refused``: ``derive chain`` exited 2 with one line (the reason: the segment and its constraint);
- ``traceback``: any stage raised: a bug of the toolchain.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from derive.params import dump_params

from .zoo import _cli, _stage_error, on_dask

STATUSES = ("held", "generated", "refused", "traceback")
GOALS = {"tip_max_error_mm": 2.0, "joint_max_error_deg": 1.0}


def run_arm(segments: list[dict], chain: dict, directory: str | Path, short: bool = False) -> dict:
    """One arm, every stage (a Dask task): {name, segments, status, reason, metrics, seconds}."""
    t0 = time.perf_counter()
    d = Path(directory) / chain["name"]
    d.mkdir(parents=True, exist_ok=True)
    for k, doc in enumerate(segments):
        (d / f"seg{k + 1}.toml").write_text(dump_params(doc))
    (d / "arm.toml").write_text(dump_params(chain))
    row: dict = {
        "name": chain["name"],
        "status": "traceback",
        "reason": "",
        "segments": [
            {
                "mass_g": round(1e3 * s["follower"]["mass"], 1),
                "mode": s["control"]["output"],
                "drive_hz": s.get("drive", {}).get("velocity_bandwidth_hz"),
            }
            for s in segments
        ],
        "rate_hz": segments[0]["control"]["rate"],
        "metrics": {},
    }
    stage = "derive chain"
    try:
        rc, line = _cli("derive", ["chain", "--params", str(d / "arm.toml"), "--out", str(d / "out")])
        if rc != 0:  # its progress lines, then one "error: ..." line on exit 2
            errors = [ln for ln in line.splitlines() if ln.startswith("error:")]
            refused = rc == 2 and len(errors) == 1
            row.update(
                status="refused" if refused else "traceback",
                reason=errors[0] if refused else line or f"exit {rc}",
            )
            return row
        c = json.loads((d / "out" / "chain.json").read_text())["coupled"]
        row["coupled"] = {
            k: c[k]
            for k in (
                "tracking_radius_alone",
                "windup_radius_alone",
                "tracking_radius",
                "windup_radius",
                "slowest_time_constant_s",
                "searched",
            )
        }
        row["coupled"]["c1_pole_scales"] = [s["c1_pole"] for s in c["scales"]]
        stage = "validate chain"
        from .chain import run

        m = run(d / "arm.toml", short=short, outputs=d / "out").metrics
        keys = (
            "tip_max_error_mm",
            "joint_max_error_deg",
            "faults",
            "first_fault_s",
            "real_time_factor",
            "max_joint_setpoint_rad",
            "certified_joint_rad",
        )
        row["metrics"] = {k: m[k] for k in keys}
        held = (
            not any(m["faults"])
            and m["tip_max_error_mm"] is not None
            and m["tip_max_error_mm"] <= GOALS["tip_max_error_mm"]
            and m["joint_max_error_deg"] <= GOALS["joint_max_error_deg"]
        )
        row["status"] = "held" if held else "generated"
        if not held:
            row["reason"] = (
                f"faults {m['faults']} from {m['first_fault_s']:.3g} s"
                if any(m["faults"])
                else f"tip {m['tip_max_error_mm']:.3g} mm, joints {m['joint_max_error_deg']:.3g} deg"
            )
            if (
                m["certified_joint_rad"] is not None
                and m["max_joint_setpoint_rad"] > m["certified_joint_rad"]
            ):
                row["reason"] += (
                    f"; the circle swings a joint to {m['max_joint_setpoint_rad']:.3g} rad, the coupled "
                    f"certificate covers {m['certified_joint_rad']:.3g}"
                )
    except Exception as err:  # noqa: BLE001 -- any failure is this arm's row, not the zoo's end
        row.update(status="traceback", reason=_stage_error(stage, err))
    finally:
        row["seconds"] = round(time.perf_counter() - t0, 2)
    return row


def summarize(rows: list[dict]) -> dict:
    n = len(rows)
    counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    generated = counts["held"] + counts["generated"]
    tips = [
        r["metrics"]["tip_max_error_mm"] for r in rows if r["metrics"].get("tip_max_error_mm") is not None
    ]
    return {
        "arms": n,
        "generated": generated,
        "held": counts["held"],
        "missed_goals": counts["generated"],
        "refused": counts["refused"],
        "tracebacks": counts["traceback"],
        "generated_fraction": generated / n if n else None,
        "held_fraction": counts["held"] / n if n else None,
        "worst_tip_mm": max(tips, default=None),
        # why: the arm's segments hold alone but not coupled (derive/synthesis/arm_gains.py), or a segment
        # cannot
        "refused_coupled": sum(
            r["status"] == "refused" and "not coupled on the arm" in r["reason"] for r in rows
        ),
        "gains_scaled_down": sum(bool(r.get("coupled", {}).get("searched")) for r in rows),
    }


def arm_zoo(
    space_path: Path | str,
    arms: int,
    seed: int,
    out: Path,
    segments: int = 3,
    scheduler: str | None = None,
    workers: int = 2,
    progress=None,
    short: bool = False,
    modular: bool = False,
) -> dict:
    """Every sampled arm on Dask (a LocalCluster of ``workers`` processes, or ``scheduler``): arms.json's
    document. ``modular``: arms of one joint design each (derive.arm_space.modular_joints), named
    modular_SEED_I."""
    from derive.arm_space import MAX_MASS, SPACING, sample_arms
    from derive.space import load_space

    space = load_space(space_path)
    drawn = sample_arms(space, arms, seed, segments, prefix="modular" if modular else "arm", modular=modular)
    directory = Path(out) / "arms"
    t0 = time.perf_counter()
    rows = on_dask(
        run_arm, [(segs, chain, str(directory), short) for segs, chain in drawn], scheduler, workers, progress
    )
    rank = {"traceback": 0, "refused": 1, "generated": 2, "held": 3}
    rows.sort(key=lambda r: (rank[r["status"]], -(r["metrics"].get("tip_max_error_mm") or 0.0), r["name"]))
    return {
        "arms": len(drawn),
        "segments": segments,
        "modular": modular,
        "seed": seed,
        "max_mass_kg": MAX_MASS,
        "spacing_m": SPACING,
        "space": {"file": str(space_path), "sha256": space.sha256},
        "directory": str(directory),
        "wall_time_s": time.perf_counter() - t0,
        "scheduler": scheduler or f"LocalCluster({workers} workers)",
        "goals": GOALS,
        "rows": rows,
        "summary": summarize(rows),
    }
