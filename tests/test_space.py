"""The design space (derive/space.py, params/space.toml) and its sampler: every design is a valid file
inside the declared ranges, physical (inertia, gravity, stroke), and a seed always gives the same designs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from derive.params import ParamsError, parse
from derive.space import SPACE_FILE, load_space, sample, violated

from .conftest import ROOT


@pytest.fixture(scope="module")
def space():
    return load_space(SPACE_FILE)


@pytest.fixture(scope="module")
def designs(space):
    return sample(space, 40, seed=3)


def _get(doc, dotted):
    for part in dotted.split("."):
        doc = doc[part]
    return doc


def test_every_design_loads_inside_the_declared_ranges(space, designs):
    assert space.fixed == {
        "control.feedforward": True,
        "control.soft_start": 0.25,
    }  # [set]: the configuration recommended for a new joint
    for doc in designs:
        p = parse(doc, doc["name"])
        assert p.control.gains == "auto"
        assert p.control.feedforward is True
        assert p.control.soft_start == 0.25
        assert violated(space, p) == ""
        for r in space.ranges:
            v = _get(doc, r.key)
            if r.choices:
                assert v in r.choices
            else:
                assert r.lo * (1 - 1e-3) <= v <= r.hi * (1 + 1e-3), (r.key, v)


def test_every_design_is_physical(space, designs):
    lo, hi = space.derived["unwound_margin"]
    for doc in designs:
        p = parse(doc, doc["name"])
        inertia = np.array(p.follower.inertia)
        principal = np.linalg.eigvalsh(inertia)
        assert np.all(principal > 0)
        assert principal[0] + principal[1] >= principal[2] * (1 - 1e-6)  # the triangle inequality of a body
        box = space.derived["box_side"][1]
        assert principal[2] <= p.follower.mass * 2 * box**2 / 12 * (
            1 + 1e-6
        )  # no larger than its largest box
        g = np.array(p.follower.gravity)
        assert math.isclose(np.linalg.norm(g), 9.81, rel_tol=1e-5)
        assert g[2] <= 1e-9  # tilted at most 90 deg from the axis
        working = p.geometry.l1 + p.geometry.l2 - p.string.f_min / p.string.stiffness
        margin = p.string.unwound_length / working - 1
        assert lo - 1e-6 <= margin <= hi + 1e-6


def test_the_sample_covers_the_space(space, designs):
    """Both output modes, every string count, l2 > 0 and tilted gravity are all drawn."""
    assert {d["control"]["output"] for d in designs} == {"velocity", "current"}
    assert {d["string"]["count"] for d in designs} == {2, 3, 4}
    assert sum(d["geometry"]["l2"] > 0.005 for d in designs) >= 10
    assert max(math.degrees(math.acos(-d["follower"]["gravity"][2] / 9.81)) for d in designs) > 60
    masses = [d["follower"]["mass"] for d in designs]
    assert min(masses) < 0.05 and max(masses) > 0.2


def test_a_seed_gives_the_same_designs_whatever_the_count(space):
    a, b = sample(space, 5, seed=11), sample(space, 9, seed=11)
    assert a == b[:5]
    assert sample(space, 5, seed=12) != a


def test_constraints_reject_what_a_user_would_not_build(space, designs):
    """A string stretched by 16 % of the span at rest (the rule allows 15 %) loads, and the space refuses
    it."""
    import copy

    doc = copy.deepcopy(designs[0])
    p = parse(doc)
    lam0 = p.geometry.l1 + p.geometry.l2
    doc["string"].update(count=2, stiffness=p.string.f_min / (0.16 * lam0), unwound_length=0.84 * lam0 * 1.1)
    assert violated(space, parse(doc)) == "max_rest_stretch"
    doc["string"]["stiffness"] = p.string.f_min / (0.10 * lam0)
    doc["string"]["unwound_length"] = 0.90 * lam0 * 1.1
    assert violated(space, parse(doc)) != "max_rest_stretch"


def test_a_space_key_the_parameter_files_do_not_have_is_one_line(tmp_path):
    text = SPACE_FILE.read_text().replace("[ranges]\n", '[ranges]\n"geometry.rr" = [0.005, 0.016]\n')
    bad = tmp_path / "space.toml"
    bad.write_text(text.replace('base = "params/', f'base = "{ROOT}/params/'))
    with pytest.raises(ParamsError) as err:
        load_space(bad)
    assert "geometry.rr" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    "line, edit, key",
    [
        ('"geometry.r"', '"geometry.r" = [0.016, 0.005]', "ranges.geometry.r"),
        ('"string.radius"', '"string.radius" = [0.0, 4e-4, "log"]', "ranges.string.radius"),
        ('"control.feedforward"', '"control.feedforward" = "yes"', "set.control.feedforward"),
        ('"control.feedforward"', '"control.feedforwrd" = true', "set.control.feedforwrd"),
        ('"control.feedforward"', '"geometry.r" = 0.01', "set.geometry.r"),  # [set] a sampled key
    ],
)
def test_a_bad_space_file_is_one_line_naming_the_key(tmp_path, line, edit, key):
    """The space file with its first line that starts with ``line`` replaced by ``edit``."""
    lines = SPACE_FILE.read_text().splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.startswith(line + " "))
    lines[at] = edit
    bad = tmp_path / "space.toml"
    bad.write_text("\n".join(lines).replace('base = "params/', f'base = "{ROOT}/params/'))
    with pytest.raises(ParamsError) as err:
        load_space(bad)
    assert key in str(err.value) and "\n" not in str(err.value)


def test_a_design_round_trips_through_the_projects_toml_writer(designs):
    import tomllib

    from derive.params import dump_params

    for doc in designs[:5]:
        assert tomllib.loads(dump_params(doc)) == doc
