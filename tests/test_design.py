"""Design analysis (validate.design): extrema, closed forms, crossovers, the CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from validate.experiments import design

from .conftest import PARAMS, ROOT


@pytest.fixture(scope="module")
def analysis(tmp_path_factory):
    return design.analyse(PARAMS / "paper.toml", tmp_path_factory.mktemp("design"))


def test_lambda_extrema_are_true_extrema(analysis):
    """No point of a fine grid beats the optimised extrema, and they lie inside the box."""
    numbers, data = analysis
    t = np.linspace(-design.FIG23_RANGE, design.FIG23_RANGE, 241)
    T1, T2 = np.meshgrid(t, t, indexing="ij")
    for r, m in data["radii"].items():
        L = m.lam_grid(T1, T2)
        e = numbers["lambda_range"][f"{r:g}"]
        for n in range(3):
            assert e["min"][n] <= L[n].min() + 1e-12
            assert e["max"][n] >= L[n].max() - 1e-12
            assert (
                e["min"][n] >= L[n].min() - 1e-5 and e["max"][n] <= L[n].max() + 1e-5
            )  # and near the grid's
    # Fig. 23: a smaller radius needs a smaller stroke range.
    spreads = [
        max(
            b - a
            for a, b in zip(
                numbers["lambda_range"][f"{r:g}"]["min"],
                numbers["lambda_range"][f"{r:g}"]["max"],
                strict=True,
            )
        )
        for r in design.RADII
    ]
    assert spreads[0] > spreads[1] > spreads[2]


def test_curves_satisfy_the_printed_closed_forms(analysis):
    """Eq. 13-18 as printed (which the errata found to agree), evaluated independently."""
    _, data = analysis
    m = data["base"]
    p = m.params
    lu, rs, tmax, wmax = p.string.unwound_length, p.string.radius, p.motor.stall_torque, p.motor.max_velocity
    ps = np.linspace(1e-4, data["p_max"], 25)
    fm, pd = m.performance(ps)
    assert np.allclose(fm, np.sqrt((lu - ps) ** 2) / (rs * np.sqrt(ps * (2 * lu - ps))) * tmax, rtol=1e-12)
    assert np.allclose(pd, wmax * rs * np.sqrt(ps * (2 * lu - ps)) / np.sqrt((lu - ps) ** 2), rtol=1e-12)
    for _, d_m, lead in design.LEADSCREWS:
        f, v = m.leadscrew(d_m, lead, 0.1)
        assert math.isclose(
            f, 2 * tmax * (math.pi * d_m - lead * 0.1) / (d_m * (lead + math.pi * d_m * 0.1)), rel_tol=1e-12
        )
        assert math.isclose(v, lead * wmax / (2 * math.pi), rel_tol=1e-12)
    f, v = m.direct()
    arm = math.hypot(p.geometry.l2, p.geometry.r)
    assert math.isclose(f, tmax / arm, rel_tol=1e-12) and math.isclose(v, wmax * arm, rel_tol=1e-12)
    th = np.linspace(0, 150, 20)
    assert np.allclose(m.string_length(th), np.sqrt(lu**2 - th**2 * rs**2), rtol=1e-12)


def test_crossovers_bracket_sign_changes(analysis):
    numbers, data = analysis
    m = data["base"]
    found = 0
    for name, c in numbers["crossover"].items():
        for key, idx, level in (("f_max", 0, c["f_max"]), ("p_dot_max", 1, c["p_dot_max"])):
            pc = c[f"{key}_crossover_p"]
            if pc is None:
                curve = m.performance(np.linspace(1e-7, data["p_max"], 400))[idx]
                assert np.all(curve > level) or np.all(curve < level), (name, key)
                continue
            found += 1
            below, above = m.performance(np.array([pc * (1 - 1e-3), pc * (1 + 1e-3)]))[idx] - level
            assert below * above < 0, (name, key)
    assert found >= 3


def test_l_min_ratio_is_the_derived_one(analysis):
    numbers, _ = analysis
    assert math.isclose(numbers["l_min_ratio"], 1 / math.sqrt(1 + math.pi**2 / 4), rel_tol=1e-12)


def test_cli_figures_for_another_file(tmp_path):
    out = tmp_path / "r"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "validate",
            "figures",
            "--params",
            str(PARAMS / "mass_plus100.toml"),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["lambda_range"]) == {"0.013", "0.01", "0.005"}
    assert (
        len(metrics["lambda_range"]["0.013"]["min"]) == 3
        and "crossover" in metrics
        and "l_min_ratio" in metrics
    )
    for n in (3, 5, 21, 23, 24):
        assert (out / f"design_fig{n}.png").stat().st_size > 20_000
    assert "Design analysis" in (out / "index.html").read_text()
