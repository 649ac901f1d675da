"""Code generation: determinism, stamps, strict-flag and cross compilation, float precision."""

from __future__ import annotations

import re
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from derive.codegen import toolchain
from derive.codegen.c_literals import postprocess_c
from derive.codegen.casadi_c import body_span, without_null_checks
from derive.codegen.config import CodegenConfig
from derive.functions import build_functions
from derive.functions.controller import STEP_KERNELS
from derive.generate import generate
from derive.params import load
from validate.loop import clib

from .conftest import PARAMS, ROOT

STRICT = [*toolchain.STRICT, "-Wshadow"]  # the bundle's flags and one more
ARM = [toolchain.ARM_CC, *toolchain.ARM]


@pytest.fixture(scope="module")
def float_bundle(tmp_path_factory):
    out = tmp_path_factory.mktemp("float")
    generate(load(PARAMS / "paper.toml"), out, CodegenConfig("float"))
    return out


def _files(d):
    return {p.relative_to(d): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def test_generation_is_byte_for_byte_deterministic(tmp_path):
    p = load(PARAMS / "paper_auto.toml")  # the default of make generate, committed in generated/
    generate(p, tmp_path / "a")
    generate(p, tmp_path / "b")
    assert _files(tmp_path / "a") == _files(tmp_path / "b")
    # ... and equals the committed output.
    from derive.generate import CERTIFICATE
    from derive.targets.registry import TARGETS

    committed = {
        k: v
        for k, v in _files(ROOT / "generated").items()
        if k.parts[0] in (CERTIFICATE, *(t.subfolder for t in TARGETS))
    }
    assert committed == _files(tmp_path / "a")


def test_every_file_is_stamped(tmp_path):
    p = load(PARAMS / "paper.toml")
    generate(p, tmp_path)
    from derive.codegen.stamp import comment_style

    stamped = 0
    for f in sorted(tmp_path.rglob("*")):
        try:
            comment_style(f.name)  # a file type of the stamp table (not the serialized .casadi)
        except ValueError:
            continue
        head = f.read_text()[:600]
        assert "do not edit" in head and p.sha256 in head, f
        stamped += 1
    assert stamped >= 15


@pytest.mark.parametrize("precision", ["double", "float"])
def test_strict_host_compile(precision, tmp_path, float_bundle):
    c_dir = ROOT / "generated" / "c" if precision == "double" else float_bundle / "c"
    for src in sorted(c_dir.glob("*.c")):
        subprocess.run(
            ["gcc", *STRICT, "-O2", "-c", str(src), "-o", str(tmp_path / (src.stem + ".o"))],
            check=True,
            capture_output=True,
            text=True,
        )


def test_arm_cross_compile_float_bundle(tmp_path, float_bundle):
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip(
            "arm-none-eabi-gcc not installed (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)"
        )
    c_dir = float_bundle / "c"
    allowed = {
        "sinf",
        "cosf",
        "sqrtf",
        "tanf",
        "fabsf",
        "atan2f",
        "fmaxf",
        "fminf",
        "memcpy",
        "memset",
    }  # libm float + mem*
    objs = []
    for src in sorted(c_dir.glob("*.c")):
        obj = tmp_path / (src.stem + ".o")
        subprocess.run(
            [*ARM, *STRICT, "-c", str(src), "-o", str(obj)], check=True, capture_output=True, text=True
        )
        objs.append(str(obj))
    combined = tmp_path / "bundle.o"  # partial link: what the bundle needs from outside
    subprocess.run(["arm-none-eabi-ld", "-r", *objs, "-o", str(combined)], check=True, capture_output=True)
    undefined = subprocess.run(
        ["arm-none-eabi-nm", "-u", str(combined)], capture_output=True, text=True, check=True
    ).stdout.split()
    names = {u for u in undefined if u != "U"}
    assert names and names <= allowed, names - allowed


def test_float_source_is_single_precision(float_bundle):
    code = (float_bundle / "c" / "triad_model.c").read_text()
    assert "sin(" not in code.replace("sinf(", "") and "sqrt(" not in code.replace("sqrtf(", "")
    assert "e+00f" in code
    assert "typedef float tsa_real;" in (float_bundle / "c" / "tsa_types.h").read_text()


def test_float_model_matches_double(float_bundle, rng):
    d = clib.load_model(ROOT / "generated" / "c", "double")
    f = clib.load_model(float_bundle / "c", "float")
    for _ in range(200):
        th = rng.uniform(-0.6, 0.6, 2)
        for name in ("triad_lambda", "triad_jacobian", "triad_mass"):
            a, b = d[name](th)[0], f[name](th)[0]
            assert np.allclose(b, a, rtol=1e-5, atol=1e-6 * np.max(np.abs(a))), name


def test_postprocess_float_literals_and_calls():
    src = "  a0=2.5000000000000000e+00;\n  a1=sqrt(a0);\n  a2=(1./a1);\n  if (res[0]!=0) res[0][1]=a0;\n"
    out = postprocess_c(src, "float")
    assert "2.500000000e+00f" in out and "sqrtf(a0)" in out and "(1.000000000e+00f/a1)" in out
    assert "res[0][1]" in out


def _body(c_code: str, name: str) -> str:
    """The C body of the generated function ``name`` (its casadi_fN)."""
    start, end = body_span(c_code, name)
    return c_code[start:end]


def test_the_step_kernels_drop_the_null_checks_and_equal_casadi(rng):
    """The controller step's kernels (controller.STEP_KERNELS) are emitted without CasADi's per-entry NULL
    checks while every other function keeps them; compiled from generated/, each kernel equals CasADi's own
    evaluation of the same function at random inputs."""
    source = (ROOT / "generated" / "c" / "triad_model.c").read_text()
    for name in STEP_KERNELS:
        body = _body(source, name)
        assert "? arg[" not in body and "if (res[" not in body, name
        assert "arg[0][0]" in body, name  # it still reads its first argument
    for name in ("triad_lambda", "triad_controller_model", "triad_regressor"):
        assert "? arg[" in _body(source, name) and "if (res[" in _body(source, name), name
    compiled = clib.load_model(ROOT / "generated" / "c")
    specs = {s.name: s.function for s in build_functions(load(PARAMS / "paper_auto.toml"))}
    for name in STEP_KERNELS:
        f = specs[name]
        for _ in range(3):
            inputs = [rng.uniform(-0.3, 0.3, f.size_in(i)) for i in range(f.n_in())]
            if name.startswith("triad_cascade"):
                inputs[3] = rng.uniform(60.0, 90.0, 3)  # motor angles (rad) inside the stroke window
                inputs[4] = np.array([3.0])  # f_min (N)
            expected = [np.asarray(y, float).ravel(order="F") for y in f.call([ca.DM(x) for x in inputs])]
            got = [y.ravel(order="F") for y in compiled[name](*inputs)]
            for e, g in zip(expected, got, strict=True):
                np.testing.assert_allclose(g, e, rtol=1e-12, atol=1e-12, err_msg=name)


def test_the_step_kernels_are_the_functions_the_step_calls():
    """STEP_KERNELS is every model function templates/c/tsa_controller.c.jinja calls (directly or as its
    cascade macro), but triad_regressor, a model function users call too, which keeps its checks."""
    template = (ROOT / "templates" / "c" / "tsa_controller.c.jinja").read_text()
    called = set(re.findall(r"\{\{ m \}\}_(\w+)\(arg", template))
    called |= set(re.findall(r"#define \{\{ P \}\}_CASCADE(?:_ADAPT)? \{\{ m \}\}_(\w+)", template))
    assert {"cascade", "adapt_rls", "regressor"} <= called
    assert {f"triad_{n}" for n in called} - {"triad_regressor"} == set(STEP_KERNELS)


def test_dropping_the_null_checks_refuses_what_it_cannot_vouch_for():
    """An unknown function, and a body that calls another CasADi function (which could pass a NULL on), are
    refused rather than emitted half-checked."""
    code = (
        "int g(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem){\n"
        "  return casadi_f1(arg, res, iw, w, mem);\n}\n"
    )
    body = "static int casadi_f1(const casadi_real** arg) {\n  a00=arg[0]? arg[0][0] : 0;\n"
    assert "arg[0][0];" in without_null_checks(body + "}\n" + code, "g")
    with pytest.raises(ValueError, match="no such function"):
        without_null_checks(body + "}\n" + code, "h")
    with pytest.raises(ValueError, match="calls another CasADi function"):
        without_null_checks(body + "  casadi_f2(arg, res, iw, w, 0);\n}\n" + code, "g")
