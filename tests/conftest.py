"""Shared fixtures: parameter variants, generated bundles (built once per session)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

import derive  # noqa: F401 -- before NumPy: one BLAS thread per process (derive/__init__.py), inherited by the workers
from derive.params import dump_params, patched

ROOT = Path(__file__).resolve().parent.parent
PARAMS = ROOT / "params"


def dump_toml(doc: dict) -> str:
    """The project's own TOML writer (derive.params.dump_params), under the name the tests know."""
    return dump_params(doc)


def paper_doc() -> dict:
    return tomllib.loads((PARAMS / "paper.toml").read_text())


def variant_doc(**changes) -> dict:
    """paper.toml with dotted-key changes, e.g. variant_doc(**{"geometry.r": 0.01}); _DELETE removes a key."""
    gone = tuple(k for k, v in changes.items() if v is _DELETE)
    return patched(paper_doc(), {k: v for k, v in changes.items() if v is not _DELETE}, gone)


_DELETE = object()
DELETE = _DELETE

# Three geometries: the paper's, a follower offset, and a small triad with a
# general centre of mass and a full inertia tensor (what the paper drops).
GEOMETRIES = {
    "paper": {},
    "offset": {
        "geometry.l2": 0.012,
        "geometry.r": 0.010,
        "geometry.l1": 0.035,
        "follower.com": [0.0, 0.0, 0.02],
        "string.unwound_length": 0.05,
    },
    "general": {
        "geometry.l2": 0.02,
        "geometry.r": 0.005,
        "geometry.l1": 0.03,
        "follower.com": [0.003, -0.002, 0.015],
        "follower.inertia": [[4e-5, 2e-6, -1e-6], [2e-6, 3e-5, 3e-6], [-1e-6, 3e-6, 2e-5]],
        "follower.gravity": [0.5, -0.3, -9.7],
        "string.unwound_length": 0.055,
    },
}
MASS_FILES = ["mass_none", "mass_plus100", "mass_plus200", "mass_plus300"]


def write_params(path: Path, doc: dict) -> Path:
    path.write_text(dump_toml(doc))
    return path


@pytest.fixture(scope="session")
def model_cases(tmp_path_factory):
    """name -> (Params, generated dir) for the three geometries and the Table IV files."""
    from derive.generate import generate
    from derive.params import load

    base = tmp_path_factory.mktemp("cases")
    cases = {}
    for name, changes in GEOMETRIES.items():
        src = write_params(base / f"{name}.toml", variant_doc(**changes))
        p = load(src)
        out = base / f"gen-{name}"
        generate(p, out)
        cases[name] = (p, out)
    for name in MASS_FILES:
        p = load(PARAMS / f"{name}.toml")
        out = base / f"gen-{name}"
        generate(p, out)
        cases[name] = (p, out)
    return cases


@pytest.fixture(scope="session")
def rng():
    return np.random.default_rng(12345)


# The suite's heaviest files, slowest first (seconds of one core under make test at a28b741: 71 to 13). They
# run first, so that make test's two workers end together: xdist's loadfile hands out whole files in
# collection order (with --no-loadscope-reorder; by default it orders files by their number of tests).
# Measured with warm build caches, one pair of runs back to back: 260 s by default, 253 s in this order.
HEAVY_FILES = (
    "test_robustness.py",
    "test_zoo.py",
    "test_targets.py",
    "test_install.py",
    "test_validate.py",
    "test_chain.py",
    "test_synthesis.py",
    "test_firmware.py",
    "test_identify.py",
    "test_observer.py",
    "test_controller.py",
    "test_bench.py",
    "test_misra.py",
    "test_coupled.py",
    "test_montecarlo.py",
    "test_estimator.py",
    "test_fmu.py",
    "test_prove.py",
    "test_design.py",
    "test_architecture.py",
)


def pytest_collection_modifyitems(config, items):
    """The heavy files first, in HEAVY_FILES' order; the rest after them, as collected (a stable sort)."""
    rank = {name: i for i, name in enumerate(HEAVY_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


def pytest_sessionfinish(session, exitstatus):
    """With TSA_NO_SKIPS=1 (set by .ci/run) a skipped test fails the run: in CI every tool is installed,
    so a skip means a missing install step, not a missing tool."""
    import os

    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = reporter.stats.get("skipped", []) if reporter else []
    if os.environ.get("TSA_NO_SKIPS") == "1" and skipped:
        for rep in skipped:
            reporter.write_line(
                f"SKIPPED in CI (TSA_NO_SKIPS=1): {rep.nodeid}: {rep.longrepr[-1] if rep.longrepr else ''}"
            )
        session.exitstatus = 1
