"""The payload envelope ([envelope]): parsed and checked, and its corners are the plants the synthesis
holds: each corner's plant vector is the follower a parameter file with that mass and centre of mass
describes (checked against that file's own generated D and G)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from derive.functions import build_functions
from derive.params import ParamsError, parse
from derive.synthesis.closed_loop import ClosedLoopModel, GainSet, Mismatch
from derive.synthesis.criteria import SynthesisConfig

from .conftest import variant_doc


def _doc(**envelope):
    return variant_doc(**{"envelope": envelope, "follower.com": [0.0, 0.0, 0.0067], "follower.mass": 0.067})


def test_envelope_parses_with_its_default_stiffness_scale():
    env = parse(_doc(mass=[0.06, 0.33], com_z=[0.0, 0.05])).envelope
    assert env.mass == (0.06, 0.33) and env.com_z == (0.0, 0.05) and env.stiffness_scale == (0.8, 1.2)
    assert parse(variant_doc()).envelope is None


@pytest.mark.parametrize(
    "envelope, key",
    [
        ({"mass": [0.1, 0.33], "com_z": [0.0, 0.05]}, "envelope.mass"),  # excludes the file's own mass
        ({"mass": [0.06, 0.33], "com_z": [0.01, 0.05]}, "envelope.com_z"),  # excludes the file's own com_z
        ({"mass": [0.33, 0.06], "com_z": [0.0, 0.05]}, "envelope.mass"),
        ({"mass": [0.06], "com_z": [0.0, 0.05]}, "envelope.mass"),
        ({"mass": [0.06, 0.33]}, "envelope.com_z"),
        (
            {"mass": [0.06, 0.33], "com_z": [0.0, 0.05], "stiffness_scale": [0.0, 1.2]},
            "envelope.stiffness_scale",
        ),
        ({"mass": [0.06, 0.33], "com_z": [0.0, 0.05], "load": 1}, "envelope.load"),
    ],
)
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
    q = parse(
        variant_doc(**{"follower.mass": mass, "follower.com": [0.0, 0.0, com_z], "follower.inertia": inertia})
    )
    qf = {s.name: s.function for s in build_functions(q)}
    pv = model.plant_vector(Mismatch(1.1, mass=mass, com_z=com_z))
    rng = np.random.default_rng(27)  # its own draws: the session's generator stays as the other tests had it
    assert pv[0] == pytest.approx(1.1 * p.string.stiffness)
    for _ in range(5):
        th = rng.uniform(-0.3, 0.3, 2)
        np.testing.assert_allclose(
            np.array(fns["triad_mass_parametric"](th, pv)),
            np.array(qf["triad_mass"](th)),
            rtol=1e-12,
            atol=1e-15,
        )
        g_plant = -np.array(fns["triad_mass_parametric"](th, pv)) @ np.array(model._free_p(th, pv)).ravel()
        np.testing.assert_allclose(g_plant, np.array(qf["triad_gravity"](th)).ravel(), rtol=1e-10, atol=1e-12)


def test_the_controller_model_of_an_envelope_is_its_design_point():
    """With [envelope] C2's model carries the design payload (geometric-mean mass, mid com_z, the file's
    inertia scaled by the mass), and a bundle's controller functions equal those of a file whose follower is
    that payload: checked against the separately built file's triad_controller_model."""
    p = parse(_doc(mass=[0.06, 0.33], com_z=[0.0, 0.05]))
    m = (0.06 * 0.33) ** 0.5
    q = parse(
        variant_doc(
            **{
                "follower.mass": m,
                "follower.com": [0.0, 0.0, 0.025],
                "follower.inertia": (np.array(p.follower.inertia) * m / p.follower.mass).tolist(),
            }
        )
    )
    fp = {s.name: s.function for s in build_functions(p)}
    fq = {s.name: s.function for s in build_functions(q)}
    rng = np.random.default_rng(5)
    for _ in range(4):
        th, thd, u = rng.uniform(-0.3, 0.3, 2), rng.uniform(-2, 2, 2), rng.uniform(-50, 50, 2)
        for a, b in zip(
            fp["triad_controller_model"](th, thd, u), fq["triad_controller_model"](th, thd, u), strict=True
        ):
            np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-10, atol=1e-13)
        # the joint's own model stays the file's follower (the plant a user embeds)
        np.testing.assert_allclose(
            np.array(fp["triad_mass"](th)),
            np.array(
                {
                    s.name: s.function
                    for s in build_functions(parse(_doc(mass=[0.06, 0.33], com_z=[0.0, 0.05])))
                }["triad_mass"](th)
            ),
            rtol=0,
            atol=0,
        )
    assert not np.allclose(np.array(fp["triad_mass"](np.zeros(2))), np.array(fq["triad_mass"](np.zeros(2))))


def test_an_adapted_corner_is_c2_at_that_corners_own_follower():
    """control.adapt with [envelope]: the synthesis pairs each corner's plant with C2 at the corner's own pi_b
    (the estimate converged). That closed loop is the loop of a file whose follower is the corner, built there
    by that file's own functions: equal rest tensions and equal one-period maps; without the adaptation the
    same plant under C2's design model is another loop."""
    doc = _doc(mass=[0.06, 0.33], com_z=[0.0, 0.05])
    p = parse({**doc, "control": {**doc["control"], "adapt": True}})
    model = ClosedLoopModel(p, {s.name: s.function for s in build_functions(p)})
    fixed = ClosedLoopModel(parse(doc), {s.name: s.function for s in build_functions(parse(doc))})
    assert model.adaptive and not fixed.adaptive
    mass, com_z = 0.33, 0.05
    inertia = (np.array(p.follower.inertia) * mass / p.follower.mass).tolist()
    q = parse(
        variant_doc(**{"follower.mass": mass, "follower.com": [0.0, 0.0, com_z], "follower.inertia": inertia})
    )
    own = ClosedLoopModel(q, {s.name: s.function for s in build_functions(q)})
    g = GainSet(300.0, 300.0, 1000.0, 30.0)
    corner = Mismatch(1.0, mass=mass, com_z=com_z)
    for th in (np.array([0.1, -0.05]), np.array([-0.15, 0.1])):
        col = own.column_candidates(th)[0]
        np.testing.assert_allclose(
            model.rest_tensions(th, col, replace(corner, adapted=True)),
            own.rest_tensions(th, col),
            rtol=1e-9,
            atol=1e-9,
        )
        M_own = own.matrix(th, g, col)
        np.testing.assert_allclose(
            model.matrix(th, g, col, replace(corner, adapted=True)), M_own, rtol=1e-7, atol=1e-9
        )
        assert not np.allclose(fixed.matrix(th, g, col, corner), M_own, rtol=1e-4, atol=1e-9)
