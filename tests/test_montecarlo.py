"""Monte Carlo on Dask (validate/experiments/montecarlo.py): the parametric plant against the
per-file generated plant, sampling that depends on (seed, i) alone, and the same results from a
real scheduler with two worker processes on localhost as from a local cluster."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from derive.functions import build_by_kind
from derive.functions.plant import plant_parameters
from derive.params import load
from validate.experiments import design_sweep as ds
from validate.experiments import montecarlo as mc

from .conftest import PARAMS

DASK = Path(sys.executable).with_name("dask")


def test_parametric_plant_is_the_generated_plant_of_each_file(rng):
    """triad_plant_parametric at a file's values equals that file's own triad_plant, for different files."""
    base = load(PARAMS / "paper.toml")
    plant_p = {s.name: s.function for s in build_by_kind(base)["plant"]}["triad_plant_parametric"]
    for name in ("mass_plus300.toml", "mass_none.toml"):
        other = load(PARAMS / name)
        own = {s.name: s.function for s in build_by_kind(other)["plant"]}["triad_plant"]
        for _ in range(10):
            th, thd, ts = rng.uniform(-0.3, 0.3, 2), rng.normal(0, 1, 2), rng.uniform(40, 120, 3)
            got = plant_p(th, thd, ts, np.ones(3), plant_parameters(other))
            want = own(th, thd, ts, np.ones(3))
            for a, b in zip(got, want, strict=True):
                np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-12, atol=1e-12)


def test_samples_depend_on_seed_and_index_only():
    p = load(PARAMS / "paper.toml")
    a, b = mc.sample_plant(p, 7, 3), mc.sample_plant(p, 7, 3)
    assert a == b and a != mc.sample_plant(p, 7, 4) and a != mc.sample_plant(p, 8, 3)
    draws = [mc.sample_plant(p, 1, i) for i in range(200)]
    k = np.array([d["K_L"] for d in draws]) / p.string.stiffness
    assert 0.8 <= k.min() and k.max() <= 1.2 and k.std() > 0.08  # uniform on +-20 %
    f = np.array([d["friction_factor"] for d in draws])
    assert 0.5 <= f.min() and f.max() <= 2.0 and f.min() < 0.6 and f.max() > 1.7
    for d in draws[:20]:
        assert np.all(np.linalg.eigvalsh(np.array(d["inertia"])) > 0)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def scheduler():
    """A real Dask scheduler and two single-threaded worker processes on localhost."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [
        subprocess.Popen(
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    time.sleep(2.0)
    for _ in range(2):
        procs.append(
            subprocess.Popen(
                [str(DASK), "worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
    from distributed import Client

    with Client(address, timeout=60) as c:
        c.wait_for_workers(2, timeout=60)
    yield address
    for p in procs[::-1]:
        p.terminate()
    for p in procs:
        p.wait(timeout=30)


def test_cluster_and_local_runs_give_identical_results(scheduler, tmp_path):
    kw = dict(scenario="both", samples=10, seed=5, configs=("auto",), directory=tmp_path)
    remote = mc.montecarlo(PARAMS / "paper.toml", scheduler=scheduler, **kw)
    local = mc.montecarlo(PARAMS / "paper.toml", workers=1, **kw)
    assert remote["results"] == local["results"]
    r = remote["results"]["auto"]
    assert r["p_fault"] == 0.0 and len(r["max_error_deg"]) == 10
    assert r["quantiles_deg"]["50"] <= r["quantiles_deg"]["99"] < 1.0
    # the samples differ, so the errors do: the plants were really perturbed
    assert len(set(round(v, 9) for v in r["max_error_deg"])) == 10
    # and the worst sample replayed alone is the same run
    plant, runs = mc.replay(
        PARAMS / "paper.toml", r["worst"]["sample"], 5, "both", ("auto",), directory=tmp_path
    )
    assert max(runs["auto"][1]["max_abs_error_deg"]) == pytest.approx(r["worst"]["max_error_deg"], rel=1e-12)
    assert plant == r["worst"]["plant"]


def test_sweep_axes_and_pareto_front():
    assert ds.parse_axis("geometry.r=0.01:0.02:3") == ("geometry.r", [0.01, 0.015, 0.02])
    for bad in ("geometry.r", "geometry.r=1:2", "geometry.r=a:2:3", "geometry.r=1:2:0"):
        with pytest.raises(ValueError, match="sweep axis"):
            ds.parse_axis(bad)
    pts = [
        {"index": 0, "faults": 0, "range_deg": 10.0, "max_error_deg": 0.1},
        {"index": 1, "faults": 0, "range_deg": 12.0, "max_error_deg": 0.3},
        {"index": 2, "faults": 0, "range_deg": 9.0, "max_error_deg": 0.2},  # beaten by 0
        {"index": 3, "faults": 8, "range_deg": 20.0, "max_error_deg": 0.05},  # faulted: not a design
        {"index": 4, "error": "no stable gain set"},
    ]
    assert ds.pareto(pts) == [0, 1]


def test_sweep_on_the_cluster_finds_the_f_min_range_gain(scheduler, tmp_path):
    """Two points of string.f_min on the two workers: more pretension, more joint range (Fig. 17's sign)."""
    doc = ds.sweep(
        PARAMS / "paper.toml", [("string.f_min", [3.0, 3.5])], scheduler=scheduler, directory=tmp_path
    )
    a, b = doc["points"]
    assert a["faults"] == b["faults"] == 0 and a["range_stopped_by_rule"] and b["range_stopped_by_rule"]
    assert b["range_deg"] > a["range_deg"] + 1.0


def test_bad_input_is_one_line_exit_2(tmp_path, capsys, monkeypatch):
    """An unreachable scheduler, an unknown key, an empty range: one line on stderr, exit 2, no output (the
    CLI's main in this process: the same code as ``python -m validate``, without four interpreter starts)."""
    from validate.__main__ import main

    monkeypatch.chdir(PARAMS.parent)
    cases = [
        [
            "montecarlo",
            "--samples",
            "2",
            "--scheduler",
            f"tcp://127.0.0.1:{_free_port()}",
            "--out",
            str(tmp_path / "a"),
        ],
        ["sweep", "geometry.colour=1:2:2", "--out", str(tmp_path / "b")],
        ["sweep", "geometry.r=0.01:0.02:0", "--out", str(tmp_path / "c")],
        ["montecarlo", "--samples", "0", "--out", str(tmp_path / "d")],
    ]
    for args in cases:
        try:
            rc = main(args)
        except SystemExit as exit_:  # argparse's own refusals exit
            rc = exit_.code
        err = capsys.readouterr().err
        lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
        assert rc == 2 and len(lines) == 1, (args, err)
        assert not (tmp_path / args[-1].rsplit("/", 1)[-1]).exists()


def _type7_quantile(values: list[float], q: float) -> float:
    """Hyndman and Fan's type 7 (linear between order statistics), written out: h = (n - 1) q."""
    xs = sorted(values)
    h = (len(xs) - 1) * q
    lo = int(h // 1)
    hi = min(lo + 1, len(xs) - 1)
    return xs[lo] + (h - lo) * (xs[hi] - xs[lo])


def test_summary_tail_probabilities_and_quantiles_against_an_exact_count():
    """summarize() on a seeded sample of 2000 rows (errors spread over 0.01-3 deg, 3 % faulted): the fault
    and > 1 deg probabilities against counts over the rows, and each quantile q against the order
    statistics of the healthy errors at fraction q / 100 (and, as a property, the share of errors at or
    below it within a sample's step of q / 100)."""
    nominal = load(PARAMS / "paper.toml")
    g = np.random.default_rng(29)
    rows = []
    for i in range(2000):
        faulted = g.random() < 0.03
        rows.append(
            {
                "sample": i,
                "faults": 8 if faulted else 0,
                "first_fault_s": 0.5 if faulted else None,
                "max_error_deg": float("inf") if faulted else float(10 ** g.uniform(-2, 0.5)),
            }
        )
    s = mc.summarize(list(reversed(rows)), nominal, seed=1)
    n_fault = sum(1 for r in rows if r["faults"])
    n_above = sum(1 for r in rows if r["faults"] or r["max_error_deg"] > 1.0)
    assert 30 < n_fault < 100 and 200 < n_above - n_fault < 1500
    assert s["p_fault"] == n_fault / len(rows)
    assert s["p_error_above_1deg"] == n_above / len(rows)
    healthy = [r["max_error_deg"] for r in rows if not r["faults"]]
    assert set(s["quantiles_deg"]) == {"50", "90", "99", "99.9"}
    for key, value in s["quantiles_deg"].items():
        q = float(key) / 100
        assert value == pytest.approx(_type7_quantile(healthy, q), rel=1e-12), key
        share = sum(e <= value for e in healthy) / len(healthy)
        assert q - 1 / len(healthy) <= share <= q + 1 / len(healthy), (key, share)
    assert s["worst"]["sample"] == min(r["sample"] for r in rows if r["faults"])
    assert s["max_error_deg"][:5] == [None if r["faults"] else r["max_error_deg"] for r in rows[:5]]
