"""``python -m validate sweep``: a design sweep over parameter-file keys on Dask.

A grid of dotted-key values (``KEY=LO:HI:N`` per axis), each point the parameter file with those changes
and ``control.gains = "auto"``: its both-axes run (error, peak tension) and the f_min experiment's roll
ramp to its stop rule (the joint range), then the Pareto front of range against error. The grid is
checked at its corners before any worker starts, so a key the file does not know costs one line, not a
cluster. It runs on the cluster helpers of validate/experiments/montecarlo.py (the same scheduler
handling), apart from the Monte Carlo because it samples designs, not plants.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from derive.params import load
from derive.resources import BUILD

from .montecarlo import _client
from .scenarios import SCENARIOS
from .waveforms import ramp


def parse_axis(text: str) -> tuple[str, list[float]]:
    """KEY=LO:HI:N (N >= 1 evenly spaced values) -> (key, values); ValueError with one line otherwise."""
    key, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or not key or len(parts) != 3:
        raise ValueError(f"sweep axis {text!r}: expected KEY=LO:HI:N, e.g. geometry.r=0.01:0.02:5")
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ValueError(f"sweep axis {text!r}: LO and HI numbers, N an integer") from None
    if n < 1 or not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"sweep axis {text!r}: N >= 1 and finite LO, HI")
    return key, [float(v) for v in np.linspace(lo, hi, n)] if n > 1 else [lo]


def sweep_point(params_file: str, changes: dict, index: int, directory: str) -> dict:
    """One design point (a Dask task): the file with ``changes``, auto gains, then the both-axes run
    (error, peak tension) and the f_min experiment's roll ramp to its stop rule (the joint range)."""
    from derive.params import ParamsError
    from derive.synthesis.resolve import SynthesisError

    from . import runner

    d = Path(directory)
    base = load(params_file)
    row = {"index": index, "values": changes}
    try:
        pf = runner.variant(
            params_file,
            {**changes, "control.gains": "auto"},
            f"{base.name}_sweep{index}",
            d,
            remove=("control.kps", "control.kw", "control.windup", "control.tracking"),
        )
        both = runner.run(SCENARIOS["both"], pf).metrics
        sc = replace(SCENARIOS["roll"], key="range", trajectory="hold")
        p = load(pf)
        settle = np.zeros((int(sc.settle * p.control.rate), 2))
        sp = tuple(np.vstack([settle, a]) for a in ramp(0, 1.0, p.control.rate, duration=60.0))
        rng_run = runner.run(sc, pf, setpoints=sp, stop_motor_angle=2 * math.pi)
    except (ParamsError, SynthesisError) as err:
        return {**row, "error": str(err)}
    return {
        **row,
        "max_error_deg": runner.worst_error(both),
        "max_tension_N": both["max_tension_N"],
        "faults": both["faults"],
        "range_deg": rng_run.metrics["roll_at_stop_deg"],
        "range_faults": rng_run.metrics["faults"],
        "range_stopped_by_rule": rng_run.metrics["stopped_by_rule"],
    }


def pareto(points: list[dict]) -> list[int]:
    """Indices of the points no other fault-free point beats on both range (higher) and error (lower)."""
    ok = [p for p in points if "error" not in p and p["faults"] == 0]
    front = []
    for a in ok:
        if not any(
            (b["range_deg"] >= a["range_deg"] and b["max_error_deg"] <= a["max_error_deg"])
            and (b["range_deg"] > a["range_deg"] or b["max_error_deg"] < a["max_error_deg"])
            for b in ok
        ):
            front.append(a["index"])
    return sorted(front)


def check_sweep(
    params_file: Path | str, axes: list[tuple[str, list[float]]], directory: Path | None = None
) -> list[dict]:
    """The grid of changes; a key the file does not know, or a value it rejects at a corner, raises
    ParamsError here, in one line, before any work."""
    from . import runner

    directory = Path(directory or BUILD / "validate" / "sweep")
    grid = [
        dict(zip([k for k, _ in axes], vals, strict=True))
        for vals in itertools.product(*[v for _, v in axes])
    ]
    for g in (grid[0], grid[-1]):
        runner.variant(params_file, g, "sweep_check", directory)
    return grid


def sweep(
    params_file: Path | str,
    axes: list[tuple[str, list[float]]],
    scheduler: str | None = None,
    workers: int = 2,
    progress=None,
    directory: Path | None = None,
) -> dict:
    """Every point of the axes' grid on Dask; the sweep.json document."""
    from distributed import as_completed

    directory = Path(directory or BUILD / "validate" / "sweep")
    load(params_file)
    grid = check_sweep(params_file, axes, directory)
    t0 = time.perf_counter()
    client, cluster = _client(scheduler, workers)
    try:
        futures = [
            client.submit(sweep_point, str(params_file), g, i, str(directory), pure=False)
            for i, g in enumerate(grid)
        ]
        points = []
        for f in as_completed(futures):
            points.append(f.result())
            if progress:
                progress(1)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    points.sort(key=lambda p: p["index"])
    return {
        "params": str(params_file),
        "axes": {k: v for k, v in axes},
        "points": points,
        "pareto": pareto(points),
        "wall_time_s": time.perf_counter() - t0,
    }
