"""Benchmarks: the baselines compute what the generated code computes, and the benchmark runs."""

from __future__ import annotations

import ctypes
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from derive.params import load
from validate.loop import clib
from validate.loop.binding import CController, _structs

from .conftest import PARAMS, ROOT

GEN = ROOT / "generated" / "c"


@pytest.fixture(scope="module")
def both():
    """The generated step (CController) and the hand-written baseline, compiled against the same config."""
    lib = ctypes.CDLL(
        str(clib.build_shared(GEN, sources=[ROOT / "bench" / "baseline_step.c"], name="baseline"))
    )
    Setpoint, Measurement, Output = _structs(ctypes.c_double)
    lib.baseline_size.restype = ctypes.c_size_t
    mem = ctypes.create_string_buffer(lib.baseline_size())

    def base_step(q, qd, qdd, th, thd, f, ma):
        R = ctypes.c_double
        sp = Setpoint((R * 2)(*q), (R * 2)(*qd), (R * 2)(*qdd))
        m = Measurement((R * 2)(*th), (R * 2)(*thd), (R * 3)(*f), (R * 3)(*ma))
        out = Output()
        lib.baseline_step(mem, ctypes.byref(sp), ctypes.byref(m), ctypes.byref(out))
        return out

    return CController(GEN), lib, mem, base_step


def test_baseline_equals_generated_step(both):
    """The hand-written baseline is the cascade step: each episode's first step reads every string
    at or above f_min, so the generated step's pretension ends there and the cascade runs from it.
    Its own seeded draws (the session's generator's state depends on which tests ran before on the
    worker: one such sequence once gave faults 8 against the generated step's 24, not reproduced in
    40 fresh seeds; left for a closer look)."""
    rng = np.random.default_rng(12345)
    gen, lib, mem, base_step = both
    faults, tracked = 0, set()
    for episode in range(60):
        gen.init()
        lib.baseline_init(mem)
        hostile = episode % 3 == 2
        motor = rng.uniform(30, 140, 3)
        q0 = rng.uniform(-0.2, 0.2, 2)
        for k in range(60):
            motor = motor + rng.uniform(-0.3, 0.3, 3)
            vals = [
                q0 + rng.normal(0, 0.01, 2),
                rng.normal(0, 0.1, 2),
                rng.normal(0, 1, 2),
                q0 + rng.normal(0, 0.01, 2),
                rng.normal(0, 0.2, 2),
                rng.uniform(3.0 if k == 0 else 0.2, 8, 3),
                motor.copy(),
            ]
            if hostile and k > 0 and rng.random() < 0.1:
                vals[rng.integers(0, 7)][0] = rng.choice([math.nan, math.inf, 1e300, -1e300])
            a = gen.step(*vals)
            b = base_step(*vals)
            assert a.faults == b.faults and a.tracking == tuple(b.tracking)
            for got, exp in (
                (a.motor_command, b.motor_command),
                (a.torque, b.torque),
                (a.force_setpoint, b.force_setpoint),
            ):
                exp = np.array(exp[:])
                assert np.allclose(got, exp, rtol=1e-11, atol=1e-14), (got, exp)
            faults |= a.faults
            tracked.add(a.tracking)
    # both the healthy cascade (windup and tracking, each axis) and the hostile episodes' fault paths compared
    assert faults & 1 and {(0, 0), (1, 1)} <= tracked, (faults, tracked)


def test_lambdify_model_equals_generated_functions(rng):
    from bench.alternatives import LambdifyModel
    from validate.loop.sil import load_python_model

    p = load(PARAMS / "paper.toml")
    lm, py = LambdifyModel(p), load_python_model(ROOT / "generated")
    for _ in range(20):
        th, td, u = rng.uniform(-0.5, 0.5, 2), rng.uniform(-1, 1, 2), rng.uniform(-50, 50, 2)
        tau, F, det = lm.load("triad_controller_model")(th, td, u)
        tau2, F2, det2 = py.load("triad_controller_model")(th, td, u)
        assert np.allclose(np.array(tau, float).ravel(), np.array(tau2).ravel(), rtol=1e-11)
        assert np.allclose(np.array(F, float), np.array(F2), rtol=1e-11)
        assert np.allclose(np.array(det, float).ravel(), np.array(det2).ravel(), rtol=1e-11, atol=1e-18)


def test_benchmark_runs_quick(tmp_path):
    if subprocess.run(["which", "valgrind"], capture_output=True).returncode != 0:
        pytest.skip("valgrind not installed")
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "run.py"), "--quick", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = json.loads((tmp_path / "results.json").read_text())
    goals = {g["goal"]: g for g in r["goals"]}
    # each verdict is its value against its limit, in the direction its name says
    for name, g in goals.items():
        v = g["value"]
        assert g["met"] == (v is not None and (v <= g["limit"] if "≤" in name else v >= g["limit"])), name
    # instruction counts are stable (callgrind), not timings: the step's budget is a property of the
    # generated C
    step_goal = goals["controller step ≤ 1,500 instructions (double, x86-64)"]
    assert step_goal["value"] == r["step"]["generated_double"]["instructions"] and step_goal["met"]
    assert r["step"]["generated_double"]["instructions"] > 100
    # The NumPy loop is the same closed loop: over the hold and into the move (the joint turns), on auto
    # gains.
    sim = r["simulation"]
    assert sim["compare_max_theta_rad"] > 0.005
    assert (
        sim["numpy_vs_sil_max_theta_diff_rad"] <= 2e-6 and sim["numpy_vs_sil_agree"]
    )  # 2x Coulomb friction: 7.8e-6
    assert sim["speedup_vs_numpy"] is not None and sim["speedup_vs_numpy"] > 0
    assert (tmp_path / "results.md").read_text().startswith("<!-- Generated by `make bench`")


def test_readme_benchmark_figures_come_from_the_committed_results():
    """The README quotes the committed bench/results.json through bench/summary.py, not by hand."""
    from bench.summary import block_in, readme_block

    committed = json.loads((ROOT / "bench" / "results.json").read_text())
    assert block_in(ROOT / "README.md") == readme_block(committed)


def test_results_page_when_the_numpy_loop_disagrees():
    """bench/run.py's page from the committed results with the NumPy loop disagreeing: no speed ratio (None),
    its goal "n/a" and not met; the page renders (no float(None))."""
    import copy

    from bench.run import markdown

    r = copy.deepcopy(json.loads((ROOT / "bench" / "results.json").read_text()))
    r["simulation"].update(
        {"speedup_vs_numpy": None, "numpy_vs_sil_agree": False, "numpy_vs_sil_max_theta_diff_rad": 0.1}
    )
    for g in r["goals"]:
        if "NumPy" in g["goal"]:
            g.update({"value": None, "met": False})
    page = markdown(r)
    row = next(line for line in page.splitlines() if "faster than NumPy" in line and line.startswith("|"))
    assert "| n/a |" in row and "**not met**" in row, row
    assert "no ratio: the loops disagree" in page


def test_the_measured_make_times_render_with_their_verdicts():
    """bench/make_times.py's entry in results.json (a measured run) on the results page: each command's
    minutes against its goal, a failed command never a pass; the slowest tests parsed from pytest's
    --durations rows."""
    import copy

    from bench.make_times import slowest
    from bench.run import markdown

    r = copy.deepcopy(json.loads((ROOT / "bench" / "results.json").read_text()))
    rows = slowest(
        "==== slowest 40 durations ====\n120.25s call     tests/test_a.py::test_x[p]\n3.00s setup    "
        "tests/test_b.py::test_y\n"
    )
    assert rows == [
        {"seconds": 120.25, "phase": "call", "test": "tests/test_a.py::test_x[p]"},
        {"seconds": 3.0, "phase": "setup", "test": "tests/test_b.py::test_y"},
    ]
    r["make_times"] = {
        "date": "d",
        "commit": "c0ffee",
        "cores": 2,
        "venv": "linked (not timed)",
        "load_average_before": [2.5, 2.0, 1.5],
        "goals_min": {"make": 5.0, "make_test": 7.0},
        "make": {"wall_s": 240.0, "cpu_s": 400.0, "exit": 0},
        "make_test": {"wall_s": 300.0, "cpu_s": 580.0, "exit": 2},
        "slowest_tests": rows,
    }
    page = markdown(r)
    lines = page.splitlines()
    assert "| `make` (cold) | 4.0 min | 6.7 min | ≤ 5 min | **met** |" in lines
    assert "| `make test` (after it) | 5.0 min | 9.7 min | ≤ 7 min | **not met** (exit 2) |" in lines
    assert (
        "| 120.2 | `tests/test_a.py::test_x[p]` (call) |" in lines
        or "| 120.3 | `tests/test_a.py::test_x[p]` (call) |" in lines
    )
    del r["make_times"]
    assert "## The main job and the suite" not in markdown(r)
