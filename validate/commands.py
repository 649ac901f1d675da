"""The harness's run commands (``python -m validate run|faults|figures|feedforward``): run the
experiments against the generated C, write metrics.json, the figures and the report, print a summary."""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from derive import constants
from derive.params import load
from derive.synthesis.resolve import SynthesisError

from .experiments import fmin_study, runner
from .experiments.identify import IdentifyError, identify_run
from .experiments.scenarios import FMIN_VALUES, PAPER_FMIN_SLOPES, SCENARIOS
from .loop.plant import DriveOptions
from .report import design_figures, figures, notes
from .report import page as report

ROOT = runner.ROOT
IDENTIFICATION_LOG = "excite"  # the scenario whose log `validate identify` is scored on
AUTO = "_auto"  # a scenario's row with control.gains = "auto"


_notes = notes.harness_notes


def _write_csv_log(result, path: Path) -> dict:
    """The run as a sensor log (validate identify's CSV format): measured angles and tensions, motor angles;
    returns the identification's regressor condition number on it."""
    from .experiments.identify import identify_follower, read_log, write_run_log

    write_run_log(path, result)
    from derive.functions import build_functions

    fns = {s.name: s.function for s in build_functions(result.params)}
    return {
        "csv_log": str(path),
        "regressor_condition_number": identify_follower(result.params, fns, read_log(path))[
            "condition_number"
        ],
    }


def run_all(
    keys: list[str],
    params_override: str | None,
    out: Path,
    with_fmin: bool,
    with_figures: bool = True,
    engine: str = "compiled",
    log_dir: Path | None = None,
) -> dict:
    """The scenarios (and their _auto rows) against the plant whose joint runs on ``engine``; with
    ``log_dir``, each run's sensor log as KEY.csv (validate identify's input)."""
    out.mkdir(parents=True, exist_ok=True)
    tuned_dir = out / "tuned"
    metrics: dict = {
        "scenarios": {},
        "hold_limit_deg": runner.HOLD_LIMIT_DEG,
        "plant_engine": engine,
        "auto_gains": 'KEY_auto: the scenario\'s parameter file with control.gains = "auto" '
        "(derive/synthesis/tuning.py)",
    }
    figs: dict[str, str] = {}
    total = len(keys) + (len(FMIN_VALUES) * 2 if with_fmin else 0)
    bar = tqdm(total=total, desc="validate", unit="run", file=sys.stderr)

    def params_of(key: str) -> Path:
        sc = SCENARIOS[key]
        if params_override and sc.params == "params/paper.toml":
            return Path(params_override)
        return ROOT / sc.params

    def shown(params_file: Path) -> str:
        """A parameter file as the report names it: relative to the toolchain's data where it is one of
        them."""
        path = Path(params_file)
        return str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path)

    def record(key: str, result, params_text: str, gains_text: str = "") -> None:
        m = dict(result.metrics)
        m.update(
            {
                "title": result.scenario.title,
                "paper": result.scenario.paper,
                "params": params_text,
                "holds": runner.holds(result.metrics),
                "gains_text": gains_text,
            }
        )
        if log_dir is not None:
            log_dir.mkdir(parents=True, exist_ok=True)
            m.update(_write_csv_log(result, log_dir / f"{key}.csv"))
        metrics["scenarios"][key] = m
        if with_figures:
            p = result.params
            name = f"{key}.png"
            figures.closed_loop_figure(result, out / name, p.limits.motor_angle_max)
            figs[key] = name

    t_start = time.perf_counter()
    # Every run of the set (a scenario with its file's gains, then its _auto row), in order; the runs are
    # independent, so they go to a process per core (each builds, or finds cached, its own bundles) and
    # come back in this order.
    jobs = []
    for key in keys:
        auto_only = key not in SCENARIOS and key.endswith(AUTO)  # KEY_auto: that row alone
        base = key[: -len(AUTO)] if auto_only else key
        sc = SCENARIOS[base]
        pf = params_of(base)
        manual = load(pf).control.gains == "manual" and sc.gains_from is None
        gains = (
            ("the file's gains" if load(pf).control.gains == "manual" else "auto gains")
            if sc.gains_from is None
            else f"auto gains of {sc.gains_from}"
        )
        if not (auto_only and manual):
            jobs.append((base, sc, pf, shown(pf), gains, True))
        if manual:  # its file with control.gains = "auto" (a copy in tuned/, not a path to show)
            jobs.append(
                (
                    base + AUTO,
                    replace(sc, key=base + AUTO, title=sc.title + ", auto gains"),
                    runner.auto_params_file(pf, tuned_dir),
                    f'{shown(pf)} with control.gains = "auto"',
                    None,
                    auto_only,
                )
            )
    with runner.pool_map() as pmap:
        results = pmap(runner.run_job, [(sc, pf, engine) for _, sc, pf, _, _, _ in jobs])
        for (key, sc, pf, params_text, gains, first), result in zip(jobs, results, strict=True):
            if isinstance(result, runner.Refused):  # its synthesis found no gain set: one line, the rest runs
                metrics.setdefault("refused", {})[key] = result.reason
                print(f"warning: {key}: {result.reason}", file=sys.stderr)
                if first:
                    bar.update()
                continue
            if gains is None:
                g = result.params.control
                gains = (
                    f"auto: k_ps={g.kps:.4g}, tracking k_p={g.tracking.kp:.4g}, k_i={g.tracking.ki:.4g}, "
                    f"k_d={g.tracking.kd:.4g}"
                )
            record(key, result, params_text, gains)
            if key in (
                IDENTIFICATION_LOG,
                IDENTIFICATION_LOG + AUTO,
            ):  # the model learns its strings and payload
                # from that log (the auto row, where there is one, comes last: the gains that hold)
                try:  # at a pace the drive follows (runner.run_followed: slower when this run faulted)
                    followed = runner.run_followed(sc, pf, first=result, engine=engine)
                    metrics["identification"] = identify_run(followed, pf, tuned_dir / "identify")
                except IdentifyError as err:
                    metrics["identification"] = {"error": str(err), "log": key}
            if first:
                bar.set_postfix_str(key)
                bar.update()
        if with_fmin:
            bar.set_postfix_str("fmin_sweep")
            fmin_file = runner.auto_params_file(params_of("roll"), tuned_dir)
            try:
                sweep = fmin_study.fmin_sweep(fmin_file, tuned_dir / "fmin", progress=bar.update, map_fn=pmap)
            except SynthesisError as err:
                metrics.setdefault("refused", {})["fmin_sweep"] = str(err)
                print(f"warning: fmin_sweep: {err}", file=sys.stderr)
                with_fmin = False
    if with_fmin:
        base = params_of("roll")
        sweep["gains"] = "auto"
        metrics["fmin_sweep"] = sweep
        online = metrics["scenarios"].get("fmin_online_auto") or (
            metrics["scenarios"].get("fmin_online")
            if load(params_of("fmin_online")).control.gains == "auto"
            else None
        )
        if online:
            metrics["fmin_online"] = fmin_study.fmin_online_summary(online, sweep, load(base).string.f_min)
        if with_figures:
            figures.fmin_figure(sweep, PAPER_FMIN_SLOPES, out / "fmin_sweep.png")
            figs["fmin_sweep"] = "fmin_sweep.png"
    bar.close()
    sim = sum(m["sim_time_s"] for m in metrics["scenarios"].values())
    wall = sum(m["wall_time_s"] for m in metrics["scenarios"].values())
    metrics["totals"] = {
        "sim_time_s": sim,
        "wall_time_s": wall,
        "real_time_factor": sim / wall if wall else None,
        "harness_wall_time_s": time.perf_counter() - t_start,
    }
    page = report.write(out, metrics, figs, _notes(DriveOptions()))
    print(summary_table(metrics))
    print(
        f"wrote {page} and {out / 'metrics.json'}: {sim:.0f} s simulated in {wall:.2f} s ({sim / wall:.0f}x "
        "real time)"
        if wall
        else f"wrote {page}"
    )
    return metrics


def fault_names(bits: int) -> str:
    """The fault word as names (derive/constants.py FAULT_NAMES, bit 0 first), "none" when 0."""
    return constants.fault_names(bits, ",")


def summary_table(metrics: dict) -> str:
    """The run's results at a glance: per scenario its max error (deg), faults by name, the windup ->
    tracking switch per axis (s), and whether it held; refused auto rows with their one line."""
    rows = [f"{'scenario':<28} {'max error (deg)':>16} {'faults':<22} {'tracking at (s)':<16} held"]
    for key, m in metrics["scenarios"].items():
        err = m["max_abs_error_deg"]
        shown = "n/a" if err is None else f"{max(err):.3f}"
        switch = "/".join("-" if t is None else f"{t:.2f}" for t in m.get("tracking_switch_s", [None, None]))
        first = m.get("first_fault_s")
        faults = fault_names(m["faults"]) + ("" if first is None else f" at {first:.2f} s")
        rows.append(f"{key:<28} {shown:>16} {faults:<22} {switch:<16} {'yes' if m['holds'] else 'no'}")
    for key, reason in metrics.get("refused", {}).items():
        rows.append(f"{key:<28} refused: {reason}")
    return "\n".join(rows)


def run_faults(out: Path) -> dict:
    """``python -m validate faults``: each fault of validate.faults injected mid-run."""
    from .experiments import faults

    out.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=len(faults.CASES), desc="faults", unit="case", file=sys.stderr)
    results, gains = faults.run_all(out / "tuned", progress=bar.update)
    bar.close()
    figs = {}
    for key, r in results.items():
        log = r.pop("_log", None)
        if log is not None:
            figures.fault_figure(key, r, log, out / f"fault_{key}.png")
            figs[key] = f"fault_{key}.png"
    summary = {"gains": gains, "cases": results, "figures": figs}
    (out / "faults.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    page, _ = report.update(out, _notes(DriveOptions()))
    print(f"wrote {out / 'faults.json'} and {page}")
    return summary


def run_design(params_file: str | None, out: Path) -> dict:
    """``python -m validate figures``: the design figures of Section V for a parameter file."""
    from .experiments import design

    pf = Path(params_file) if params_file else ROOT / "params" / "paper.toml"
    out.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=6, desc="design figures", unit="step", file=sys.stderr)
    numbers, data = design.analyse(pf, out / "tuned" / "design")
    bar.update()
    base = data["base"]
    made = {
        "design_fig3": design_figures.fig3_string_length(base, data["l_min"], out / "design_fig3.png"),
        "design_fig5": design_figures.fig5_lambda_surfaces(base, out / "design_fig5.png"),
        "design_fig21": design_figures.fig21_comparison(
            base, numbers, data["p_max"], out / "design_fig21.png"
        ),
        "design_fig23": design_figures.fig23_radius(
            data["radii"], data["lambda_range"], out / "design_fig23.png", design.FIG23_RANGE
        ),
        "design_fig24": design_figures.fig24_window(
            [base, data["radii"][0.005]],
            [numbers["stroke_windows"], numbers["stroke_windows_r_0.005"]],
            data["p_max"],
            out / "design_fig24.png",
        ),
    }
    bar.update(5)
    bar.close()

    def add(metrics: dict) -> None:
        metrics.update({k: numbers[k] for k in ("lambda_range", "crossover", "l_min_ratio")})
        metrics["design"] = {
            k: v for k, v in numbers.items() if k not in ("lambda_range", "crossover", "l_min_ratio")
        }

    page, metrics = report.update(out, _notes(DriveOptions()), add)
    print(f"wrote {len(made)} design figures, {out / 'metrics.json'} and {page}")
    return metrics


def run_feedforward(out: Path) -> dict:
    """``python -m validate feedforward``: the paper's cascade against the feedforward cascade."""
    from .experiments import feedforward_study as feedforward

    out.mkdir(parents=True, exist_ok=True)
    keys = feedforward.tracking_scenarios()
    bar = tqdm(
        total=len(keys) * len(feedforward.CONDITIONS), desc="feedforward", unit="pair", file=sys.stderr
    )
    result, comparisons = feedforward.run_all(out / "tuned", keys, progress=bar.update)
    bar.close()
    names = [figures.feedforward_bars(result["rows"], out / "feedforward_errors.png").name]
    for key, cond in (
        ("both", "mismatch_plus"),
        ("chirp_roll", "mismatch_minus"),
        ("mass_plus300", "mismatch_plus"),
    ):
        if (key, cond) in comparisons:
            names.append(
                figures.feedforward_traces(
                    comparisons[(key, cond)], out / f"feedforward_{key}_{cond}.png"
                ).name
            )
    result["figures"] = names
    (out / "feedforward.json").write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    page, _ = report.update(out, _notes(DriveOptions()))
    v = result["verdicts"]
    print(
        f"wrote {out / 'feedforward.json'} and {page}: worst improvement with noise and mismatch "
        f"{v['worst_noisy_improvement']['factor']:.2f}x ({v['worst_noisy_improvement']['scenario']}, "
        f"{v['worst_noisy_improvement']['condition']}), 10x goal "
        f"{'met' if v['goal_10x_met'] else 'not met'}, never worse: {v['never_worse']}, new faults: "
        f"{v['new_faults'] or 'none'}; with the adaptation: worst {v['adapt_worst_noisy_deg']:.3f} deg with "
        f"noise and mismatch, 0.1 deg goal {'met' if v['adapt_goal_met'] else 'not met'}"
    )
    return result
