"""The slow studies' command handlers (``python -m validate chain|montecarlo|sweep|zoo``): run, write
the JSON and figures, add their section to the report."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tqdm import tqdm

from derive.cli_errors import refuse
from derive.params import ParamsError, load
from derive.staging import check_output

from .loop.plant import DriveOptions
from .report import figures
from .report import page as report
from .report.notes import harness_notes


def run_chain(params_file: Path, out: Path, engine: str = "compiled") -> dict:
    """``python -m validate chain``: the multi-segment arm with and without the coupling torques."""
    from .experiments import chain

    out.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=1, desc="chain", unit="study", file=sys.stderr)
    m = chain.study(params_file, out, engine=engine)
    bar.update()
    bar.close()
    (out / "chain.json").write_text(json.dumps(m, indent=2) + "\n")
    page, _ = report.update(out, harness_notes(DriveOptions()), lambda metrics: metrics.update(chain=m))
    verdict = ", ".join(f"{k} {'met' if g['met'] else 'NOT met'}" for k, g in m["goals"].items())
    print(
        f"wrote {out / 'chain.json'} and {page}: tip max {m['tip_max_error_mm']:.3f} mm, joints max "
        f"{m['joint_max_error_deg']:.3f} deg, faults {m['faults']}, {m['real_time_factor']:.0f}x real time, "
        f"without coupling {m['without_coupling_tip_max_error_mm']:.3g} mm; goals: {verdict}"
    )
    return m


def _study_input_ok(args: argparse.Namespace, load_input) -> bool:
    """A sampled study's input checked before any cluster starts: its file (load_input()), --samples and
    --workers at least 1, --out writable, the scheduler answering. False after one line on stderr (the
    caller exits 2)."""
    from .experiments import montecarlo as mc

    try:
        check_output(args.out)
        load_input()
        for flag in ("samples", "workers"):
            if getattr(args, flag) < 1:
                raise ValueError(f"--{flag} = {getattr(args, flag)}: expected at least 1")
        mc.check_scheduler(args.scheduler)
    except (ParamsError, mc.SchedulerError, ValueError) as err:
        refuse(err)
        return False
    return True


def run_montecarlo(args: argparse.Namespace) -> int:
    """``python -m validate montecarlo``: sampled plants per configuration on Dask (or one sample replayed);
    bad input is one line and exit 2."""
    from .experiments import montecarlo as mc

    out = Path(args.out)
    if not _study_input_ok(args, lambda: load(args.params)):
        return 2
    if args.replay is not None:
        plant, runs = mc.replay(Path(args.params), args.replay, args.seed, args.scenario)
        out.mkdir(parents=True, exist_ok=True)
        path = figures.montecarlo_replay_figure(
            args.replay, plant, runs, out / f"montecarlo_sample{args.replay}.png"
        )
        for config, (_, m) in runs.items():
            print(
                f"sample {args.replay} [{config}]: max error "
                f"{'n/a' if m['max_abs_error_deg'] is None else format(max(m['max_abs_error_deg']), '.3f')} "
                f"deg, faults {m['faults']}"
            )
        print(f"wrote {path}")
        return 0
    total = args.samples * len(mc.CONFIGS)
    bar = tqdm(total=total, desc="montecarlo", unit="run", file=sys.stderr)
    doc = mc.montecarlo(
        Path(args.params),
        args.scenario,
        args.samples,
        args.seed,
        args.scheduler,
        workers=args.workers,
        progress=bar.update,
    )
    bar.close()
    out.mkdir(parents=True, exist_ok=True)
    doc["figure"] = figures.montecarlo_cdf_figure(doc, out / "montecarlo_cdf.png").name
    path = mc.write(doc, out)
    section = {k: v for k, v in doc.items() if k != "results"} | {
        "results": {
            c: {k: v for k, v in r.items() if k != "max_error_deg"} for c, r in doc["results"].items()
        }
    }
    page, _ = report.update(
        out, harness_notes(DriveOptions()), lambda metrics: metrics.update(montecarlo=section)
    )
    for c, r in doc["results"].items():
        q = r["quantiles_deg"]
        print(
            f"{c}: p_fault {r['p_fault']:.3f}, p(error > 1 deg) {r['p_error_above_1deg']:.3f}, max error "
            + ", ".join(f"{k} % " + ("n/a" if v is None else f"{v:.3f} deg") for k, v in q.items())
        )
    print(f"wrote {path} and {page} ({doc['wall_time_s']:.1f} s)")
    return 0


def run_sweep(args: argparse.Namespace) -> int:
    """``python -m validate sweep``: a design sweep over parameter-file keys on Dask."""
    from .experiments import design_sweep as ds
    from .experiments import montecarlo as mcm

    try:
        load(args.params)
        axes = [ds.parse_axis(a) for a in args.axes]
        ds.check_sweep(Path(args.params), axes)
        mcm.check_scheduler(args.scheduler)
    except (ParamsError, mcm.SchedulerError) as err:
        return refuse(err)
    except ValueError as err:
        return refuse(err)
    total = 1
    for _, v in axes:
        total *= len(v)
    bar = tqdm(total=total, desc="sweep", unit="point", file=sys.stderr)
    try:
        doc = ds.sweep(Path(args.params), axes, args.scheduler, args.workers, progress=bar.update)
    except (ParamsError, mcm.SchedulerError) as err:
        return refuse(err)
    finally:
        bar.close()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    doc["figure"] = figures.sweep_figure(doc, out / "sweep_pareto.png").name
    (out / "sweep.json").write_text(json.dumps(doc, indent=2) + "\n")
    bad = [p for p in doc["points"] if "error" in p]
    print(
        f"wrote {out / 'sweep.json'} and {out / doc['figure']}: {len(doc['points'])} points, Pareto "
        f"{doc['pareto']}" + (f", {len(bad)} without a stable gain set or valid file" if bad else "")
    )
    return 0


def run_zoo(args: argparse.Namespace) -> int:
    """``python -m validate zoo``: the toolchain on designs sampled from the design space, on Dask."""
    from derive.space import load_space

    from .experiments import zoo
    from .report.zoo_figure import zoo_figure

    out = Path(args.out)
    if args.arms < 0:
        return refuse(ParamsError("--arms", args.arms, "a count of arms >= 0"))
    if not 2 <= args.segments <= 5:
        return refuse(ParamsError("--segments", args.segments, "2 to 5 segments per arm"))
    if args.modular and not args.arms:
        return refuse(ParamsError("--modular", True, "only with --arms N (modular arms, not joints)"))
    if not _study_input_ok(args, lambda: load_space(args.space)):
        return 2
    if args.arms:
        return _run_arm_zoo(args, out)
    bar = tqdm(total=args.samples, desc="zoo", unit="design", file=sys.stderr)
    try:
        doc = zoo.zoo(
            args.space,
            args.samples,
            args.seed,
            out,
            args.scheduler,
            args.workers,
            identify=0 if args.no_identify else None,
            progress=lambda row: bar.update(),
        )
    except (ParamsError, RuntimeError) as err:  # e.g. a space whose constraints leave too few designs
        return refuse(err)
    finally:
        bar.close()
    out.mkdir(parents=True, exist_ok=True)
    doc["figure"] = zoo_figure(doc, out / "zoo_tracking.png").name
    (out / "zoo.json").write_text(json.dumps(doc, indent=1) + "\n")
    section = {k: v for k, v in doc.items() if k != "designs"} | {
        "designs": [{k: v for k, v in r.items() if k != "params"} for r in doc["designs"]]
    }
    page, _ = report.update(out, harness_notes(DriveOptions()), lambda metrics: metrics.update(zoo=section))
    s = doc["summary"]
    print(f"{'design':<14} {'status':<10} {'both (deg)':>10} {'chirp (deg)':>11}  reason")
    for r in doc["designs"]:
        m = r["metrics"]
        both = f"{m['both']['max_error_deg']:.3f}" if "both" in m else "-"
        chirp = f"{m['chirp_roll']['max_error_deg']:.3f}" if "chirp_roll" in m else "-"
        print(f"{r['name']:<14} {r['status']:<10} {both:>10} {chirp:>11}  {r['reason']}")
    print(
        f"wrote {out / 'zoo.json'} and {page}: {s['designs']} designs, {s['generated']} generated, "
        f"{s['held']} of them held, {s['refused']} refused, {s['tracebacks']} tracebacks, worst both "
        f"{s['worst_tracking_deg']} deg ({doc['wall_time_s']:.0f} s)"
    )
    return 0


def _run_arm_zoo(args: argparse.Namespace, out: Path) -> int:
    """``python -m validate zoo --arms N``: arms of sampled joints through derive chain and validate chain."""
    from .experiments import arm_zoo
    from .report.zoo_figure import arm_zoo_figure

    bar = tqdm(total=args.arms, desc="arms", unit="arm", file=sys.stderr)
    try:
        doc = arm_zoo.arm_zoo(
            args.space,
            args.arms,
            args.seed,
            out,
            args.segments,
            args.scheduler,
            args.workers,
            progress=lambda row: bar.update(),
            modular=args.modular,
        )
    except (ParamsError, RuntimeError) as err:  # e.g. too few arms that hold their loads
        return refuse(err)
    finally:
        bar.close()
    out.mkdir(parents=True, exist_ok=True)
    doc["figure"] = arm_zoo_figure(doc, out / "zoo_arms.png").name
    (out / "arms.json").write_text(json.dumps(doc, indent=1) + "\n")
    page, _ = report.update(out, harness_notes(DriveOptions()), lambda metrics: metrics.update(arm_zoo=doc))
    s = doc["summary"]
    print(f"{'arm':<12} {'status':<10} {'masses (g)':<22} {'tip (mm)':>9}  reason")
    for r in doc["rows"]:
        tip = r["metrics"].get("tip_max_error_mm")
        masses = ", ".join(f"{seg['mass_g']:g}" for seg in r["segments"])
        print(
            f"{r['name']:<12} {r['status']:<10} {masses:<22} {('-' if tip is None else f'{tip:.3f}'):>9}  "
            f"{r['reason']}"
        )
    print(
        f"wrote {out / 'arms.json'} and {page}: {s['arms']} arms of {doc['segments']} segments, "
        f"{s['generated']} generated, {s['held']} held, {s['refused']} refused, {s['tracebacks']} tracebacks "
        f"({doc['wall_time_s']:.0f} s)"
    )
    return 0
