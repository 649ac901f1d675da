"""Cache keys (derive/cache_key.py): every cache changes its key when anything the product depends on
changes: the parameter file, any module of derive/ (the model, the functions, the synthesis) or a template."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from derive import cache_key as ck
from derive.params import load, parse
from derive.synthesis import resolve as rs

from .conftest import PARAMS

# A cache entry no synthesis gives (k_ps = 1): served only by a cache hit.
PLANTED = {
    "kps": 1.0,
    "kw": 0.0,
    "windup": {"kp": 1.0, "ki": 1.0, "kd": 1.0},
    "tracking": {"kp": 2.0, "ki": 2.0, "kd": 2.0},
}


@pytest.fixture()
def scratch_generator(tmp_path, monkeypatch):
    """A copy of derive/ and templates/ whose files the test may edit; the module reads it instead."""
    shutil.copytree(ck.DERIVE, tmp_path / "derive", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ck.TEMPLATES, tmp_path / "templates")
    monkeypatch.setattr(ck, "ROOT", tmp_path)
    monkeypatch.setattr(ck, "DERIVE", tmp_path / "derive")
    monkeypatch.setattr(ck, "TEMPLATES", tmp_path / "templates")
    return tmp_path


@pytest.mark.parametrize(
    "edited",
    [
        "derive/model/kinematics.py",
        "derive/functions/plant.py",
        "derive/synthesis/tuning.py",
        "templates/c/tsa_controller.c.jinja",
    ],
)
def test_an_edit_anywhere_in_the_generator_changes_the_synthesis_key(scratch_generator, edited):
    p = load(PARAMS / "paper_auto.toml")
    before = rs._key(p)
    assert rs._key(p) == before  # deterministic
    with (scratch_generator / edited).open("a") as f:
        f.write("\n# an edit\n")
    assert rs._key(p) != before


def test_the_parameter_file_and_its_content_change_the_key():
    a, b = load(PARAMS / "paper_auto.toml"), load(PARAMS / "mass_none.toml")
    assert rs._key(a) != rs._key(b)
    assert ck.cache_key(a.sha256) != ck.cache_key(b.sha256)
    assert ck.cache_key("x", "y") != ck.cache_key("xy")  # parts are separated, not concatenated


def test_an_edit_of_the_model_serves_no_stale_gains(scratch_generator, tmp_path):
    """resolve() with a cache: a cached entry is used while the generator is unchanged, and ignored
    once derive/model/ changes (the stale entry is planted with different gains)."""
    p = load(PARAMS / "paper_auto.toml")
    cache = tmp_path / "cache"
    cache.mkdir()
    (cache / f"{p.name}-{rs._key(p)}.json").write_text(json.dumps(PLANTED))
    assert rs.resolve(p, cache=cache).control.kps == 1.0  # served from the cache
    with (scratch_generator / "derive/model/dynamics.py").open("a") as f:
        f.write("\n# the model changed\n")
    assert not (cache / f"{p.name}-{rs._key(p)}.json").exists()  # a fresh key: resolve would synthesize


def test_a_renamed_copy_finds_the_gains_of_its_original(tmp_path):
    """The synthesis key leaves out the file's name (the gains are of its hardware): a copy under another
    name is served the planted entry of the original; a copy with one number changed is not."""
    from derive.params import dump_params

    p = load(PARAMS / "paper_auto.toml")
    cache = tmp_path / "cache"
    cache.mkdir()
    (cache / f"{p.name}-{rs._key(p)}.json").write_text(json.dumps(PLANTED))
    renamed = parse({**p.raw, "name": "another_name"}, "copy.toml")
    assert renamed.name != p.name and rs._key(renamed) == rs._key(p)
    assert rs.resolve(renamed, cache=cache).control.kps == 1.0
    changed = dict(
        p.raw, name="another_name", string=dict(p.raw["string"], f_min=p.raw["string"]["f_min"] + 0.5)
    )
    assert rs._key(parse(changed, "changed.toml")) != rs._key(p)
    assert dump_params(renamed.raw) != dump_params(p.raw)


def test_cached_functions_generate_the_same_c_as_a_fresh_derivation(tmp_path):
    """build_by_kind's cache (build/functions/): served back, every function writes the same C as the
    fresh derivation and evaluates the same; another number of the file is another entry."""
    import casadi as ca
    import numpy as np

    from derive import functions as fs

    p = load(PARAMS / "paper_auto.toml")
    fresh = fs.build_by_kind(p, cache=tmp_path)
    assert len(list(tmp_path.glob("*.json"))) == 1
    served = fs.build_by_kind(p, cache=tmp_path)

    def c_text(fn):
        cg = ca.CodeGenerator("f.c", {"with_header": True})
        cg.add(fn)
        return cg.dump()

    for kind in fs.KINDS:
        assert [s.name for s in served[kind]] == [s.name for s in fresh[kind]] and served[kind]
        for a, b in zip(fresh[kind], served[kind], strict=True):
            assert a.doc == b.doc and c_text(a.function) == c_text(b.function), a.name
            args = [
                np.linspace(0.1, 0.3, a.function.size1_in(i) * a.function.size2_in(i)).reshape(
                    a.function.size_in(i), order="F"
                )
                for i in range(a.function.n_in())
            ]
            for x, y in zip(a.function.call(args), b.function.call(args), strict=True):
                assert np.array_equal(np.array(x), np.array(y), equal_nan=True), a.name
    heavier = parse(
        dict(p.raw, follower=dict(p.raw["follower"], mass=p.raw["follower"]["mass"] * 2)), "heavy.toml"
    )
    assert fs._key(heavier) != fs._key(p)
    assert fs._key(p, "float") != fs._key(p)  # a float bundle's polynomials are its own
    assert fs._key(parse(p.raw, "elsewhere.toml")) == fs._key(
        p
    )  # where the file was read from is not part of it


def _fake_search(calls: list, radius: float, seconds: float = 0.0):
    """A stand-in for tuning.synthesize that counts its calls (the real search takes seconds to minutes)."""
    import time
    from types import SimpleNamespace

    from derive.params import Gains

    def synthesize(p, functions, progress=None):
        calls.append(p.name)
        time.sleep(seconds)
        return SimpleNamespace(
            kps=123.0,
            kw=0.0,
            windup=Gains(10.0, 20.0, 3.0),
            tracking=Gains(40.0, 80.0, 6.0),
            omega=2.0,
            robust_radius=radius,
            searched=1,
            windup_ratio=0.5,
            motor_damping=0.7,
            c1_damping=None,
            noise_margin=1.0,
            drive_noise_gain=1.0,
            limit=f"best robust spectral radius {radius}",
        )

    return synthesize


def test_a_refusal_is_cached_and_refused_again_with_the_same_line(tmp_path, monkeypatch):
    """A refused file costs its search once: the second resolve (or a renamed copy's) raises the same line
    without searching (a refusal searches every fallback, minutes for some zoo designs)."""
    from derive.synthesis import tuning

    calls: list = []
    monkeypatch.setattr(tuning, "synthesize", _fake_search(calls, 1.004))
    p = load(PARAMS / "paper_auto.toml")
    with pytest.raises(rs.SynthesisError) as first:
        rs.resolve(p, functions={}, cache=tmp_path)
    with pytest.raises(rs.SynthesisError) as again:
        rs.resolve(p, functions={}, cache=tmp_path)
    assert calls == ["paper_auto"] and str(again.value) == str(first.value)
    assert "best robust spectral radius 1.004" in str(again.value)
    copy = parse({**p.raw, "name": "renamed"}, source="renamed.toml")
    with pytest.raises(rs.SynthesisError, match=r"^renamed\.toml: .*1\.004\)$"):
        rs.resolve(copy, functions={}, cache=tmp_path)
    assert calls == ["paper_auto"]


def test_one_search_per_key_when_two_ask_at_once(tmp_path, monkeypatch):
    """Two callers of the same key at the same time (the suite's workers, a zoo's): the second waits for the
    first's entry instead of searching again, and both get its gains."""
    import threading

    from derive.synthesis import tuning

    calls: list = []
    monkeypatch.setattr(tuning, "synthesize", _fake_search(calls, 0.9, seconds=0.5))
    p = load(PARAMS / "paper_auto.toml")
    got: list = []
    threads = [
        threading.Thread(target=lambda: got.append(rs.resolve(p, functions={}, cache=tmp_path)))
        for _ in range(2)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(calls) == 1 and len(got) == 2
    assert got[0].control.kps == got[1].control.kps == 123.0


def test_a_refusal_crossing_a_process_keeps_its_reason_whole():
    """A worker's refusal reaches the parent pickled as its message: the reason, parentheses of its own
    included, is the one raised (what a cache entry and the CLI line are made of)."""
    import pickle

    reason = "no gain set within the sensor-noise bound is stable even in the small (least radius 1.013)"
    err = pickle.loads(pickle.dumps(rs.SynthesisError("zoo_1_2.toml", None, reason)))
    assert err.reason == reason and str(err).endswith(f"({reason})")


def test_an_object_is_rebuilt_exactly_when_what_it_includes_changes(tmp_path, monkeypatch):
    """derive/codegen/objects.py (through validate.loop.clib) keys an object on its source, the headers it
    includes (transitively, quoted) and the flags: a header it does not include (another bundle's
    tsa_config.h) or the folder it lives in leaves the object as it was; an edit of an included header,
    however deep, rebuilds it."""
    from derive.codegen import objects
    from validate.loop import clib

    monkeypatch.setattr(objects, "BUILD", tmp_path / "clib")

    def bundle(name: str, depth_value: int, config_value: int) -> Path:
        d = tmp_path / name
        d.mkdir()
        (d / "model.c").write_text('#include "outer.h"\nint model(void) { return DEPTH; }\n')
        (d / "outer.h").write_text('#include "inner.h"\n')
        (d / "inner.h").write_text(f"#define DEPTH {depth_value}\n")
        (d / "config.h").write_text(f"#define CONFIG {config_value}\n")  # included by nothing here
        return d

    a, b, c = bundle("a", 1, 1), bundle("b", 1, 2), bundle("c", 2, 1)
    assert [h.name for h in clib.included_headers(a / "model.c", [a])] == ["inner.h", "outer.h"]
    obj_a = clib.compile_object(a / "model.c", [a])
    assert obj_a.parent == tmp_path / "clib"
    assert clib.compile_object(b / "model.c", [b]) == obj_a  # another config.h, another folder
    assert clib.compile_object(c / "model.c", [c]) != obj_a  # inner.h, two levels down
    assert clib.compile_object(a / "model.c", [a], ["-DX=1"]) != obj_a  # the flags


def test_fault_thresholds_are_not_in_the_synthesis_key():
    """A variant with other fault thresholds (the noisy-sensor scenarios raise limits.stuck_change) finds its
    original's gains; a limit the synthesis reads (the motor-angle floor of the stroke window) does not."""
    from derive.params import dump_params

    doc = load(PARAMS / "paper_auto.toml").raw
    p = parse(doc, "a.toml")
    noisy = parse(
        {**doc, "limits": {**doc.get("limits", {}), "stuck_change": 0.05, "slack_time": 0.1}}, "b.toml"
    )
    wider = parse({**doc, "limits": {**doc.get("limits", {}), "motor_angle_min": 7.0}}, "c.toml")
    assert rs._key(noisy) == rs._key(p) != rs._key(wider)
    assert dump_params(noisy.raw) != dump_params(p.raw)


def test_functions_synthesis_and_certificate_read_none_of_the_fault_check_keys():
    """Why FAULT_CHECK_ONLY may leave the keys: every attribute of [limits] the model's functions (built from
    the file, no cache), a whole synthesis (every tier of the search) and the certificate read is recorded,
    and none of them is one of those keys, while the limits they do read are seen (the recorder works)."""
    import sys
    from dataclasses import fields, replace

    from derive.functions import build_by_kind
    from derive.params.sections import FAULT_CHECK_ONLY, Limits
    from derive.synthesis.certificate import certify

    read: set[str] = set()

    class Recording(Limits):
        def __getattribute__(self, name: str):
            # a read by code, not by the dataclass' own field-wise methods (eq, hash, repr, replace)
            where = sys._getframe(1).f_code.co_filename
            if not name.startswith("__") and where != "<string>" and not where.endswith("dataclasses.py"):
                read.add(f"{name} {where}:{sys._getframe(1).f_code.co_name}")
            return super().__getattribute__(name)

    p = load(PARAMS / "paper_auto.toml")
    p = replace(p, limits=Recording(**{f.name: getattr(p.limits, f.name) for f in fields(Limits)}))
    read.clear()
    functions = {s.name: s.function for kind in build_by_kind(p, cache=None).values() for s in kind}
    resolved = rs.resolve(p, functions, cache=None)
    certify(resolved, functions)
    names = {r.split()[0] for r in read}
    assert {"motor_angle_min", "motor_angle_max", "joint_angle"} <= names
    assert not names & set(FAULT_CHECK_ONLY), sorted(r for r in read if r.split()[0] in FAULT_CHECK_ONLY)
    assert set(FAULT_CHECK_ONLY) <= {f.name for f in fields(Limits)}


def test_the_certificate_is_cached_by_content(tmp_path):
    """certify_cached: a renamed copy with other fault thresholds reads the entry its original wrote (a
    planted entry proves the read); another gain is another entry."""
    from dataclasses import replace

    from derive.synthesis import certificate as cert

    p = rs.resolve(load(PARAMS / "paper_auto.toml"))
    copy = replace(p, name="other", limits=replace(p.limits, stuck_change=0.05))
    key = ck.cache_key("certificate", p.content_key())
    assert ck.cache_key("certificate", copy.content_key()) == key
    (tmp_path / f"{key}.json").write_text(json.dumps({"planted": True}))
    assert cert.certify_cached(copy, {}, cache=tmp_path) == {"planted": True}
    faster = replace(p, control=replace(p.control, kps=2 * p.control.kps))
    assert ck.cache_key("certificate", faster.content_key()) != key


def test_no_module_of_the_model_the_functions_or_the_synthesis_names_a_fault_check_key():
    """The recorder above follows one file's path; this covers every path: no module of derive/model,
    derive/functions or derive/synthesis reads a key of FAULT_CHECK_ONLY by name (as an attribute or a
    string)."""
    import re

    from derive.params.sections import FAULT_CHECK_ONLY

    pattern = re.compile(r"(\.|[\"'])(" + "|".join(FAULT_CHECK_ONLY) + r")\b")
    hits = [
        f"{f.relative_to(ck.DERIVE)}: {m.group(0)}"
        for folder in ("model", "functions", "synthesis")
        for f in sorted((ck.DERIVE / folder).rglob("*.py"))
        for m in pattern.finditer(f.read_text())
    ]
    assert not hits, hits
    assert pattern.search((ck.DERIVE / "targets" / "bundle" / "context.py").read_text())  # the bundle does
