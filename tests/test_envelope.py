"""The payload envelope ([envelope]): parsed and checked, and its corners are the plants the synthesis
holds: each corner's plant vector is the follower a parameter file with that mass and centre of mass
describes (checked against that file's own generated D and G)."""

from __future__ import annotations

import numpy as np
import pytest

from derive.functions import build_functions
from derive.params import ParamsError, parse
from derive.synthesis.closed_loop import ClosedLoopModel, Mismatch
from derive.synthesis.tuning import SynthesisConfig

from .conftest import variant_doc


def _doc(**envelope):
    return variant_doc(**{"envelope": envelope, "follower.com": [0.0, 0.0, 0.0067], "follower.mass": 0.067})


def test_envelope_parses_with_its_default_stiffness_scale():
    env = parse(_doc(mass=[0.06, 0.33], com_z=[0.0, 0.05])).envelope
    assert env.mass == (0.06, 0.33) and env.com_z == (0.0, 0.05) and env.stiffness_scale == (0.8, 1.2)
    assert parse(variant_doc()).envelope is None


@pytest.mark.parametrize("envelope, key", [
    ({"mass": [0.1, 0.33], "com_z": [0.0, 0.05]}, "envelope.mass"),          # excludes the file's own mass
    ({"mass": [0.06, 0.33], "com_z": [0.01, 0.05]}, "envelope.com_z"),       # excludes the file's own com_z
    ({"mass": [0.33, 0.06], "com_z": [0.0, 0.05]}, "envelope.mass"),
    ({"mass": [0.06], "com_z": [0.0, 0.05]}, "envelope.mass"),
    ({"mass": [0.06, 0.33]}, "envelope.com_z"),
    ({"mass": [0.06, 0.33], "com_z": [0.0, 0.05], "stiffness_scale": [0.0, 1.2]}, "envelope.stiffness_scale"),
    ({"mass": [0.06, 0.33], "com_z": [0.0, 0.05], "load": 1}, "envelope.load"),
])
def test_a_bad_envelope_is_one_line_naming_the_key(envelope, key):
    with pytest.raises(ParamsError) as err:
        parse(_doc(**envelope), "x.toml")
    assert key in str(err.value) and "\n" not in str(err.value)


def test_the_synthesis_evaluates_every_corner():
    p = parse(_doc(mass=[0.06, 0.33], com_z=[0.0, 0.05], stiffness_scale=[0.9, 1.1]))
    plants = SynthesisConfig().mismatches(p)
    assert plants[0] == Mismatch()
    corners = {(m.stiffness, m.mass, m.com_z) for m in plants[1:]}
    assert corners == {(k, m, c) for k in (0.9, 1.1) for m in (0.06, 0.33) for c in (0.0, 0.05)}


def test_a_corner_plant_is_the_follower_of_that_corner():
    """plant_vector(corner) through the generated triad_mass_parametric and the plant's gravity equals the
    D and G that a parameter file with the corner's follower (mass, com_z, inertia scaled) generates."""
    p = parse(_doc(mass=[0.06, 0.33], com_z=[0.0, 0.05]))
    fns = {s.name: s.function for s in build_functions(p)}
    model = ClosedLoopModel(p, fns)
    mass, com_z = 0.33, 0.05
    scale = mass / p.follower.mass
    inertia = (np.array(p.follower.inertia) * scale).tolist()
    q = parse(variant_doc(**{"follower.mass": mass, "follower.com": [0.0, 0.0, com_z], "follower.inertia": inertia}))
    qf = {s.name: s.function for s in build_functions(q)}
    pv = model.plant_vector(Mismatch(1.1, mass=mass, com_z=com_z))
    rng = np.random.default_rng(27)              # its own draws: the session's generator stays as the other tests had it
    assert pv[0] == pytest.approx(1.1 * p.string.stiffness)
    for _ in range(5):
        th = rng.uniform(-0.3, 0.3, 2)
        np.testing.assert_allclose(np.array(fns["triad_mass_parametric"](th, pv)), np.array(qf["triad_mass"](th)),
                                   rtol=1e-12, atol=1e-15)
        g_plant = -np.array(fns["triad_mass_parametric"](th, pv)) @ np.array(model._free_p(th, pv)).ravel()
        np.testing.assert_allclose(g_plant, np.array(qf["triad_gravity"](th)).ravel(), rtol=1e-10, atol=1e-12)
