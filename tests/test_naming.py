"""Named bundles ([control] prefix): two bundles of different parameter files link into one
image, every global symbol carries its bundle's prefix, and the linked image steps each
controller exactly as that bundle alone does (through its own ctypes binding)."""

from __future__ import annotations

import subprocess
import tomllib

import numpy as np
import pytest

from derive.codegen import toolchain
from derive.codegen.naming import Naming
from derive.generate import generate
from derive.params import ParamsError, dump_params, load, parse
from validate.loop.binding import CController

from .conftest import PARAMS

MAIN = r"""
#include <stdio.h>
#include "seg1_controller.h"
#include "seg2_controller.h"

static seg1_controller c1;   /* static memory, one per segment */
static seg2_controller c2;

int main(void) {
    seg1_setpoint sp1 = {{0.05, -0.02}, {0.1, 0.0}, {0.0, 0.3}};
    seg2_setpoint sp2 = {{-0.03, 0.04}, {0.0, -0.2}, {0.5, 0.0}};
    seg1_measurement m1 = {{0.01, 0.0}, {0.0, 0.0}, {3.1, 2.9, 3.4}, {20.0, 21.0, 22.0}};
    seg2_measurement m2 = {{0.0, -0.01}, {0.0, 0.1}, {3.2, 3.0, 3.3}, {23.0, 22.0, 21.0}};
    seg1_output o1; seg2_output o2;
    int k, i;
    seg1_controller_init(&c1);
    seg2_controller_init(&c2);
    for (k = 0; k < 5; ++k) {
        seg1_controller_step(&c1, &sp1, &m1, &o1);
        seg2_controller_step(&c2, &sp2, &m2, &o2);
        for (i = 0; i < SEG1_N_STRINGS; ++i) printf("%.17g ", o1.motor_command[i]);
        for (i = 0; i < SEG2_N_STRINGS; ++i) printf("%.17g ", o2.motor_command[i]);
        printf("%u %u\n", (unsigned)o1.faults, (unsigned)o2.faults);
    }
    return 0;
}
"""
SP = {
    "seg1": (
        [0.05, -0.02],
        [0.1, 0.0],
        [0.0, 0.3],
        [0.01, 0.0],
        [0.0, 0.0],
        [3.1, 2.9, 3.4],
        [20.0, 21.0, 22.0],
    ),
    "seg2": (
        [-0.03, 0.04],
        [0.0, -0.2],
        [0.5, 0.0],
        [0.0, -0.01],
        [0.0, 0.1],
        [3.2, 3.0, 3.3],
        [23.0, 22.0, 21.0],
    ),
}


def _named(src: str, prefix: str, tmp_path):
    doc = tomllib.loads((PARAMS / src).read_text())
    doc["control"]["prefix"] = prefix
    path = tmp_path / f"{prefix}.toml"
    path.write_text(dump_params(doc))
    out = tmp_path / prefix
    generate(load(path), out)
    return out / "c"


@pytest.fixture(scope="module")
def two_bundles(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("named")
    return _named("paper.toml", "seg1", tmp), _named("mass_plus100.toml", "seg2", tmp)


def test_naming_rules():
    n = Naming("seg1")
    assert (n.function("triad_cascade"), n.function("tsa_transmission")) == (
        "seg1_triad_cascade",
        "seg1_transmission",
    )
    assert (n.macro("TSA_KPS"), n.file("tsa_controller.h"), n.file("triad_model.c")) == (
        "SEG1_KPS",
        "seg1_controller.h",
        "seg1_triad_model.c",
    )
    d = Naming()
    assert (d.function("triad_cascade"), d.macro("TSA_KPS"), d.file("tsa_types.h")) == (
        "triad_cascade",
        "TSA_KPS",
        "tsa_types.h",
    )
    with pytest.raises(ValueError):
        n.function("cascade")


def test_bundle_files_and_symbols_carry_the_prefix(two_bundles, tmp_path):
    for c_dir, prefix in zip(two_bundles, ("seg1", "seg2"), strict=True):
        names = sorted(f.name for f in c_dir.iterdir())
        assert names == sorted(
            [
                "CMakeLists.txt",
                "Makefile",
                "README.md",
                "cmake",
                f"{prefix}_config.h",
                f"{prefix}_controller.c",
                f"{prefix}_controller.h",
                f"{prefix}_triad_model.c",
                f"{prefix}_triad_model.h",
                f"{prefix}_types.h",
            ]
        )
        for src in (f"{prefix}_controller.c", f"{prefix}_triad_model.c"):
            obj = tmp_path / f"{prefix}-{src}.o"
            subprocess.run(
                ["gcc", *toolchain.STRICT, "-O2", "-I", str(c_dir), "-c", str(c_dir / src), "-o", str(obj)],
                check=True,
                capture_output=True,
                text=True,
            )
            syms = subprocess.run(
                ["nm", "--defined-only", "-g", str(obj)], capture_output=True, text=True, check=True
            ).stdout.split("\n")
            globals_ = [ln.split()[-1] for ln in syms if ln.strip()]
            assert globals_ and all(s.startswith(prefix + "_") for s in globals_), (src, globals_)
        text = (
            (c_dir / f"{prefix}_controller.h").read_text().split(" */\n", 1)[1]
        )  # after the stamp (names the template)
        assert (
            "tsa_" not in text and "TSA_" not in text and "triad_" not in text.replace(f"{prefix}_triad_", "")
        )


def test_two_bundles_link_into_one_image_and_each_steps_as_alone(two_bundles, tmp_path):
    c1, c2 = two_bundles
    main = tmp_path / "main.c"
    main.write_text(MAIN)
    exe = tmp_path / "two"
    srcs = [
        main,
        c1 / "seg1_controller.c",
        c1 / "seg1_triad_model.c",
        c2 / "seg2_controller.c",
        c2 / "seg2_triad_model.c",
    ]
    subprocess.run(
        [
            "gcc",
            *toolchain.STRICT,
            "-O2",
            "-I",
            str(c1),
            "-I",
            str(c2),
            *map(str, srcs),
            "-lm",
            "-o",
            str(exe),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    rows = [
        ln.split()
        for ln in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()
    ]
    assert len(rows) == 5
    alone = {}
    for prefix, c_dir in (("seg1", c1), ("seg2", c2)):
        ctl = CController(c_dir)
        assert ctl.prefix == prefix
        q, qd, qdd, th, thd, f, ma = SP[prefix]
        alone[prefix] = [ctl.step(q, qd, qdd, th, thd, f, ma) for _ in range(5)]
    for k, row in enumerate(rows):
        got1, got2 = np.array(row[0:3], float), np.array(row[3:6], float)
        np.testing.assert_array_equal(got1, alone["seg1"][k].motor_command)
        np.testing.assert_array_equal(got2, alone["seg2"][k].motor_command)
        assert (int(row[6]), int(row[7])) == (alone["seg1"][k].faults, alone["seg2"][k].faults)
    # different plants, different commands: the image did not run one bundle twice
    assert not np.allclose(np.array(rows[-1][0:3], float), np.array(rows[-1][3:6], float))


@pytest.mark.parametrize("bad", ["Seg", "1seg", "seg-1", "a" * 17, "double", ""])
def test_bad_prefix_is_one_line_naming_the_key(bad):
    doc = tomllib.loads((PARAMS / "paper.toml").read_text())
    doc["control"]["prefix"] = bad
    with pytest.raises(ParamsError) as err:
        parse(doc, "x.toml")
    assert str(err.value).startswith("x.toml: control.prefix = ") and "\n" not in str(err.value)
