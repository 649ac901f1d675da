"""`make bench`: the generated code and the pipeline against the alternatives a user would
pick, measured side by side in one run; writes bench/results.json and bench/results.md.

Wall-clock figures on a shared 2-core machine are noisy: they are medians of repeated
runs; every ratio and goal uses valgrind's callgrind instruction counts, which are
deterministic.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BUILD = ROOT / "build" / "bench"
sys.path.insert(0, str(ROOT))

from bench.generate_time import measure as generate_times  # noqa: E402
from derive.codegen.config import CodegenConfig  # noqa: E402
from derive.generate import generate  # noqa: E402
from derive.params import load  # noqa: E402
from derive.targets.bundle.footprint import measure as footprint  # noqa: E402

MODEL_FUNCTIONS = (
    "triad_lambda",
    "triad_jacobian",
    "triad_mass",
    "triad_coriolis",
    "triad_gravity",
    "triad_inverse_dynamics",
    "triad_force_matrix",
    "triad_controller_model",
    "triad_cascade",
    "triad_feedforward_col1",
    "triad_forward_dynamics",
    "triad_plant",
    "tsa_string_length",
    "tsa_transmission",
)
FUSION_FUNCTIONS = (
    "triad_controller_model",
    "triad_lambda",
    "tsa_string_length",
    "triad_cascade",
)  # the quick run's
GOALS = {
    "step_vs_baseline": 1.0,
    "step_instructions": 1500,
    "generate_cold_s": 5.0,
    "generate_warm_s": 0.5,
    # issue 33's: the step below the hand-written one, the float build with it, generation from scratch
    "step_instructions_33": 1000,
    "step_vs_baseline_33": 0.84,
    "float_step_instructions_33": 880,
    "adapt_step_ratio_33": 1.8,
    "generate_scratch_auto_s": 8.0,
    "real_time_factor": 1000.0,
    "speedup_vs_numpy": 100.0,
    "float_text_bytes": 16 * 1024,
    "stack_bytes": 1024,
    "feedforward_step_ratio": 1.3,
    "mujoco_real_time_factor": 50.0,
    "arm_real_time_factor": 600.0,
    "adapt_step_ratio": 2.0,
    "observer_instructions": 250.0,
    "montecarlo_10000_s": 600.0,
    "montecarlo_per_sample_ratio": 2.0,
}


NUMPY_STEPS_QUICK = 1600  # 1 s hold at 1 kHz, then 0.6 s of the move
NUMPY_STEPS = 4000
NUMPY_AGREEMENT_RAD = (
    2e-6  # the two loops are the same loop when their angles agree to this (measured: 7.8e-7)
)


_MODEL_OBJECTS: dict[Path, Path] = {}


def _model_object(src: Path) -> Path:
    """src (a CasADi model file, which reads none of the bundle's TSA_* switches) compiled once per run
    with the drivers' flags: the drivers of one bundle link the same object."""
    if src not in _MODEL_OBJECTS:
        obj = BUILD / "obj" / f"{len(_MODEL_OBJECTS)}-{src.stem}.o"
        obj.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run(
            ["gcc", "-O2", "-std=c99", "-I", str(src.parent), "-c", str(src), "-o", str(obj)], check=True
        )
        _MODEL_OBJECTS[src] = obj
    return _MODEL_OBJECTS[src]


def build_driver(c_dir: Path, name: str, baseline: bool, defines: tuple[str, ...] = ()) -> Path:
    BUILD.mkdir(parents=True, exist_ok=True)
    exe = BUILD / name
    host = c_dir.parent / "plant"
    srcs = [
        ROOT / "bench" / "bench_step.c",
        c_dir / "tsa_controller.c",
        _model_object(c_dir / "triad_model.c"),
        _model_object(host / "triad_host_model.c"),
    ]
    flags = ["-O2", "-std=c99", "-I", str(c_dir), "-I", str(host), *(f"-D{d}" for d in defines)]
    if baseline:
        srcs.append(ROOT / "bench" / "baseline_step.c")
        flags.append("-DWITH_BASELINE")
    subprocess.run(["gcc", *flags, *map(str, srcs), "-lm", "-o", str(exe)], check=True)
    return exe


def time_ns(exe: Path, target: str, reps: int, calls: int) -> float:
    out = subprocess.run(
        [str(exe), "time", target, str(reps), str(calls)], capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip())


def _callgrind(args: list[str], out_file: str = "/dev/null") -> int:
    proc = subprocess.run(
        ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out_file}", *args],
        capture_output=True,
        text=True,
        check=True,
    )
    return int(re.search(r"Collected : (\d+)", proc.stderr).group(1))


def instructions(exe: Path, target: str, calls: int) -> float:
    """Instructions per call in steady state: the difference of two runs (2 calls and calls) divided by
    calls, so that what runs once (set-up, the dynamic linker's first resolution of a library call)
    cancels."""
    return (
        _callgrind([str(exe), "count", target, str(2 * calls)])
        - _callgrind([str(exe), "count", target, str(calls)])
    ) / calls


def _self_costs(exe: Path, target: str, calls: int) -> dict[str, int]:
    out = BUILD / f"cg-{target}-{calls}.out"
    _callgrind([str(exe), "count", target, str(calls)], str(out))
    text = subprocess.run(["callgrind_annotate", str(out)], capture_output=True, text=True).stdout
    rows: dict[str, int] = {}
    for line in text.splitlines():
        m = re.match(r"\s*([\d,]+) \([\s\d.]+%\)\s+(\S+)", line)
        if m and ":" in m.group(2):
            fn = m.group(2).split(":")[-1]
            rows[fn] = rows.get(fn, 0) + int(m.group(1).replace(",", ""))
    return rows


def breakdown(exe: Path, target: str, calls: int) -> dict[str, float]:
    """Where one call's instructions go, per function (self cost; the difference of a run
    with 2 ``calls`` calls and one with ``calls``, so start-up and first calls are not counted)."""
    a, b = _self_costs(exe, target, 2 * calls), _self_costs(exe, target, calls)
    rows = {fn: (a.get(fn, 0) - b.get(fn, 0)) / calls for fn in a}
    keep = {k: v for k, v in rows.items() if v >= 1.0 and k not in ("main", "run_steps", "run_model")}
    return dict(sorted(keep.items(), key=lambda kv: -kv[1]))


def python_step_times(reps: int) -> dict[str, float]:
    """One controller step evaluated from Python: the reference cascade on CasADi's virtual
    machine (the generated serialized functions) and on sympy.lambdify + NumPy."""
    from bench.alternatives import LambdifyModel
    from validate.loop.reference import ReferenceController
    from validate.loop.sil import load_python_model

    p = load(ROOT / "params" / "paper.toml")
    ctrls = {
        "casadi_vm": ReferenceController(p, load_python_model(ROOT / "generated")),
        "sympy_lambdify": ReferenceController(p, LambdifyModel(p)),
    }
    out = {}
    for name, c in ctrls.items():
        args = ([0.0, 0.0], [0, 0], [0, 0], [0.01, 0.01], [0.1, 0.05], [3.1, 3.4, 3.2], [78.0, 79.0, 77.0])
        c.init()
        c.step(*args)
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            for _ in range(50):
                c.step(*args)
            times.append((time.perf_counter() - t0) / 50 * 1e9)
        out[name] = statistics.median(times)
    return out


def simulation(quick: bool) -> dict:
    """The validation scenario set's real-time factor, and the same closed loop in NumPy."""
    from bench.alternatives import LambdifyModel, numpy_closed_loop
    from validate.experiments import runner
    from validate.experiments.scenarios import SCENARIOS
    from validate.loop.plant import PlantConfig
    from validate.loop.reference import ReferenceController

    if quick:
        keys = ["both"]
        m = runner.run(SCENARIOS["both"]).metrics
        sim, wall = m["sim_time_s"], m["wall_time_s"]
    else:  # the validation set as `make validate` runs it: the paper's gains and the tuned runs
        import tempfile

        from validate.__main__ import run_all

        with tempfile.TemporaryDirectory() as tmp:
            metrics = run_all(list(SCENARIOS), None, Path(tmp), with_fmin=False, with_figures=False)
        keys = list(metrics["scenarios"])
        sim, wall = metrics["totals"]["sim_time_s"], metrics["totals"]["wall_time_s"]
    # The same closed loop twice, on a loop that holds (auto gains: with the printed ones it diverges,
    # and two diverging loops amplify rounding), over the hold and into the move.
    sc = SCENARIOS["both"]
    pf = runner.auto_params_file(ROOT / sc.params, BUILD / "tuned")
    p, out = runner.bundle_for(pf)
    q, qd, qdd = (a[: NUMPY_STEPS_QUICK if quick else NUMPY_STEPS] for a in sc.setpoints(p.control.rate))
    lam = np.array(runner.load_python_model(out).load("triad_lambda")([0.0, 0.0])).ravel()
    ts0 = runner.wound_motor_angles(p, lam)
    lm = LambdifyModel(p)
    ref = ReferenceController(p, lm)
    t0 = time.perf_counter()
    r = runner.run(sc, pf, setpoints=(q, qd, qdd))
    sil_wall = time.perf_counter() - t0
    substeps = r.metrics["substeps"]
    t0 = time.perf_counter()
    theta_np = numpy_closed_loop(PlantConfig(p), lm, ref, q, qd, qdd, substeps, ts0)
    np_wall = time.perf_counter() - t0
    # The same loop with MuJoCo as the joint's engine (validate run --plant mujoco), whole scenario.
    full_c, full_m = runner.run(sc, pf), runner.run(sc, pf, engine="mujoco")
    mujoco_fig = {
        "seconds": full_m.metrics["sim_time_s"],
        "rtf": full_m.metrics["real_time_factor"],
        "compiled_rtf": full_c.metrics["real_time_factor"],
        "max_theta_diff_rad": float(
            np.max(np.abs(full_m.log.stack("theta", 2) - full_c.log.stack("theta", 2)))
        ),
    }
    agree = float(np.max(np.abs(theta_np - r.log.stack("theta", 2))))
    moved = float(np.max(np.abs(r.log.stack("theta", 2))))
    seconds = len(q) * p.control.dt
    same = agree <= NUMPY_AGREEMENT_RAD
    return {
        "scenarios": keys,
        "sim_time_s": sim,
        "wall_time_s": wall,
        "real_time_factor": sim / wall,
        "compare_seconds": seconds,
        "compare_params": pf.name,
        "sil_rtf_same_run": seconds / r.metrics["wall_time_s"],
        "numpy_rtf": seconds / np_wall,
        # a speed ratio only between loops that agree
        "speedup_vs_numpy": (seconds / r.metrics["wall_time_s"]) / (seconds / np_wall) if same else None,
        "numpy_vs_sil_max_theta_diff_rad": agree,
        "numpy_vs_sil_agree": same,
        "compare_max_theta_rad": moved,
        "sil_call_wall_s": sil_wall,
        "mujoco": mujoco_fig,
    }


ARM_PERIODS_SCRIPT = """
import sys
from validate.experiments import chain
from validate.loop.chain import ChainLoop
c, out = chain.chain_outputs(sys.argv[1])
loop = ChainLoop(out, chain=c)
p0 = loop.rest_tip()
p, pd, pdd = chain.circle(p0, c.rate, float(p0[2] - c.segments[0].geometry.l1))
n = int(sys.argv[2])
loop.run(p[:n], pd[:n], pdd[:n])
"""
ARM_PERIODS = (2000, 12000)
ARM_REPEATS = 5


def arm_period_instructions(params_file: Path) -> float:
    """The arm loop's instructions per segment period (callgrind): the whole process for two run lengths
    (ARM_PERIODS), differenced, so start-up, generation and the Python around chain_run cancel out."""
    from validate.experiments.chain import chain_outputs

    chain_outputs(params_file)  # generated outside valgrind
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONHASHSEED": "0"}  # the same Python work in both runs
    counts = []
    for n in ARM_PERIODS:
        proc = subprocess.run(
            [
                "valgrind",
                "--tool=callgrind",
                "--callgrind-out-file=/dev/null",
                sys.executable,
                "-c",
                ARM_PERIODS_SCRIPT,
                str(params_file),
                str(n),
            ],
            capture_output=True,
            text=True,
            check=True,
            env=env,
            cwd=ROOT,
        )
        counts.append(int(re.search(r"Collected : (\d+)", proc.stderr).group(1)))
    return (counts[1] - counts[0]) / (ARM_PERIODS[1] - ARM_PERIODS[0])


def arm(cg_calls: int, quick: bool = False) -> dict:
    """The default arm (params/arm3.toml): the primary controller's step in instructions, and the
    closed loop's real-time factor (validate chain, with the coupling torques)."""
    from derive.codegen.toolchain import STRICT
    from validate.experiments import chain

    _, out = chain.chain_outputs(ROOT / "params" / "arm3.toml")
    exe = BUILD / "bench_primary"
    BUILD.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        [
            "gcc",
            *STRICT,
            "-O2",
            "-I",
            str(out / "primary"),
            str(ROOT / "bench" / "bench_primary.c"),
            str(out / "primary" / "arm_primary.c"),
            str(out / "primary" / "arm_model.c"),
            "-lm",
            "-o",
            str(exe),
        ],
        check=True,
    )
    per_step = (
        _callgrind([str(exe), "count", str(cg_calls)]) - _callgrind([str(exe), "count", "0"])
    ) / cg_calls
    runs = [chain.run(ROOT / "params" / "arm3.toml") for _ in range(ARM_REPEATS)]
    m = runs[0].metrics
    return {
        "primary_step_instructions": per_step,
        "segments": m["segments"],
        "primary_rate_hz": m["primary_rate_hz"],
        "rate_hz": m["rate_hz"],
        "substeps": m["substeps"],
        # two Python processes under valgrind (about 40 s each): not in the suite's quick run
        "period_instructions": None if quick else arm_period_instructions(ROOT / "params" / "arm3.toml"),
        "real_time_factor": float(np.median([r.metrics["real_time_factor"] for r in runs])),
        "tip_max_error_mm": m["tip_max_error_mm"],
        "joint_max_error_deg": m["joint_max_error_deg"],
        "faults": m["faults"],
    }


def montecarlo_speed(samples: int) -> dict:
    """validate montecarlo on `both` (auto gains) on the default 2-worker LocalCluster: wall time, the
    projection to 10,000 samples, and the per-sample cost against one compiled loop run of `both`."""
    import time

    from validate.experiments import montecarlo as mc
    from validate.experiments import runner
    from validate.experiments.scenarios import SCENARIOS

    pf = ROOT / "params" / "paper.toml"
    doc = mc.montecarlo(pf, "both", samples, seed=1, configs=("auto",))
    one = []
    af = mc.config_file(pf, "auto", ROOT / "build" / "validate" / "montecarlo")
    for _ in range(5):
        t0 = time.perf_counter()
        runner.run(SCENARIOS["both"], af)
        one.append(time.perf_counter() - t0)
    per_sample = doc["wall_time_s"] * 2 / samples  # two workers: core-seconds per sample
    return {
        "samples": samples,
        "wall_time_s": doc["wall_time_s"],
        "projected_10000_s": doc["wall_time_s"] * 10000 / samples,
        "core_s_per_sample": per_sample,
        "one_run_s": float(np.median(one)),
        "per_sample_vs_one_run": per_sample / float(np.median(one)),
    }


def run(quick: bool) -> dict:
    reps, calls, cg_calls = (3, 2000, 200) if quick else (21, 200000, 2000)
    gen = ROOT / "generated" / "c"
    float_out = BUILD / "gen-float"
    generate(load(ROOT / "params" / "paper.toml"), float_out, CodegenConfig("float"))
    exe_d = build_driver(gen, "bench_double", baseline=True)
    exe_f = build_driver(float_out / "c", "bench_float", baseline=False)
    exe_ff = build_driver(gen, "bench_double_ff", baseline=False, defines=("TSA_FEEDFORWARD=1",))
    exe_ad = build_driver(gen, "bench_double_adapt", baseline=False, defines=("TSA_ADAPT=1",))
    exe_ob = build_driver(gen, "bench_double_observer", baseline=False, defines=("TSA_OBSERVER=1",))
    res: dict = {
        "machine": {
            "python": platform.python_version(),
            "cpu": platform.processor() or platform.machine(),
            "gcc": subprocess.run(["gcc", "-dumpversion"], capture_output=True, text=True).stdout.strip(),
        },
        "quick": quick,
        "date": datetime.date.today().isoformat(),
    }
    step = {}
    for label, exe, target in (
        ("generated_double", exe_d, "step"),
        ("baseline_double", exe_d, "baseline"),
        ("generated_float", exe_f, "step"),
        ("generated_double_feedforward", exe_ff, "step"),
        ("generated_double_adapt", exe_ad, "step"),
        ("generated_double_observer", exe_ob, "step"),
    ):
        step[label] = {
            "ns": time_ns(exe, target, reps, calls),
            "instructions": instructions(exe, target, cg_calls),
        }
    step["python"] = {k: {"ns": v} for k, v in python_step_times(reps).items()}
    res["step"] = step
    res["step_breakdown"] = breakdown(exe_d, "step", cg_calls)
    res["step_breakdown_feedforward"] = breakdown(exe_ff, "step", cg_calls)
    res["model_functions"] = {
        f: {"ns": time_ns(exe_d, f, reps, calls // 2), "instructions": instructions(exe_d, f, cg_calls)}
        for f in (FUSION_FUNCTIONS if quick else MODEL_FUNCTIONS)
    }
    mf = res["model_functions"]
    separate = (
        mf["triad_controller_model"]["instructions"]
        + mf["triad_lambda"]["instructions"]
        + 3 * mf["tsa_string_length"]["instructions"]
    )
    res["fusion"] = {
        "separate_calls_instructions": separate,
        "fused_instructions": mf["triad_cascade"]["instructions"],
        "saved_instructions": separate - mf["triad_cascade"]["instructions"],
    }
    cold, warm = generate_times(1 if quick else 3)
    # From scratch moves the shared caches aside: not in the quick run (the suite runs it beside other tests).
    scratch = None if quick else generate_times(5, "params/paper_auto.toml", from_scratch=True)[0]
    res["generate"] = {"cold_s": cold, "warm_s": warm, "scratch_auto_s": scratch}
    res["simulation"] = simulation(quick)
    res["arm"] = arm(cg_calls, quick)
    res["montecarlo"] = montecarlo_speed(40 if quick else 2000)
    fp = footprint(float_out / "c")
    res["footprint_float_m4"] = {
        k: getattr(fp, k)
        for k in (
            "available",
            "compiler",
            "text",
            "data",
            "bss",
            "text_with_libm",
            "data_with_libm",
            "bss_with_libm",
            "state_bytes",
            "stack",
            "stack_path",
            "external_calls",
            "heap_symbols",
            "reason",
        )
    }
    g = step["generated_double"]["instructions"], step["baseline_double"]["instructions"]
    verdicts = [
        (
            "controller step ≤ 1.0× the hand-written baseline's instructions",
            g[0] / g[1],
            GOALS["step_vs_baseline"],
            "≤",
        ),
        ("controller step ≤ 1,500 instructions (double, x86-64)", g[0], GOALS["step_instructions"], "≤"),
        (
            "feedforward step ≤ 1.3× the cascade's instructions (TSA_FEEDFORWARD=1)",
            step["generated_double_feedforward"]["instructions"] / g[0],
            GOALS["feedforward_step_ratio"],
            "≤",
        ),
        (
            "adaptation step ≤ 2× the plain step's instructions (TSA_ADAPT=1)",
            step["generated_double_adapt"]["instructions"] / g[0],
            GOALS["adapt_step_ratio"],
            "≤",
        ),
        (
            "external-torque observer ≤ 250 instructions per step (TSA_OBSERVER=1 minus the plain step)",
            step["generated_double_observer"]["instructions"] - g[0],
            GOALS["observer_instructions"],
            "≤",
        ),
        ("make generate cold ≤ 5 s", cold, GOALS["generate_cold_s"], "≤"),
        ("make generate warm ≤ 0.5 s", warm, GOALS["generate_warm_s"], "≤"),
        (
            "make generate from scratch on params/paper_auto.toml (synthesis included) ≤ 8 s",
            scratch,
            GOALS["generate_scratch_auto_s"],
            "≤",
        ),
        ("controller step ≤ 1,000 instructions (issue 33)", g[0], GOALS["step_instructions_33"], "≤"),
        (
            "controller step ≤ 0.84× the hand-written baseline's instructions (issue 33)",
            g[0] / g[1],
            GOALS["step_vs_baseline_33"],
            "≤",
        ),
        (
            "float controller step ≤ 880 instructions (issue 33)",
            step["generated_float"]["instructions"],
            GOALS["float_step_instructions_33"],
            "≤",
        ),
        (
            "adaptation step ≤ 1.8× the plain step's instructions (issue 33)",
            step["generated_double_adapt"]["instructions"] / g[0],
            GOALS["adapt_step_ratio_33"],
            "≤",
        ),
        (
            "closed loop ≥ 1000× real time",
            res["simulation"]["real_time_factor"],
            GOALS["real_time_factor"],
            "≥",
        ),
        (
            "closed loop ≥ 100× faster than NumPy",
            res["simulation"]["speedup_vs_numpy"],
            GOALS["speedup_vs_numpy"],
            "≥",
        ),
        (
            "MuJoCo-plant loop ≥ 50× real time",
            res["simulation"]["mujoco"]["rtf"],
            GOALS["mujoco_real_time_factor"],
            "≥",
        ),
        (
            "arm loop (3 segments + primary at 200 Hz) ≥ 600× real time, with its tracking goals met and "
            "fault-free",
            res["arm"]["real_time_factor"]
            if (
                res["arm"]["tip_max_error_mm"] <= 1.0
                and res["arm"]["joint_max_error_deg"] <= 0.5
                and not any(res["arm"]["faults"])
            )
            else 0.0,
            GOALS["arm_real_time_factor"],
            "≥",
        ),
        (
            "Monte Carlo: 10,000 samples of both ≤ 10 min (2 workers, projected)",
            res["montecarlo"]["projected_10000_s"],
            GOALS["montecarlo_10000_s"],
            "≤",
        ),
        (
            "Monte Carlo: per-sample cost ≤ 2× one compiled run",
            res["montecarlo"]["per_sample_vs_one_run"],
            GOALS["montecarlo_per_sample_ratio"],
            "≤",
        ),
    ]
    if fp.available:
        verdicts += [
            ("float bundle ≤ 16 KiB .text (with libm)", fp.text_with_libm, GOALS["float_text_bytes"], "≤"),
            ("float bundle ≤ 1 KiB stack (bundle frames)", fp.stack, GOALS["stack_bytes"], "≤"),
            ("float bundle: no heap", len(fp.heap_symbols), 0, "≤"),
        ]
    res["goals"] = [
        {
            "goal": name,
            "value": v,
            "limit": lim,
            "met": bool(v is not None and (v <= lim if op == "≤" else v >= lim)),
        }
        for name, v, lim, op in verdicts
    ]
    return res


def _f(x, d=1):
    return "n/a" if x is None else (f"{x:,.{d}f}" if isinstance(x, float) else f"{x:,}")


def markdown(r: dict) -> str:
    s, mf = r["step"], r["model_functions"]
    L = [
        "<!-- Generated by `make bench` (bench/run.py): do not edit. -->",
        "# Benchmarks",
        "",
        f"Machine: {r['machine']['cpu']}, gcc {r['machine']['gcc']}, Python {r['machine']['python']}. Times "
        "are medians of repeated runs on a shared 2-core machine (noisy); instruction counts are from "
        "`valgrind --tool=callgrind` (deterministic; per call in steady state: runs of 2N and N calls "
        "differenced) and are what every ratio and goal uses."
        + (" **Quick run (tiny repetition counts).**" if r["quick"] else ""),
        "",
        "## Goals",
        "",
        "| goal | value | limit | verdict |",
        "|---|---|---|---|",
    ]
    for g in r["goals"]:
        value = None if g["value"] is None else float(g["value"])  # None: no figure (loops that disagree)
        L.append(
            f"| {g['goal']} | {_f(value, 3)} | {float(g['limit']):,.6g} | "
            f"{'**met**' if g['met'] else '**not met**'} |"
        )
    L += [
        "",
        "## One controller step (both axes tracking, gcc -O2)",
        "",
        "| implementation | ns per step | instructions per step | vs generated |",
        "|---|---|---|---|",
    ]
    gi = s["generated_double"]["instructions"]
    for label, name in (
        ("generated_double", "generated C, double"),
        ("baseline_double", "hand-written C, double"),
        ("generated_float", "generated C, float"),
        ("generated_double_feedforward", "generated C, double, with the feedforward"),
        ("generated_double_adapt", "generated C, double, with the adaptation"),
    ):
        if label not in s:
            continue
        L.append(
            f"| {name} | {_f(s[label]['ns'])} | {_f(s[label]['instructions'], 0)} | "
            f"{s[label]['instructions'] / gi:.3f}× |"
        )
    for k, v in s["python"].items():
        L.append(
            f"| Python reference cascade on {k.replace('_', ' ')} | {_f(v['ns'], 0)} | – | "
            f"{v['ns'] / s['generated_double']['ns']:,.0f}× slower |"
        )
    L += [
        "",
        "Where the generated step's instructions go (per step):",
        "",
        "| function | instructions |",
        "|---|---|",
    ]
    for fn, n in r["step_breakdown"].items():
        L.append(f"| `{fn}` | {n:,.0f} |")
    L += [
        "",
        "With the feedforward (`TSA_FEEDFORWARD=1`): the model along the setpoint for the selected column "
        "(`triad_feedforward_col*`, sin/cos as polynomials) is a second model evaluation:",
        "",
        "| function | instructions |",
        "|---|---|",
    ]
    for fn, n in r["step_breakdown_feedforward"].items():
        L.append(f"| `{fn}` | {n:,.0f} |")
    fu = r["fusion"]
    L += [
        "",
        "Fusing C2, C3 and the fault checks' model tensions into one CSE'd CasADi function "
        f"(`triad_cascade`, {fu['fused_instructions']:,.0f} instructions) instead of calling "
        "`triad_controller_model`, `triad_lambda` and `tsa_string_length` ×3 "
        f"({fu['separate_calls_instructions']:,.0f}) saves {fu['saved_instructions']:,.0f} instructions per "
        "step: the joint angles' sin/cos and the string lengths are computed once. No allocation anywhere, "
        "and no libm trigonometry: the measured angles' sin and cos are polynomials equal to libm's to "
        "rounding on the joint's range (derive/model/trig.py).",
        "",
        "## Model functions (double)",
        "",
        "| function | ns per call | instructions per call |",
        "|---|---|---|",
    ]
    for f, v in mf.items():
        L.append(f"| `{f}` | {_f(v['ns'])} | {_f(v['instructions'], 0)} |")
    g = r["generate"]
    sim = r["simulation"]
    L += [
        "",
        "## Generation",
        "",
        f"`make generate`: cold {g['cold_s']:.2f} s (bytecode caches removed), warm {g['warm_s']:.3f} s "
        "(nothing changed: a no-op). From scratch on `params/paper_auto.toml` (the derived functions' and "
        "the synthesis's caches empty too, as on a fresh clone: the gains are searched again): "
        + ("not measured (--quick)." if g.get("scratch_auto_s") is None else f"{g['scratch_auto_s']:.2f} s."),
        "",
        "## Simulation",
        "",
        f"Validation scenario set ({len(sim['scenarios'])} runs: the scenarios and their tuned runs, "
        f"{sim['sim_time_s']:.0f} s simulated): {sim['wall_time_s']:.2f} s of closed-loop wall time, "
        f"**{sim['real_time_factor']:,.0f}× real time** on one core.",
        "",
        f"Same closed loop, {sim['compare_seconds']:g} s of the both-axes scenario: compiled SIL "
        f"{sim['sil_rtf_same_run']:,.0f}× real time, plain NumPy loop (sympy.lambdify model, Python plant "
        f"and controller) {sim['numpy_rtf']:.2f}× real time: **"
        + (
            f"{sim['speedup_vs_numpy']:,.0f}× faster"
            if sim["numpy_vs_sil_agree"]
            else "no ratio: the loops disagree"
        )
        + f"**; the two trajectories (up to {sim['compare_max_theta_rad']:.3f} rad) agree to "
        f"{sim['numpy_vs_sil_max_theta_diff_rad']:.1e} rad (same loop when ≤ {NUMPY_AGREEMENT_RAD:g} rad).",
        "",
        f"With MuJoCo as the joint's engine (`validate run --plant mujoco`), {sim['mujoco']['seconds']:g} s "
        f"of the both-axes scenario on auto gains: {sim['mujoco']['rtf']:,.0f}× real time against the "
        f"compiled plant's {sim['mujoco']['compiled_rtf']:,.0f}×, the trajectories equal to "
        f"{sim['mujoco']['max_theta_diff_rad']:.1e} rad.",
        "",
    ]
    if "arm" in r:
        a = r["arm"]
        L += [
            "## Multi-segment arm",
            "",
            f"The default arm (`params/arm3.toml`, {a['segments']} segments): the primary controller's step "
            "(`arm_primary_step_tip`: tip, tip Jacobian, the 3 × 3 damped least squares, the coupling "
            f"torques) **{a['primary_step_instructions']:,.0f} instructions** (double, x86-64), run at "
            f"{a['primary_rate_hz']:g} Hz (`chain.primary_rate`) against the segments' {a['rate_hz']:g} Hz; "
            f"the closed loop (every segment bundle, the primary, the chain plant at {a['substeps']} step(s) "
            f"per period) **{_f(a['period_instructions'], 0)} instructions per segment period** (callgrind, "
            f"the process at {ARM_PERIODS[0]:,} and {ARM_PERIODS[1]:,} periods differenced) and "
            f"**{a['real_time_factor']:,.0f}× real time** on one core (median of {ARM_REPEATS}; tip max "
            f"{a['tip_max_error_mm']:.3f} mm, joints max {a['joint_max_error_deg']:.3f}°).",
            "",
        ]
    fp = r["footprint_float_m4"]
    L += ["## Firmware footprint (float bundle, Cortex-M4F)", ""]
    if fp["available"]:
        L += [
            f"arm-none-eabi-gcc {fp['compiler']}, -O2, linked with --gc-sections from the API:",
            "",
            "| | .text | .data | .bss |",
            "|---|---|---|---|",
            f"| bundle alone | {fp['text']:,} B | {fp['data']} B | {fp['bss']} B |",
            f"| with newlib-nano libm + libgcc | {fp['text_with_libm']:,} B | {fp['data_with_libm']} B | "
            f"{fp['bss_with_libm']} B |",
            "",
            f"`sizeof(tsa_controller)` = {fp['state_bytes']} B; worst-case stack {fp['stack']} B "
            f"({' → '.join(fp['stack_path'])}) plus the library calls ({', '.join(fp['external_calls'])}); "
            f"heap: {'none' if not fp['heap_symbols'] else ', '.join(fp['heap_symbols'])}.",
        ]
    else:
        L.append(f"Not measured: {fp['reason']}.")
    if "make_times" in r:
        L += ["", *make_times_section(r["make_times"])]
    L += ["", "Not compared: a MATLAB/Simulink pipeline (not available on this machine).", ""]
    return "\n".join(L)


def make_times_section(m: dict) -> list[str]:
    """bench/make_times.py's measured run: cold `make` on a fresh clone and `make test` after it."""
    L = [
        "## The main job and the suite",
        "",
        f"Measured by `bench/make_times.py` on {m['date']} at {m['commit']} ({m['cores']} cores, shared: "
        f"load average {m['load_average_before'][0]:.1f} at the start), in a fresh clone (no build/ caches; "
        f"virtual environment {m['venv']}):",
        "",
        "| command | wall | CPU (user + system) | goal | verdict |",
        "|---|---|---|---|---|",
    ]
    for key, label in (("make", "`make` (cold)"), ("make_test", "`make test` (after it)")):
        c, goal = m[key], m["goals_min"][key]
        ok = c["exit"] == 0 and c["wall_s"] <= goal * 60
        failed = "" if c["exit"] == 0 else f" (exit {c['exit']})"
        L.append(
            f"| {label} | {c['wall_s'] / 60:.1f} min | {c['cpu_s'] / 60:.1f} min | ≤ {goal:g} min | "
            f"{'**met**' if ok else '**not met**'}{failed} |"
        )
    if m.get("note"):
        L += ["", m["note"]]
    if m.get("slowest_tests"):
        L += ["", "The suite's slowest tests in that run:", "", "| s | test |", "|---|---|"]
        L += [f"| {t['seconds']:.1f} | `{t['test']}` ({t['phase']}) |" for t in m["slowest_tests"]]
    return L


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny repetition counts (for the test suite)")
    ap.add_argument("--out", default=str(ROOT / "bench"))
    args = ap.parse_args()
    if shutil.which("valgrind") is None:
        sys.exit("error: valgrind not found: apt-get install valgrind")
    r = run(args.quick)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    previous = out / "results.json"
    if previous.exists() and "make_times" in (kept := json.loads(previous.read_text())):
        r["make_times"] = kept["make_times"]  # bench/make_times.py's measured run, not redone here
    (out / "results.json").write_text(json.dumps(r, indent=2) + "\n")
    (out / "results.md").write_text(markdown(r))
    for g in r["goals"]:
        value = "n/a" if g["value"] is None else f"{g['value']:.3f}"
        print(f"{'MET    ' if g['met'] else 'NOT MET'}  {g['goal']}: {value} (limit {g['limit']})")
    print(f"wrote {out / 'results.md'} and {out / 'results.json'}")
    if not args.quick and out.resolve() == (ROOT / "bench").resolve():
        from bench.summary import update_readme

        update_readme(ROOT / "README.md", out / "results.json")
        print("updated the benchmark block of README.md")
        from validate.results import sync  # the docs' figures marked <!--@bench.…-->

        for page in sync():
            print(f"rewrote the figures of {page.relative_to(ROOT)} from bench/results.json")


if __name__ == "__main__":
    main()
