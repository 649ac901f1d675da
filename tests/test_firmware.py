"""Firmware proof: the float bundle on QEMU's Cortex-M4F reproduces the host's double results."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys

import pytest

from .conftest import ROOT


@pytest.mark.skipif(
    shutil.which("arm-none-eabi-gcc") is None or shutil.which("qemu-system-arm") is None,
    reason="needs gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm (.ci/run installs them)",
)
@pytest.mark.parametrize("flags", [[], ["--feedforward"], ["--adapt"], ["--observer"]])
def test_firmware_passes_on_emulated_cortex_m4(tmp_path, flags):
    proc = subprocess.run(
        [sys.executable, "-m", "validate.experiments.firmware", "--out", str(tmp_path), *flags],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = proc.stdout.splitlines()[0]
    m = re.match(
        r"PASS n=(\d+) max_rel_err=(\S+) compared=(\d+) fault_mismatches=0 max_cmd_err_over_tol=(\S+) "
        r"max_est_err_over_tol=(\S+) max_ext_err_over_tol=(\S+)",
        line,
    )
    assert m, line
    assert (
        int(m.group(1)) >= 1000
        and float(m.group(2)) <= 1e-3
        and float(m.group(4)) <= 1.0
        and float(m.group(5)) <= 1.0
    )
    assert float(m.group(6)) <= 1.0
    cover = re.search(r"\((\d+) before both axes track, (\d+) faulted", proc.stdout)
    assert int(cover.group(1)) > 0 and int(cover.group(2)) > 0  # windup and a fault are covered
    assert (tmp_path / "controller_test.elf").exists()
    if "--adapt" in flags:  # the estimate did move, so its float state was exercised
        assert float(re.search(r"estimate moved by up to (\S+) ", proc.stdout).group(1)) > 0
    if "--observer" in flags:  # the load was seen: the estimate moved and the flag rose
        seen = re.search(r"estimate reached (\S+) mN m, the contact flag up on (\d+) vectors", proc.stdout)
        assert float(seen.group(1)) > 1.0 and int(seen.group(2)) > 0, proc.stdout


@pytest.mark.skipif(
    shutil.which("arm-none-eabi-gcc") is None or shutil.which("qemu-system-arm") is None,
    reason="needs gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm (.ci/run installs them)",
)
@pytest.mark.parametrize("corrupt", ["force_setpoint", "motor_command", "external_torque", "contact"])
def test_firmware_fails_on_a_wrong_expectation(tmp_path, corrupt):
    """The check can fail: corrupt one expected output and the image reports FAIL with exit code 1.
    A command off by 0.3 rad/s (under a third of the deadband) is caught: each command is held to an
    absolute tolerance from the float precision of its own inputs, not to a fraction of k_ps |f|."""
    from validate.experiments import firmware

    observer = corrupt in ("external_torque", "contact")
    rows, _ = firmware.record_vectors(windup_steps=20, tracking_steps=100, observer=observer)
    k = next(
        i
        for i, r in enumerate(rows)
        if i >= 50 and not r["edge"] and not r["out"].faults and not r.get("contact_edge")
    )
    if corrupt == "external_torque":  # a micro-newton-metre off (the threshold is a thousand of them)
        rows[k]["out"].external_torque[0] += 1e-5
    elif corrupt == "contact":
        rows[k]["out"].contact = 1 - rows[k]["out"].contact
    elif corrupt == "force_setpoint":
        rows[k]["out"].force_setpoint[0] *= 1.01
    else:
        assert 0.3 > 100 * rows[k]["tol"][0]  # the corruption is far outside the tolerance
        rows[k]["out"].motor_command[0] += 0.3
    firmware.write_vectors(rows, tmp_path / "test_vectors.h")
    elf = firmware.build(tmp_path, observer=observer)
    proc = firmware.run_qemu(elf)
    assert proc.returncode == 1 and proc.stdout.startswith("FAIL")


# ---- The bundle in a firmware project: CMake consumer, the integer rate, the measured footprint ----

GEN_C = ROOT / "generated" / "c"
CONSUMER_CMAKE = """cmake_minimum_required(VERSION 3.13)
project(consumer C)
add_subdirectory({bundle} tsa_controller)
add_executable(firmware main.c)
target_link_libraries(firmware PRIVATE tsa_controller)
"""
CONSUMER_MAIN = r"""#include "tsa_controller.h"
#if !(TSA_RATE_HZ > 0)
#error "TSA_RATE_HZ must be a positive integer constant expression"
#endif
static tsa_controller ctl;
static unsigned timer_reload = 16000000u / TSA_RATE_HZ - 1u;   /* what a timer set-up does with it */
int main(void) {
    tsa_setpoint sp = {{0.0, 0.0}, {0.0, 0.0}, {0.0, 0.0}};
    tsa_measurement m = {{0.0, 0.0}, {0.0, 0.0}, {3.0, 3.0, 3.0}, {0.0, 0.0, 0.0}};
    tsa_output out;
    tsa_controller_init(&ctl);
    return (int)tsa_controller_step(&ctl, &sp, &m, &out) + (int)(timer_reload & 1u);
}
"""


@pytest.mark.skipif(shutil.which("cmake") is None, reason="needs cmake")
@pytest.mark.parametrize("target", ["host", "cortex-m4f"])
def test_cmake_consumer_links_the_bundle(tmp_path, target):
    """A firmware project add_subdirectory()s the bundle and links an executable that calls
    tsa_controller_init/step: on the host, and cross-compiled with the bundle's own toolchain file
    (Generic system, hard-float newlib: libm is linked by name, so the hard-float one is taken)."""
    if target == "cortex-m4f" and shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip("needs gcc-arm-none-eabi and libnewlib-arm-none-eabi")
    (tmp_path / "CMakeLists.txt").write_text(CONSUMER_CMAKE.format(bundle=GEN_C.as_posix()))
    (tmp_path / "main.c").write_text(CONSUMER_MAIN)
    build = tmp_path / "build"
    cfg = ["cmake", "-S", str(tmp_path), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release"]
    if target == "cortex-m4f":
        cfg.append(f"-DCMAKE_TOOLCHAIN_FILE={GEN_C / 'cmake' / 'arm-cortex-m4f.cmake'}")
    proc = subprocess.run(cfg, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    proc = subprocess.run(["cmake", "--build", str(build), "--verbose"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "warning" not in proc.stdout.lower() + proc.stderr.lower()
    elf = build / "firmware"
    assert elf.exists()
    link = [ln for ln in proc.stdout.splitlines() if " -o firmware " in ln]
    assert link and "-lm" in link[-1].split(), link  # the math library by name, propagated (PUBLIC)
    if target == "cortex-m4f":
        attrs = subprocess.run(
            ["arm-none-eabi-readelf", "-A", str(elf)], capture_output=True, text=True, check=True
        ).stdout
        assert all(
            t in attrs
            for t in ("Tag_ABI_VFP_args: VFP registers", "Tag_CPU_arch: v7E-M", "Tag_FP_arch: VFPv4-D16")
        ), attrs
        from derive.codegen.toolchain import ARM_TARGET, BARE_METAL_LINK

        assert all(flag in link[-1].split() for flag in (*ARM_TARGET, *BARE_METAL_LINK)), link[-1]
        syms = subprocess.run(
            ["arm-none-eabi-nm", str(elf)], capture_output=True, text=True, check=True
        ).stdout
        assert (
            " T tsa_controller_step" in syms and " T sqrt" in syms
        )  # the bundle and newlib's libm linked in


def _config_for(doc: dict, tmp_path):
    """tsa_config.h of a parameter document, rendered beside a copy of the committed bundle's other files."""
    from derive.codegen.jinja_env import TemplateFile
    from derive.codegen.render import render
    from derive.params import load
    from derive.targets.bundle import template_context

    from .conftest import dump_toml

    path = tmp_path / "rate.toml"
    path.write_text(dump_toml(doc))
    p = load(path)
    c_dir = tmp_path / "c"
    shutil.copytree(GEN_C, c_dir)
    render(
        (TemplateFile("c/tsa_config.h.jinja", "tsa_config.h"),),
        template_context(p, "double", []).variables(),
        c_dir,
        p,
        "double",
    )
    return c_dir


@pytest.mark.parametrize("rate, expected, exact", [(None, 1000, 1), (333.3, 333, 0), (2500.5, 2501, 0)])
def test_rate_hz_is_an_integer_macro(tmp_path, rate, expected, exact):
    """TSA_RATE_HZ is an integer constant expression (#if, a timer reload) equal to round(control.rate),
    halves up; TSA_RATE_HZ_EXACT says whether it equals TSA_RATE. None: the committed bundle (paper_auto)."""
    import math
    import tomllib

    from .conftest import PARAMS, variant_doc

    if rate is None:
        c_dir = GEN_C
        assert tomllib.loads((PARAMS / "paper_auto.toml").read_text())["control"]["rate"] == expected
    else:
        assert math.floor(rate + 0.5) == expected
        c_dir = _config_for(variant_doc(**{"control.rate": rate}), tmp_path)
        assert f"ROUNDED from control.rate = {rate:g} Hz" in (c_dir / "tsa_config.h").read_text()
    literal = re.search(
        r"#define TSA_RATE +\(\(tsa_real\)([-+.\deE]+)\)", (c_dir / "tsa_config.h").read_text()
    )
    assert float(literal.group(1)) == (rate or expected)  # the exact rate stays in TSA_RATE
    probe = tmp_path / "rate.c"
    probe.write_text(
        f'#include "tsa_config.h"\n#if !(TSA_RATE_HZ > 0) || TSA_RATE_HZ != {expected} || '
        f"TSA_RATE_HZ_EXACT != {exact}\n"
        f'#error "TSA_RATE_HZ"\n#endif\n'
        f"typedef char rate_hz_check[(TSA_RATE_HZ == {expected}u) ? 1 : -1];   /* an integer constant */\n"
        "unsigned tsa_rate_probe(void);\nunsigned tsa_rate_probe(void) { return 1000000u / TSA_RATE_HZ; }\n"
    )
    from derive.codegen.toolchain import STRICT

    proc = subprocess.run(
        ["gcc", *STRICT, "-I", str(c_dir), "-c", str(probe), "-o", str(tmp_path / "rate.o")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr


def test_bundle_readme_quotes_the_recorded_footprint():
    """generated/c/README.md's sizeof and stack per optional feature are firmware/footprint.json's, and
    that file was measured on the committed sources (its sha256 of them matches)."""
    from derive.targets.bundle.footprint import RESULTS, VARIANTS, recorded, sources_sha256

    rec = recorded(GEN_C)
    assert rec is not None, (
        f"{RESULTS} is not of generated/c's sources ({sources_sha256(GEN_C)[:16]}): run make footprint"
    )
    assert list(rec["variants"]) == list(VARIANTS)
    readme = (GEN_C / "README.md").read_text()
    rows = {
        m.group(1): m.groups()[1:]
        for m in re.finditer(
            r"^\| ([\w+]+) \| `(\w+)` \| (\d+) B \| (\d+) B \| (\d+) B \(`(\w+)`\) \|$", readme, re.M
        )
    }
    assert rows == {
        k: (v["struct"], str(v["sizeof_target"]), str(v["sizeof_host"]), str(v["stack_target"]), v["step"])
        for k, v in rec["variants"].items()
    }
    v = rec["variants"]  # each feature adds state: the adaptation's covariance, the feedforward's lengths
    assert v["paper"]["sizeof_target"] < v["feedforward"]["sizeof_target"] < v["adapt"]["sizeof_target"]
    assert v["paper"]["stack_target"] > 0 and v["estimator"]["sizeof_target"] > 0


@pytest.mark.skipif(
    shutil.which("arm-none-eabi-gcc") is None, reason="needs gcc-arm-none-eabi and libnewlib-arm-none-eabi"
)
def test_recorded_footprint_is_what_the_compiler_measures():
    """Re-measure generated/c: the installed compilers give firmware/footprint.json's figures."""
    import json
    import platform

    from derive.targets.bundle.footprint import RESULTS, measure_variants

    rec = json.loads(RESULTS.read_text())
    version = subprocess.run(
        ["arm-none-eabi-gcc", "-dumpversion"], capture_output=True, text=True
    ).stdout.strip()
    if version != rec["compiler"]:
        pytest.skip(
            f"recorded with arm-none-eabi-gcc {rec['compiler']}, installed {version}: make footprint "
            "re-records"
        )
    now = measure_variants(GEN_C)
    host_same = rec["host"].startswith(platform.machine() + ",")
    for name, v in rec["variants"].items():
        assert (now[name]["sizeof_target"], now[name]["stack_target"]) == (
            v["sizeof_target"],
            v["stack_target"],
        ), name
        if host_same:
            assert now[name]["sizeof_host"] == v["sizeof_host"], name
