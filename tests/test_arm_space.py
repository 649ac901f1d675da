"""Arms drawn from the design space (derive/arm_space.py) and the arm zoo (validate/experiments/arm_zoo.py):
the sampler's arms share one clock and one gravity, carry followers up to 250 g and hold their lumped loads;
an arm that cannot is not drawn; a refused arm is one line naming its segment."""

from __future__ import annotations

import subprocess
import sys
import tomllib

import pytest

from derive.arm_space import MAX_MASS, arm_documents, overloaded, primary_rate, sample_arms
from derive.space import load_space

from .conftest import PARAMS, ROOT


def _doc(name: str) -> dict:
    return tomllib.loads((PARAMS / name).read_text())


def test_sampled_arms_share_one_clock_and_gravity_and_hold_their_loads():
    space = load_space()
    arms = sample_arms(space, 2, 3)
    assert arms == sample_arms(space, 2, 3)  # seeded: the same arms every time
    for segs, chain in arms:
        assert len(segs) == 3 and chain["chain"]["segments"] == ["seg1.toml", "seg2.toml", "seg3.toml"]
        rate, gravity = segs[0]["control"]["rate"], segs[0]["follower"]["gravity"]
        assert all(s["control"]["rate"] == rate and s["follower"]["gravity"] == gravity for s in segs)
        assert all(0 < s["follower"]["mass"] <= MAX_MASS for s in segs)
        assert all(s["control"]["gains"] == "auto" for s in segs)
        n = rate / chain["chain"]["primary_rate"]
        assert chain["chain"]["primary_rate"] <= 200 + 1e-9 and abs(n - round(n)) < 1e-9
        assert overloaded(space, segs, chain["name"]) == ""
    assert len({s["name"] for segs, _ in arms for s in segs}) == 6


def test_modular_arms_repeat_one_joint_and_carry_their_own_followers():
    """--modular: every segment of an arm is the same joint (every table but the follower, the name aside),
    the followers are the group's own (they differ), and each arm holds its lumped loads as any drawn arm."""
    space = load_space()
    arms = sample_arms(space, 2, 3, prefix="modular", modular=True)
    assert arms == sample_arms(space, 2, 3, prefix="modular", modular=True)
    for segs, chain in arms:
        assert chain["name"].startswith("modular_3_")
        joint = [{k: v for k, v in s.items() if k not in ("name", "follower")} for s in segs]
        assert all(j == joint[0] for j in joint)
        masses = [s["follower"]["mass"] for s in segs]
        assert len(set(masses)) == len(masses) and all(0 < m <= MAX_MASS for m in masses)
        gravity = segs[0]["follower"]["gravity"]
        assert all(s["follower"]["gravity"] == gravity for s in segs)
        assert overloaded(space, segs, chain["name"]) == ""
    plain = [
        {k: v for k, v in s.items() if k not in ("name", "follower")} for s in sample_arms(space, 1, 3)[0][0]
    ]
    assert any(j != plain[0] for j in plain[1:])  # without modular the segments are different joints


def test_an_arm_that_cannot_hold_its_load_is_not_drawn():
    """Three Table IV +200 g segments overload segment 1 (it carries all three, the distal ones far out),
    while one of them alone is a joint of the space (a one-segment arm is its joint's constraints), and three
    +100 g segments hold their loads."""
    space = load_space()
    heavy = _doc("mass_plus200.toml")
    assert overloaded(space, arm_documents([heavy], "one")[0], "one") == ""
    reason = overloaded(space, arm_documents([heavy] * 3, "heavy")[0], "heavy")
    assert reason.startswith("segment 1: ") and reason.endswith("min_reach"), reason
    assert overloaded(space, arm_documents([_doc("mass_plus100.toml")] * 3, "light")[0], "light") == ""
    assert primary_rate(1000.0) == 200.0 and primary_rate(1382.0) == pytest.approx(1382.0 / 7)
    assert primary_rate(150.0) == 150.0


def test_a_refused_arm_is_one_line_naming_its_segment(tmp_path):
    """The arm zoo's row for an arm derive chain refuses (three Table IV +300 g segments across gravity:
    segment 1 cannot hold the three at q = 0): status refused, the CLI's one line naming the segment and what
    to change."""
    from derive.params import patched
    from validate.experiments.arm_zoo import run_arm

    heavy = patched(_doc("mass_plus300.toml"), {"follower.gravity": [0.0, 9.81, 0.0]})
    segs, chain = arm_documents([heavy] * 3, "heavy300")
    row = run_arm(segs, chain, tmp_path)
    assert row["status"] == "refused", row
    assert "\n" not in row["reason"] and "segment_1" in row["reason"] and "control.gains" in row["reason"], (
        row["reason"]
    )
    assert "raise" in row["reason"] or "lower" in row["reason"] or "lighten" in row["reason"], row["reason"]


@pytest.mark.parametrize(
    "argv, key",
    [
        (["--arms", "-1"], "--arms"),
        (["--arms", "1", "--segments", "6"], "--segments"),
        (["--modular"], "--modular"),  # modular arms, not a joint zoo: without --arms it is refused
    ],
)
def test_arm_zoo_bad_counts_are_one_line_exit_2(tmp_path, argv, key):
    proc = subprocess.run(
        [sys.executable, "-m", "validate", "zoo", *argv, "--out", str(tmp_path / "o")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and key in proc.stderr, proc.stderr
    assert not (tmp_path / "o").exists()


def test_the_arm_zoo_figure_and_report_section_show_every_arm(tmp_path):
    """On the committed measurement (results/arm_zoo.json): the figure is drawn and the report's section lists
    every arm with its status, the summary's counts and the coupled radii of the arms derive chain generated.
    """
    import json

    from validate.report import page
    from validate.report.zoo_figure import arm_zoo_figure

    doc = json.loads((ROOT / "results" / "arm_zoo.json").read_text())
    assert arm_zoo_figure(doc, tmp_path / "zoo_arms.png").stat().st_size > 10_000
    html = page.write(
        tmp_path, {"scenarios": {}, "arm_zoo": {**doc, "figure": "zoo_arms.png"}}, {}, []
    ).read_text()
    for r in doc["rows"]:
        assert r["name"] in html
    assert f"{doc['summary']['generated']} generated" in html and "zoo_arms.png" in html
    generated = [r for r in doc["rows"] if r.get("coupled")]
    assert generated and all(f"{r['coupled']['tracking_radius']:.6f}"[:6] in html for r in generated)
