"""The design zoo (validate/experiments/zoo.py): the toolchain on joints other than the paper's.

A seeded sample of the design space (both output modes, l2 > 0 among them) through every stage, the
designs that once failed kept as fixtures, and every `derive` subcommand on every shipped parameter
file: each either works or refuses in one line that names what to change, never a traceback."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from derive.space import load_space, sample
from validate.experiments import zoo

from .conftest import ROOT

SEED = 4  # the suite's fixed sample: six designs, both output modes, l2 > 0 among them
KEY_NAMES = ("string.", "motor.", "follower", "geometry.", "control.", "limits.", "drive.", "[envelope]")


def _one_line_naming_a_key(reason: str) -> bool:
    return "\n" not in reason and "Traceback" not in reason and any(k in reason for k in KEY_NAMES)


@pytest.fixture(scope="module")
def sampled(tmp_path_factory):
    docs = sample(load_space(), 6, SEED)
    out = tmp_path_factory.mktemp("zoo")
    # the identification on two velocity designs with l2 > 0, every target on the current-mode one: the slow
    # stages on different designs, so the two workers share them
    doc = zoo.zoo(
        ROOT / "params" / "space.toml",
        6,
        SEED,
        out,
        workers=2,
        identify={"zoo_4_1", "zoo_4_3"},
        targets={"zoo_4_0"},
        designs=docs,
        short=True,
    )
    print(
        "\n".join(f"{r['name']} {r['metrics']['mode']} {r['status']}: {r['reason']}" for r in doc["designs"])
    )
    return docs, doc


def test_the_sample_spans_both_modes_and_l2(sampled):
    docs, _ = sampled
    assert {d["control"]["output"] for d in docs} == {"velocity", "current"}
    assert any(d["geometry"]["l2"] > 0.002 for d in docs)


def test_no_design_ends_in_a_traceback_and_refusals_name_the_key(sampled):
    _, doc = sampled
    assert doc["summary"]["tracebacks"] == 0, [
        (r["name"], r["reason"]) for r in doc["designs"] if r["status"] == "traceback"
    ]
    for r in doc["designs"]:
        if r["status"] == "refused":
            assert _one_line_naming_a_key(r["reason"]), r["reason"]


def test_generated_designs_hold_and_their_targets_build(sampled):
    """Every generated design's certificate holds and `both` runs fault-free; the design that went through
    every target got exit 0 from each."""
    _, doc = sampled
    generated = [r for r in doc["designs"] if r["status"] in ("held", "generated")]
    assert generated
    for r in generated:
        m = r["metrics"]
        assert m["holds"] and m["spectral_radius"] < 1, r["name"]
        assert m["both"]["faults"] == 0, (r["name"], m["both"])
        assert m["both"]["max_error_deg"] <= zoo.GOALS["both_max_error_deg"], (r["name"], m["both"])
    with_targets = [r for r in generated if "targets" in r["metrics"]]
    for r in with_targets:
        assert set(r["metrics"]["targets"]) == set(zoo.TARGETS) and not any(r["metrics"]["targets"].values())


def test_identification_recovers_strings_and_first_moment(sampled):
    """On the identified designs (l2 > 0 included): K_L and r_s within 3 %, the first moment within 5 %."""
    docs, doc = sampled
    rows = [r for r in doc["designs"] if "identify" in r["metrics"]]
    assert {r["name"] for r in rows} == {"zoo_4_1", "zoo_4_3"}
    assert all(r["params"]["geometry"]["l2"] > 0.01 for r in rows)
    for r in rows:
        ident = r["metrics"]["identify"]
        assert ident["stiffness_rel_error"] <= zoo.GOALS["strings_rel_error"], (r["name"], ident)
        assert ident["radius_rel_error"] <= zoo.GOALS["strings_rel_error"], (r["name"], ident)
        assert ident["first_moment_rel_error"] <= zoo.GOALS["follower_rel_error"], (r["name"], ident)


def test_the_zoo_document_orders_refusals_and_worst_first(sampled):
    _, doc = sampled
    rank = {"traceback": 0, "refused": 1, "generated": 2, "held": 3}
    ranks = [rank[r["status"]] for r in doc["designs"]]
    assert ranks == sorted(ranks)
    s = doc["summary"]
    assert s["designs"] == 6 and s["generated"] + s["refused"] + s["tracebacks"] == 6
    assert s["held"] + s["missed_goals"] == s["generated"]
    json.dumps(doc, allow_nan=False)  # the document is JSON (no NaN)


def test_generated_designs_on_mujoco_follow_the_compiled_plant(sampled):
    """Checked independently: one generated design per output mode runs `both` on the plant whose joint is
    MuJoCo's (its MJCF export) and stays within 0.1 deg of the compiled plant's angles."""
    import numpy as np

    from validate.experiments import runner
    from validate.experiments.scenarios import SCENARIOS

    _, doc = sampled
    checked = set()
    for r in doc["designs"]:
        mode = r["params"]["control"]["output"]
        if r["status"] not in ("held", "generated") or mode in checked:
            continue
        pf = Path(doc["directory"]) / r["name"] / f"{r['name']}.toml"
        a = runner.run(SCENARIOS["both"], pf, short=True)
        b = runner.run(SCENARIOS["both"], pf, short=True, engine="mujoco")
        gap = np.degrees(np.max(np.abs(a.log.stack("theta", 2) - b.log.stack("theta", 2))))
        assert gap <= 0.1, (r["name"], mode, gap)
        checked.add(mode)
    assert checked == {"velocity", "current"}


def test_the_figure_and_the_report_section_show_the_designs(sampled, tmp_path):
    """The figure's panels are the parameters most rank-correlated with the error (in that order), and the
    report lists every design with its status and the summary's counts."""
    from validate.report import page
    from validate.report.zoo_figure import FEATURES, explaining_features, zoo_figure

    _, doc = sampled
    feats = explaining_features(doc["designs"])
    assert len(feats) == 3 and all(name in FEATURES for name, _ in feats)
    assert [abs(r) for _, r in feats] == sorted((abs(r) for _, r in feats), reverse=True)
    assert zoo_figure(doc, tmp_path / "zoo_tracking.png").stat().st_size > 10_000
    html = page.write(
        tmp_path, {"scenarios": {}, "zoo": {**doc, "figure": "zoo_tracking.png"}}, {}, []
    ).read_text()
    for r in doc["designs"]:
        assert r["name"] in html
    assert f"{doc['summary']['generated']} generated" in html and "zoo_tracking.png" in html


@pytest.mark.parametrize(
    "argv, key", [(["--samples", "0"], "--samples"), (["--space", "nope.toml"], "space")]
)
def test_bad_zoo_input_is_one_line_and_exit_2(argv, key, tmp_path, capsys):
    from validate.__main__ import main

    assert main(["zoo", *argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and key in err and "\n" not in err
    assert not (tmp_path / "out").exists()


STARTUP_FIXTURES = ("top_heavy_velocity", "weak_current_drive")


@pytest.mark.parametrize("name", STARTUP_FIXTURES)
def test_formerly_faulting_startups_reach_tracking_and_settle(name):
    """Issue #27: designs whose certificate held but faulted in startup_supported (the follower held until its
    strings carry it, then let go) run it fault-free, both axes switch to tracking, and over the last 0.25 s
    the joint is within 0.05 deg of its setpoint with no motor command at its limit (not a saturated limit
    cycle that merely outlasts the 3 s). top_heavy_velocity faulted at the windup -> tracking switch (bumpless
    transfer); weak_current_drive at the pretension's hand-off (its winding rate, derive/constants.py
    pretension_rate)."""
    import numpy as np

    from derive.params import load
    from validate.experiments import runner
    from validate.experiments.scenarios import SCENARIOS

    pf = ROOT / "tests" / "fixtures" / "zoo" / f"{name}.toml"
    r = runner.run(SCENARIOS["startup_supported"], pf)
    m, log = r.metrics, r.log
    assert m["faults"] == 0, (m["faults"], m["first_fault_s"])
    assert all(s is not None for s in m["tracking_switch_s"]), m["tracking_switch_s"]
    p = load(pf)
    limit = p.motor.max_velocity if p.control.output == "velocity" else p.motor.max_current
    late = log["t"] > log["t"][-1] - 0.25
    err = np.degrees(np.abs(log.stack("q", 2) - log.stack("theta", 2)))[late]
    assert err.max() < 0.05, err.max()
    assert not np.any(np.abs(log.stack("cmd", 3)[late]) >= limit * (1 - 1e-9))


def test_below_the_pretension_floor_the_loop_never_starts():
    """The synthesis' pretension floor (criterion 4, derive/synthesis/criteria.py Evaluator.pretension_kps)
    against the bundle and the plant: weak_current_drive's C bundle with k_ps a quarter below the bound
    without its margin stalls in the pretension (C4's P loop cannot wind a string to its target against the
    motor's holding torque), so the hand never lets go and neither axis ever tracks; 5 % above it winds the
    strings and the joint goes to its setpoint (its synthesized k_ps, above the margin, is the test above).
    The bound is static, so sufficient: between the two (from about 0.85 of it here) a winding motor's
    momentum can carry a string through its last hundredth of f_min."""
    import numpy as np

    from derive.functions import build_functions
    from derive.params import load
    from derive.synthesis.closed_loop import ClosedLoopModel
    from derive.synthesis.criteria import Evaluator, SynthesisConfig
    from validate.experiments import runner
    from validate.experiments.scenarios import SCENARIOS

    pf = ROOT / "tests" / "fixtures" / "zoo" / "weak_current_drive.toml"
    p, cfg = load(pf), SynthesisConfig()
    model = ClosedLoopModel(p, {s.name: s.function for s in build_functions(p)})
    bound = Evaluator(model, [np.zeros(2)], cfg).pretension_kps / cfg.pretension_margin
    final = {}
    for scale in (0.75, 1.05):
        r = runner.run(SCENARIOS["startup_supported"], pf, overrides={"TSA_KPS": scale * bound})
        late = r.log["t"] > r.log["t"][-1] - 0.25
        final[scale] = np.degrees(np.abs(r.log.stack("theta", 2)[late])).max()
        if scale < 1:
            assert r.metrics["tracking_switch_s"] == [None, None], r.metrics["tracking_switch_s"]
    assert final[0.75] > 1.0 and final[1.05] < 0.5, final  # held at (1.72, -1.15) deg; the setpoint is 0


def test_a_supported_velocity_mode_startup_is_let_go_and_settles():
    """tests/fixtures/zoo/stalled_velocity_pretension.toml (zoo seed 1, sample 7), startup_supported, run as
    long as the zoo runs it (zoo._long_enough), ends settled, as the zoo's goal asks. It did not while the
    hand let go only once every string carried what the bundle asked within PRETENSION_TOL: once the
    pretension had ended, C1's integral wound up against the held joint, the ask ramped, and velocity mode's
    C4, a P loop on force, follows a ramp a constant lag behind (0.08 N here), so the hand never let go. The
    release is the firmware's own signal now (PREFIX_controller_pretensioned)."""
    import numpy as np

    from validate.experiments import runner, zoo
    from validate.experiments.scenarios import SCENARIOS

    pf = ROOT / "tests" / "fixtures" / "zoo" / "stalled_velocity_pretension.toml"
    r = runner.run(zoo._long_enough(SCENARIOS["startup_supported"], pf), pf)
    assert r.metrics["faults"] == 0
    late = r.log["t"] > r.log["t"][-1] - zoo.SETTLED_WINDOW
    assert np.degrees(np.abs(r.log.stack("theta", 2)[late])).max() <= zoo.GOALS["both_max_error_deg"]


def test_a_joint_that_rests_only_near_centre_is_told_why(tmp_path):
    """tests/fixtures/limits/reach_limited_current.toml (zoo seed 1, sample 80): its certificate holds, but
    only within the joint's reach, ±0.0563 rad along an axis, because beyond it a motor would have to hold its
    string with more than K_t I_s. derive generate says so in one note naming the key, the certificate gives
    the point and the reason (grid.reach_limit) just beyond grid.theta_max_rad, and a zoo row whose scenario
    asks for more than the reach says it did; the paper's joint rests across the whole grid and gets none."""
    from derive.synthesis.criteria import SynthesisConfig

    pf = ROOT / "tests" / "fixtures" / "limits" / "reach_limited_current.toml"
    rc, err = zoo._cli("derive", ["generate", "--params", str(pf), "--out", str(tmp_path / "gen")])
    assert rc == 0, err
    notes = [line for line in err.splitlines() if line.startswith("note:")]
    assert len(notes) == 1 and "motor.max_current" in notes[0], err
    grid = json.loads((tmp_path / "gen" / "stability.json").read_text())["grid"]
    w, limit = grid["theta_max_rad"], grid["reach_limit"]
    assert 0 < w < SynthesisConfig().grid_half_width
    assert sorted(abs(v) for v in limit["theta"]) == pytest.approx([0.0, w + 1e-3])
    held, asked = float(limit["reason"].split(" with ")[1].split()[0]), float(limit["reason"].split()[-3])
    assert held > asked  # mN m: the torque the string asks of the motor, beyond what it holds
    m = {"reach_rad": w, "holds": True, "both": {"faults": 2, "first_fault_s": 2.6, "setpoint_max_rad": 0.1}}
    assert f"beyond the joint's reach of +-{w:.3g} rad" in zoo.missed_goals(m)
    m["both"]["setpoint_max_rad"] = 0.5 * w
    assert "reach" not in zoo.missed_goals(m)
    paper = json.loads((ROOT / "generated" / "stability.json").read_text())["grid"]
    assert paper["reach_limit"] is None and paper["theta_max_rad"] == SynthesisConfig().grid_half_width


def test_current_mode_feedforward_lets_the_tensions_change():
    """tests/fixtures/zoo/current_tension_rate.toml (zoo seed 1, sample 62): a 21 g follower whose strings'
    tensions change along `both` as fast as their kinematic lengths. C4's rate damping held each motor at the
    rate of constant tension and braked every change of tension; the 30 mN force error that overcame it is,
    under this joint's C1 (k_p 97), a degree (1.06 deg over the run, 0.48-0.97 deg within its first 5 s).
    With the tension's rate in the damping's reference (the feedforward's), a fifth of the goal."""
    from validate.experiments import runner
    from validate.experiments.scenarios import SCENARIOS

    pf = ROOT / "tests" / "fixtures" / "zoo" / "current_tension_rate.toml"
    r = runner.run(SCENARIOS["both"], pf, short=True)
    assert r.metrics["faults"] == 0
    assert runner.worst_error(r.metrics) <= 0.2 * zoo.GOALS["both_max_error_deg"]


def test_a_soft_start_hands_a_held_follower_over_to_a_drive_that_cannot_step():
    """tests/fixtures/zoo/handoff_velocity.toml (zoo seed 1, sample 53), startup_supported as the zoo runs it:
    with control.soft_start = 0 the hand-off from the held follower faulted (the spring's step asked a drive
    at its current limit to reverse faster than it can); with C1's spring fading in over 0.25 s it starts,
    tracks and settles."""
    import numpy as np

    from validate.experiments import runner
    from validate.experiments.scenarios import SCENARIOS

    pf = ROOT / "tests" / "fixtures" / "zoo" / "handoff_velocity.toml"
    r = runner.run(zoo._long_enough(SCENARIOS["startup_supported"], pf), pf)
    assert r.metrics["faults"] == 0
    assert all(s is not None for s in r.metrics["tracking_switch_s"])
    late = r.log["t"] > r.log["t"][-1] - zoo.SETTLED_WINDOW
    assert np.degrees(np.abs(r.log.stack("theta", 2)[late])).max() <= zoo.GOALS["both_max_error_deg"]


def test_current_mode_feedforward_carries_the_motor_friction():
    """tests/fixtures/zoo/current_friction.toml (zoo seed 1, sample 174): motors whose Coulomb friction is as
    large as their strings' load. Without the friction in the current-mode feedforward each reversal of a
    motor met it as a tension error: `both` 0.989 deg over its first 5 s; with it a fifth of the goal."""
    from validate.experiments import runner
    from validate.experiments.scenarios import SCENARIOS

    pf = ROOT / "tests" / "fixtures" / "zoo" / "current_friction.toml"
    r = runner.run(SCENARIOS["both"], pf, short=True)
    assert r.metrics["faults"] == 0
    assert runner.worst_error(r.metrics) <= 0.2 * zoo.GOALS["both_max_error_deg"]


def test_the_synthesis_hands_a_held_follower_over_as_the_bundle_does():
    """tests/fixtures/zoo/handoff_current.toml (zoo seed 1, sample 32, current mode, soft_start 0.25 s):
    refused while the hand-off rule released the loop with its strings at the setpoint's rest lengths and C1's
    spring at once. As the bundle hands over (strings wound to hold the follower where it is, the spring
    fading in) the released gains stay within the rule's bound, the proxy's do not, and the harness's
    startup agrees: it is fault-free and settles."""
    import numpy as np

    from derive.constants import soft_start_steps
    from derive.functions import build_functions
    from derive.params import load
    from derive.synthesis.closed_loop import ClosedLoopModel
    from derive.synthesis.criteria import SynthesisConfig, drive_capability
    from derive.synthesis.loop_types import GainSet
    from derive.synthesis.release import handoff, transient
    from derive.synthesis.resolve import resolve
    from validate.experiments import runner
    from validate.experiments.scenarios import SCENARIOS

    pf = ROOT / "tests" / "fixtures" / "zoo" / "handoff_current.toml"
    p = resolve(load(pf))  # SynthesisError (refused) before
    cfg, c = SynthesisConfig(), p.control
    model = ClosedLoopModel(p, {s.name: s.function for s in build_functions(p)})
    w = GainSet(c.kps, c.windup.kp, c.windup.ki, c.windup.kd, c.kw)
    t = GainSet(c.kps, c.tracking.kp, c.tracking.ki, c.tracking.kd, c.kw)
    off, n, limit = np.full(2, cfg.release_offset), soft_start_steps(p), drive_capability(p)[0]
    bound, z, steps = cfg.release_bound * cfg.release_offset, np.zeros(2), 2 * cfg.transient_steps + n
    cols = model.column_candidates(z)
    worst = {
        "proxy": max(np.max(np.abs(transient(model, z, w, col, off, steps, limit)[1])) for col in cols),
        "handoff": max(np.max(np.abs(handoff(model, z, w, t, col, off, steps, limit, n))) for col in cols),
    }
    assert worst["handoff"] <= bound < worst["proxy"], worst
    r = runner.run(zoo._long_enough(SCENARIOS["startup_supported"], pf), pf)
    assert r.metrics["faults"] == 0
    assert all(s is not None for s in r.metrics["tracking_switch_s"])
    late = r.log["t"] > r.log["t"][-1] - zoo.SETTLED_WINDOW
    assert np.degrees(np.abs(r.log.stack("theta", 2)[late])).max() <= zoo.GOALS["both_max_error_deg"]
