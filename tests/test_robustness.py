"""Hostile inputs: the controller step fuzzed under ASan + UBSan (10^4 inputs here,
10^6 in `make fuzz`), and the parameter loader under property-based testing."""

from __future__ import annotations

import contextlib
import io
import json
import re
import subprocess
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from derive.__main__ import main as derive_main
from derive.codegen import toolchain
from derive.codegen.config import CodegenConfig
from derive.generate import generate
from derive.params import load, parse

from .conftest import PARAMS, ROOT, dump_toml, paper_doc, variant_doc


@pytest.fixture(scope="module")
def float_bundle(tmp_path_factory):
    out = tmp_path_factory.mktemp("fuzz-float")
    generate(load(PARAMS / "paper.toml"), out, CodegenConfig("float"))
    return out / "c"


@pytest.fixture(scope="module")
def contact_bundles(tmp_path_factory):
    """The observer with each reaction compiled in (on_contact is the file's, not a compile-time switch)."""
    out = {}
    for reaction in ("stop", "comply"):
        doc = variant_doc(
            **{"control.observer": True, "control.on_contact": reaction, "control.reject": True}
        )
        doc["name"] = f"fuzz_{reaction}"
        d = tmp_path_factory.mktemp(f"fuzz-{reaction}")
        generate(parse(doc, doc["name"]), d)
        out[reaction] = d / "c"
    return out


def fuzz(bundle: Path, *flags: str) -> str:
    proc = subprocess.run(
        ["bash", str(ROOT / "fuzz" / "run.sh"), str(bundle), "10000", "7", *flags],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.startswith("PASS inputs=10000"), proc.stdout
    assert "runtime error" not in proc.stderr and "AddressSanitizer" not in proc.stderr
    return proc.stdout


@pytest.mark.parametrize(
    "precision,feedforward,adapt,observer",
    [
        (pr, *flags)
        for pr in ("double", "float")
        for flags in (("0", "0", "0"), ("1", "0", "0"), ("1", "1", "0"))
    ]
    + [("double", "0", "0", "1"), ("float", "1", "1", "1")],
)
def test_fuzz_step_under_sanitizers(precision, feedforward, adapt, observer, float_bundle):
    bundle = ROOT / "generated" / "c" if precision == "double" else float_bundle
    line = fuzz(bundle, feedforward, adapt, observer)
    if observer == "1":  # the observer's checks ran, clear_contact included
        assert int(re.search(r"clears=(\d+)", line).group(1)) > 0, line


@pytest.mark.parametrize("reaction", ["stop", "comply"])
def test_fuzz_step_with_a_reaction_to_contact(reaction, contact_bundles):
    """on_contact = "stop" / "comply" with reject (the setpoint held, the gains faded, the estimate in C2)
    under the same hostile inputs, clear_contact called at random on a raised flag."""
    line = fuzz(contact_bundles[reaction], "0", "0")
    assert int(re.search(r"clears=(\d+)", line).group(1)) > 0, line


# --- the parameter loader: arbitrary TOML-shaped documents -------------------------------


def _paths(doc, prefix=()):
    for k, v in doc.items():
        yield prefix + (k,)
        if isinstance(v, dict):
            yield from _paths(v, prefix + (k,))


PATHS = list(_paths(paper_doc()))
scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.booleans(),
    st.text(max_size=8),
    st.lists(st.floats(-1e3, 1e3), max_size=4),
    st.lists(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3), min_size=3, max_size=3),
    st.dictionaries(st.text(min_size=1, max_size=4), st.integers(), max_size=2),
)
mutation = st.one_of(
    st.tuples(st.just("delete"), st.sampled_from(PATHS), st.none()),
    st.tuples(st.just("replace"), st.sampled_from(PATHS), scalars),
    st.tuples(
        st.just("scale"), st.sampled_from(PATHS), st.sampled_from([0.0, -1.0, 0.5, 2.0, 1e-3, 10.0, 1e6])
    ),
    st.tuples(st.just("add"), st.sampled_from(PATHS), st.text(min_size=1, max_size=6)),
)


# Towards valid files: a real number of the file nudged by at most 3 %, or an optional table dropped. A
# document of these (three of four examples) should generate; the hostile ones above test the refusals.
def _leaf(doc: dict, path: tuple):
    for part in path:
        doc = doc.get(part) if isinstance(doc, dict) else None
    return doc


FLOAT_PATHS = [path for path in PATHS if isinstance(_leaf(paper_doc(), path), float)]
benign = st.one_of(
    st.tuples(st.just("scale"), st.sampled_from(FLOAT_PATHS), st.floats(0.97, 1.03)),
    st.tuples(st.just("delete"), st.just(("limits",)), st.none()),
)
documents = st.sampled_from(("benign", "benign", "benign", "hostile")).flatmap(
    lambda kind: st.lists(benign if kind == "benign" else mutation, min_size=1, max_size=3)
)


def _apply(doc, mut):
    op, path, arg = mut
    node = doc
    for part in path[:-1]:
        node = node.get(part) if isinstance(node, dict) else None
        if not isinstance(node, dict):
            return
    last = path[-1]
    if op == "delete":
        node.pop(last, None)
    elif op == "replace":
        node[last] = arg
    elif op == "scale":
        v = node.get(last)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            node[last] = v * arg
    elif op == "add":
        node["x_" + "".join(c for c in arg if c.isalnum()) or "x_"] = 1.0


def _toml(doc) -> str:
    """TOML with JSON-escaped strings (valid TOML basic strings)."""

    def fix(v):
        if isinstance(v, dict):
            return {
                json.dumps(k)[1:-1] if not k.replace("_", "").isalnum() else k: fix(x) for k, x in v.items()
            }
        return v

    text = dump_toml(fix(doc))
    return text


def test_loader_generates_or_fails_cleanly():
    """Every document generates (and its C compiles) or is refused in one line with exit 2; at least half
    of the examples generate, so the generating branch is tested as much as the refusals."""
    outcomes: list[int] = []
    examples = int(__import__("os").environ.get("TSA_HYPOTHESIS_EXAMPLES", "30"))
    settings(
        max_examples=examples,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.too_slow],
    )(given(documents)(_generates_or_fails_cleanly))(outcomes)
    assert len(outcomes) >= examples // 2, len(outcomes)
    assert outcomes.count(0) >= len(outcomes) / 2, outcomes


def _generates_or_fails_cleanly(outcomes: list[int], mutations) -> None:
    doc = paper_doc()
    for mut in mutations:
        _apply(doc, mut)
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        src = tmp / "p.toml"
        try:
            src.write_text(_toml(doc))
        except (TypeError, ValueError):
            return  # not representable as TOML by our writer
        out = tmp / "out"
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = derive_main(["generate", "--params", str(src), "--out", str(out)])
        leftovers = [p.name for p in tmp.iterdir() if p.name.startswith(".generate-")]
        assert not leftovers
        from hypothesis import event

        event(f"rc={rc}")
        outcomes.append(rc)
        if rc == 0:
            assert (out / "c" / "tsa_controller.c").exists() and (out / "python" / "__init__.py").exists()
            subprocess.run(
                [
                    "gcc",
                    *toolchain.STRICT,
                    "-fsyntax-only",
                    "-I",
                    str(out / "c"),
                    str(out / "c" / "tsa_controller.c"),
                    str(out / "c" / "triad_model.c"),
                ],
                check=True,
            )
        else:
            assert rc == 2
            text = err.getvalue()
            assert text.startswith("error: ") and text.count("\n") == 1, text
            assert " = " in text and "expected" in text
            assert not out.exists()
