"""The variants of make prove, their bundles and drivers, and the runs."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from derive.codegen.config import CodegenConfig
from derive.codegen.jinja_env import environment
from derive.generate import generate
from derive.params import load
from derive.params.toml_io import dump_params

from . import eva
from .ranges import input_ranges

MODES = ("velocity", "current")
FEATURES = {
    "plain": {"TSA_FEEDFORWARD": 0, "TSA_ADAPT": 0},
    "feedforward": {"TSA_FEEDFORWARD": 1, "TSA_ADAPT": 0},
    "adaptation": {"TSA_FEEDFORWARD": 0, "TSA_ADAPT": 1},
}
PRECISIONS = ("double", "float")
DRIVERS = ("in-range", "nonfinite")


@dataclass(frozen=True)
class Variant:
    mode: str
    feature: str
    precision: str

    @property
    def name(self) -> str:
        return f"{self.precision}-{self.mode}-{self.feature}"

    @classmethod
    def parse(cls, text: str) -> Variant:
        """``double-velocity-plain`` and the like; ValueError for anything else."""
        parts = text.split("-")
        if len(parts) != 3 or parts[0] not in PRECISIONS or parts[1] not in MODES or parts[2] not in FEATURES:
            raise ValueError(
                f"variant {text!r}: want PRECISION-MODE-FEATURE, one of {PRECISIONS} x {MODES} x "
                f"{tuple(FEATURES)}"
            )
        return cls(parts[1], parts[2], parts[0])


ALL = tuple(Variant(m, f, pr) for pr in PRECISIONS for m in MODES for f in FEATURES)


_GENERATED: set[Path] = set()


def bundle(params: Path, mode: str, precision: str, out: Path) -> Path:
    """The bundle of ``params`` with control.output = mode in ``precision`` (its c/ folder), generated once
    per process (never an earlier run's: the generator may have changed since)."""
    c_dir = out / "bundles" / f"{precision}-{mode}"
    if c_dir not in _GENERATED:
        _GENERATED.add(c_dir)
        doc = tomllib.loads(params.read_text())
        doc.setdefault("control", {})["output"] = mode
        c_dir.mkdir(parents=True, exist_ok=True)
        variant_params = c_dir / f"{params.stem}.toml"
        variant_params.write_text(dump_params(doc))
        generate(load(variant_params), c_dir, CodegenConfig(precision))
    return c_dir / "c"


def driver(params: Path, nonfinite: bool, out: Path) -> Path:
    """make prove's driver for ``params`` (templates/prove/driver.c.jinja)."""
    p = load(params)
    ranges = {k: (repr(float(lo)), repr(float(hi))) for k, (lo, hi) in input_ranges(p).items()}
    text = (
        environment()
        .get_template("prove/driver.c.jinja")
        .render(p="tsa", params_name=p.name, nonfinite=nonfinite, ranges=ranges)
    )
    path = out / f"driver-{'nonfinite' if nonfinite else 'in-range'}.c"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def prove(params: Path, variant: Variant, nonfinite: bool, out: Path) -> eva.EvaResult:
    """EVA on one variant with one driver; its log in out/logs/."""
    c_dir = bundle(params, variant.mode, variant.precision, out)
    drv = driver(params, nonfinite, out)
    log = out / "logs" / f"{variant.name}-{'nonfinite' if nonfinite else 'in-range'}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    return eva.run(
        [drv, c_dir / "tsa_controller.c", c_dir / "triad_model.c"],
        c_dir,
        FEATURES[variant.feature],
        nonfinite,
        log,
    )
