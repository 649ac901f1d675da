"""The arm's coupled certificate (derive/synthesis/coupled.py): the chain plant with every segment's loop
closed.

Cross-checks: a one-segment arm is the single joint, so its coupled map must have the single-joint map's
spectrum (closed_loop.py, built on triad_plant_parametric) although its plant is the chain's Newton-Euler
(derive/functions/chain.py); the arm's rest at q = 0 is every segment's own rest with its distal segments
lumped (derive/targets/chain.py lumped_bodies), and at every certificate pose the plant is at rest.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from derive.functions import build_functions
from derive.functions import chain as chain_fns
from derive.params import load, parse_as_file
from derive.params.chain import load_chain
from derive.synthesis.arm_gains import scaled
from derive.synthesis.certificate import gain_sets
from derive.synthesis.closed_loop import ClosedLoopModel
from derive.synthesis.coupled import CoupledArm, SegmentGains, poses
from derive.synthesis.loop_types import Mismatch
from derive.targets.chain import lumped_bodies, lumped_follower

from .conftest import ROOT


def _functions(p):
    return {s.name: s.function for s in build_functions(p)}


def _arm(segments, bundles, spacing):
    plant = next(
        s.function
        for s in chain_fns.build_plant(chain_fns.build_chain(list(segments), list(spacing)))
        if s.name == "chain_plant"
    )
    return CoupledArm(plant, bundles, [_functions(b) for b in bundles])


@pytest.mark.parametrize("name", ["paper.toml", "paper_simulation.toml"])  # velocity and current mode
def test_one_segment_arm_is_the_single_joint(name):
    p = load(ROOT / "params" / name)
    arm = _arm([p], [p], [])
    model = ClosedLoopModel(p, _functions(p))
    for which, g in gain_sets(p).items():
        for pose in (np.zeros(2), np.array([0.1, -0.05]), np.array([-0.08, 0.12])):
            col = model.column_candidates(pose)[0]
            single = np.linalg.eigvals(model.matrix(pose, g, col))
            coupled = np.linalg.eigvals(arm.matrix(pose, [g], [col]))
            # The coupled map also carries the states that drive nothing (zero eigenvalues).
            big = lambda ev: np.sort_complex(ev[np.abs(ev) > 1e-6])  # noqa: E731
            assert big(coupled) == pytest.approx(big(single), abs=1e-8), (name, which, pose)


def _arm3_with_gains():
    chain = load_chain(ROOT / "params" / "arm3.toml")
    bundles = []  # arm3's segments are params/paper.toml, whose printed gains are manual
    for k, (seg, body) in enumerate(zip(chain.segments, lumped_bodies(chain), strict=True)):
        doc = {**seg.raw, "follower": lumped_follower(seg.raw["follower"], body)}
        bundles.append(parse_as_file(doc, f"arm3#segment_{k + 1}"))
    return chain, bundles


def test_arm_rests_at_every_pose_and_is_the_segments_own_rest_straight():
    chain, bundles = _arm3_with_gains()
    arm = _arm(chain.segments, bundles, chain.spacing)
    gains = [gain_sets(b)["tracking"] for b in bundles]
    assert len(arm.poses) == 7 and not any(arm.poses[0])
    for pose in arm.poses:
        assert arm.residual(pose, gains) < 1e-6, pose
    x, _ = arm._rest(np.zeros(2 * chain.n), gains, [c[0] for c in arm.columns(np.zeros(2 * chain.n))])
    own = np.concatenate(
        [
            m.linear_plant(np.zeros(2), g, m.column_candidates(np.zeros(2))[0], Mismatch())[0]
            for m, g in zip(arm.models, gains, strict=True)
        ]
    )
    assert x == pytest.approx(own, rel=1e-9, abs=1e-12)


def test_poses_and_scaling():
    ps = poses(2, 0.1)
    assert len(ps) == 7 and all(np.max(np.abs(p)) <= 0.1 + 1e-15 for p in ps)
    assert {tuple(np.sign(p).astype(int)) for p in ps[1:3]} == {(1, 0, 1, 0), (-1, 0, -1, 0)}
    p = load(ROOT / "params" / "paper.toml")
    g = gain_sets(p)["tracking"]
    h = scaled(g, 0.5, 0.25)
    assert (h.kp, h.ki, h.kd, h.kps, h.kw) == pytest.approx((g.kp / 4, g.ki / 8, g.kd / 2, g.kps / 4, g.kw))
    assert SegmentGains(g, g) == SegmentGains(replace(g), replace(g))


def test_fast_matrix_equals_casadis_linearisation():
    chain, bundles = _arm3_with_gains()
    arm = _arm(chain.segments, bundles, chain.spacing)
    rng = np.random.default_rng(3)
    for pose in arm.poses[:3]:
        cols = [c[0] for c in arm.columns(pose)]
        for which in ("windup", "tracking"):
            gains = [
                scaled(gain_sets(b)[which], float(rng.uniform(0.2, 1)), float(rng.uniform(0.2, 1)))
                for b in bundles
            ]
            fast, ref = arm.matrix(pose, gains, cols), arm.matrix_casadi(pose, gains, cols)
            assert fast == pytest.approx(ref, rel=1e-9, abs=1e-9 * np.max(np.abs(ref)))


def test_arm3_keeps_its_segments_own_gains():
    """The shipped arm holds coupled with the gains each segment's synthesis gives it: no search, no change.
    Its windup arm grows slowly (a startup transient), within the windup bound, which is what admits it."""
    from derive.synthesis.arm_gains import stabilise, windup_bound
    from derive.targets.chain import segment_params

    chain = load_chain(ROOT / "params" / "arm3.toml")
    bundles = [segment_params(chain, k, body) for k, body in enumerate(lumped_bodies(chain))]
    res = stabilise(_arm(chain.segments, bundles, chain.spacing))
    assert res.holds and res.searched == 0
    assert res.sets == tuple(SegmentGains(**gain_sets(b)) for b in bundles)
    assert res.tracking < 1 < res.windup <= windup_bound(chain.segments[0].control.dt)


def _at_rest_faults(out, chain, seconds=2.0):
    """First fault time (s) of the arm held at its resting tip on the compiled chain plant, or None. The tip
    setpoint is nudged 10 um sideways for the first 0.1 s, so that every axis leaves its windup set (at its
    error's first zero crossing) and the arm rests on its tracking gains."""
    from validate.loop.chain import ChainLoop

    loop = ChainLoop(out, chain=chain)
    rate = loop.params[0].control.rate
    p = np.tile(loop.rest_tip(), (int(seconds * rate), 1))
    p[: int(0.1 * rate), 0] += 1e-5
    log = loop.run(p, np.zeros_like(p), np.zeros_like(p))
    faults = log[:, [loop.columns.index(f"faults_{k + 1}") for k in range(loop.n)]]
    bad = np.any(faults != 0, axis=1)
    return float(log[np.argmax(bad), 0]) if bad.any() else None


def test_a_pair_that_holds_alone_but_not_together_is_scaled_until_it_does(tmp_path, monkeypatch):
    """Segments 2-3 of the zoo's arm_1_4: coupled with their own gains the arm is unstable at rest, and the
    compiled plant faults there; derive chain's search scales a C1 pole down until the certificate holds,
    and the compiled plant then rests fault-free."""
    import derive.targets.chain as tc
    from derive.synthesis.arm_gains import Stabilised, windup_bound

    chain = load_chain(ROOT / "tests" / "fixtures" / "arms" / "arm_1_4_distal" / "arm.toml")
    info = tc.generate_chain(chain, tmp_path / "scaled")
    c = info["coupled"]
    assert c["tracking_radius_alone"] > 1.005
    assert (
        c["tracking_radius"] < 1 and c["windup_radius"] <= windup_bound(1 / chain.rate) and c["searched"] > 0
    )
    scales = [v for s in c["scales"] for v in s.values()]
    assert all(v <= 1 for v in scales) and min(scales) < 0.9
    assert _at_rest_faults(tmp_path / "scaled", chain) is None

    def own_gains(arm):  # the segments' own gains, as derive chain wrote them before the certificate
        own = tuple(SegmentGains(**gain_sets(b)) for b in arm.bundles)
        t, w = arm.radii(own)
        return Stabilised(own, t, w, t, w, tuple((1.0, 1.0) for _ in own), 0, True)

    monkeypatch.setattr(tc, "stabilise", own_gains)
    tc.generate_chain(chain, tmp_path / "own")
    fault = _at_rest_faults(tmp_path / "own", chain)
    assert fault is not None and fault < 2.0


def test_a_mismatch_corner_without_a_rest_is_reported_not_raised():
    """chain.json's mismatch report is not required: a corner whose arm cannot rest inside the stroke
    window (the arm zoo's arm_1_19, K_L x 0.8 and payload x 1.2 of a certified arm) is a row with no radii
    and the reason, where derive chain used to end in a traceback."""
    import derive.targets.chain as tc
    from derive.synthesis.loop_types import NoEquilibrium

    class Corner:
        def __init__(self, rests: bool):
            self.rests = rests

        def radii(self, sets):
            if not self.rests:
                raise NoEquilibrium("the arm at q = [0.0, 0.0]: no rest inside the stroke window")
            return 0.99, 1.0

    class Arm:
        def on_plant(self, plant):
            return Corner(plant)

    assert tc._corner_radii(Arm(), (), True) == {"tracking_radius": 0.99, "windup_radius": 1.0}
    row = tc._corner_radii(Arm(), (), False)
    assert row["tracking_radius"] is None and row["windup_radius"] is None and "no rest" in row["no_rest"]
