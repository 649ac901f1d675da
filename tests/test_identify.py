"""The regressor (derive/model/regressor.py) against the model's inverse dynamics, and the offline
identification (validate identify) from the harness's excite run with noisy sensors, for every
Table IV follower and from a plant built differently (MuJoCo joint, first-order drive)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import sympy as sp

from derive.functions import build_functions
from derive.model import regressor as reg
from derive.params import load
from validate.experiments import runner
from validate.experiments.identify import identify, identify_run, write_log, write_run_log
from validate.experiments.scenarios import SCENARIOS
from validate.loop.plant import PlantConfig
from validate.loop.sil import Log

from .conftest import PARAMS, ROOT, variant_doc, write_params

FOLLOWERS = ("mass_none", "mass_plus100", "mass_plus200", "mass_plus300")
GRID = [np.array([a, b]) for a in np.linspace(-0.2, 0.2, 5) for b in np.linspace(-0.2, 0.2, 5)]


def _functions(p):
    return {s.name: s.function for s in build_functions(p)}


@pytest.mark.parametrize("name", ["paper", *FOLLOWERS, "general"])
def test_regressor_times_base_parameters_is_the_inverse_dynamics(name, tmp_path, rng):
    """The generated functions: Y_b pi_b against D u + C theta_dot + G (centre-of-mass inertia, m J_v^T J_v +
    J_omega^T R I R^T J_omega) on the paper's, the Table IV and a general follower (the second derivation of
    Y_b is test_the_regressor_equals_the_pivot_lagrangians_symbolically's)."""
    if name == "general":
        doc = variant_doc(
            **{
                "geometry.l2": 0.012,
                "follower.com": [0.002, -0.0015, 0.006],
                "follower.inertia": [[3e-5, 2e-6, -1e-6], [2e-6, 3.2e-5, 1.5e-6], [-1e-6, 1.5e-6, 1.4e-5]],
                "follower.gravity": [0.8, -1.2, -9.7],
                "string.unwound_length": 0.066,
            }
        )
        p = load(write_params(tmp_path / "general.toml", doc))
    else:
        p = load(PARAMS / f"{name}.toml")
    fns = _functions(p)
    pi_b = reg.base_parameters_of(p)
    np.testing.assert_allclose(np.array(fns["triad_base_parameters"]()["pi_b"]).ravel(), pi_b, rtol=1e-15)
    for _ in range(20):
        th, td, tdd = rng.uniform(-0.6, 0.6, 2), rng.uniform(-3, 3, 2), rng.uniform(-30, 30, 2)
        tau = np.array(fns["triad_inverse_dynamics"](th, td, tdd)).ravel()
        got = np.array(fns["triad_regressor"](th, td, tdd)) @ pi_b
        assert np.max(np.abs(got - tau)) <= 1e-12 * np.max(np.abs(tau))


def _pivot_lagrangian_regressor() -> sp.Matrix:
    """A second method for Y_b: Euler-Lagrange on the pivot Lagrangian written in pi_b,
    L = 1/2 w_b^T J_O w_b + g^T R h,  w_b = R^T J_omega theta_dot (body angular velocity),
    tau_i = d/dt dL/d theta_dot_i - dL/d theta_i, Y_b = d tau / d pi_b."""
    from derive.model import symbols as S
    from derive.model.dynamics import follower_kinematics

    fk = follower_kinematics(S.theta)
    R = fk.rotation
    w_b = R.T * fk.J_omega * S.theta_dot
    L = sp.Rational(1, 2) * (w_b.T * reg.pivot_inertia_matrix() * w_b)[0, 0] + (S.gravity.T * R * reg.h)[0, 0]
    tau = []
    for i in range(2):
        dL = sp.diff(L, S.theta_dot[i])
        ddt = sum(
            sp.diff(dL, S.theta[j]) * S.theta_dot[j] + sp.diff(dL, S.theta_dot[j]) * S.u[j] for j in range(2)
        )
        tau.append(sp.expand(ddt - sp.diff(L, S.theta[i])))
    return sp.Matrix(2, 9, lambda i, k: sp.diff(tau[i], reg.BASE_SYMBOLS[k]))


def test_the_regressor_equals_the_pivot_lagrangians_symbolically():
    """derive's Y_b comes from the model's inverse dynamics (centre-of-mass form, rho and I_c written in
    pi_b); the pivot Lagrangian's Euler-Lagrange equations give the same 18 entries exactly (sin^2 = 1 - cos^2
    reduced), and the model's tau holds nothing beyond Y_b pi_b (known_torque = 0 for eq. 5)."""
    from derive.model import symbols as S
    from derive.model.kinematics import reduce_trig_squares

    other = _pivot_lagrangian_regressor()
    Y = reg.regressor()
    for i in range(2):
        for k in range(9):
            assert reduce_trig_squares(Y[i, k] - other[i, k], list(S.theta)) == 0, (i, k)
    assert reg.known_torque() == sp.zeros(2, 1)


def test_base_parameters_and_their_rank():
    """Nine base parameters under gravity (m's column is zero: a fixed pivot), six without it (h drops
    out)."""
    assert reg.base_parameter_rank((0.0, 0.0, -9.81))[0] == 9
    assert reg.base_parameter_rank((0.0, 0.0, 0.0))[0] == 6
    c, inertia = reg.follower_from_base(
        reg.base_parameters(0.3, np.array([0.001, -0.002, 0.05]), np.diag([2e-4, 2e-4, 1e-4])), 0.3
    )
    np.testing.assert_allclose(c, [0.001, -0.002, 0.05], rtol=1e-12)
    np.testing.assert_allclose(inertia, np.diag([2e-4, 2e-4, 1e-4]), atol=1e-15)


# The excite runs' gains, pinned (k_ps (rad/s)/N, C1's triple pole rad/s, windup at half of it): what the
# synthesis gave these files when the identification was built, so that the identification is checked on one
# fixed experiment whatever later changes to the synthesis (mass_none's auto gains moved to 268.8 / 38.75 when
# the synthesis learned to exclude what the mismatched plant cannot hold; on that run its I_11 comes out 5.0 %
# high, at this test's bound).
EXCITE_GAINS = {
    "mass_none": (347.2, 30.0),
    "mass_plus100": (268.8, 12.25),
    "mass_plus200": (208.1, 12.25),
    "mass_plus300": (208.1, 10.78),
    "tilted_gravity": (268.8, 12.25),
}
# Files that are not in params/: l2 = 8 mm, 120 g, gravity tilted 60 deg (the shipped files all have l2 = 0).
FIXTURES = {
    name: ROOT / "tests" / "fixtures" / "zoo" / f"{name}.toml"
    for name in ("tilted_gravity", "drive_limited_excite", "range_limited_excite")
}
# a zoo design that generates but does not track `both` within the zoo's goal (so not among
# tests/fixtures/zoo/)
FIXTURES["faint_inertia"] = ROOT / "tests" / "fixtures" / "identify" / "faint_inertia.toml"


def _file(name: str):
    return FIXTURES.get(name, PARAMS / f"{name}.toml")


def _excite_gains(plant_name: str) -> dict:
    """EXCITE_GAINS' k_ps and pole as manual gains (C1's windup pole at half the tracking one)."""
    from derive.synthesis.criteria import pid_from_pole

    kps, omega = EXCITE_GAINS[plant_name]
    gains = {"control.kps": kps, "control.gains": "manual"}
    for mode, pole in (("windup", omega / 2), ("tracking", omega)):
        g = pid_from_pole(pole)
        gains.update({f"control.{mode}.kp": g.kp, f"control.{mode}.ki": g.ki, f"control.{mode}.kd": g.kd})
    return gains


def _excite_log(plant_name: str, tmp_path, engine: str = "compiled", drive_first_order: bool = False):
    """The excite run (noisy IMU and load cells) of the plant file on EXCITE_GAINS, as a CSV log."""
    sc = SCENARIOS["excite"]
    pf = runner.variant(
        _file(plant_name), _excite_gains(plant_name), f"{plant_name}_excite_gains", runner.CACHE / "tuned"
    )
    truth = load(_file(plant_name))
    plant_p, _ = runner.bundle_for(
        runner.variant(pf, dict(sc.param_changes), f"{truth.name}_excite_plant", runner.CACHE / "variants")
    )
    cfg = PlantConfig(plant_p, sensors=sc.sensors, engine=engine, drive_first_order=drive_first_order)
    r = runner.run(sc, pf, plant=cfg)
    assert r.metrics["faults"] == 0
    log = r.log
    return truth, write_log(
        tmp_path / f"{plant_name}.csv",
        log["t"],
        log.stack("theta_meas", 2),
        log.stack("force_meas", 3),
        log.stack("motor_angle", 3),
    )


def _check_identified(truth, out_toml):
    ident = load(out_toml)
    assert abs(ident.string.stiffness / truth.string.stiffness - 1) <= 0.03
    assert abs(ident.string.radius / truth.string.radius - 1) <= 0.03
    ft, fi = _functions(truth), _functions(ident)
    # G's own scale: its largest entry over the grid (mass_none's is a tenth of m g r)
    g_scale = max(np.max(np.abs(np.array(ft["triad_gravity"](th)))) for th in GRID)
    for th in GRID:
        D, Di = np.array(ft["triad_mass"](th)), np.array(fi["triad_mass"](th))
        assert np.linalg.norm(Di - D, 2) <= 0.05 * np.linalg.norm(D, 2), th
        G, Gi = np.array(ft["triad_gravity"](th)).ravel(), np.array(fi["triad_gravity"](th)).ravel()
        assert np.max(np.abs(Gi - G)) <= 0.05 * g_scale, th


@pytest.mark.parametrize("name", FOLLOWERS)
def test_identification_from_the_excite_run(name, tmp_path):
    """BASE is the paper's file (another follower, the paper's K_L and r_s as the starting point);
    --mass is the weighed mass. K_L, r_s within 3 %, D and G within 5 % over |theta_i| <= 0.2 rad."""
    truth, log = _excite_log(name, tmp_path)
    result = identify(log, PARAMS / "paper.toml", tmp_path / "id.toml", mass=truth.follower.mass)
    assert result["condition_number"] < 100 and result["follower"]["mass_from"] == "--mass"
    assert json.loads((tmp_path / "id.json").read_text())["samples"] == result["samples"]
    _check_identified(truth, tmp_path / "id.toml")


def test_identification_from_a_plant_built_differently(tmp_path):
    """The log of a plant the identification never saw: MuJoCo computing the joint, the drive a
    first-order speed lag instead of the PI."""
    truth, log = _excite_log("mass_plus200", tmp_path, engine="mujoco", drive_first_order=True)
    identify(log, PARAMS / "paper.toml", tmp_path / "id.toml", mass=truth.follower.mass)
    _check_identified(truth, tmp_path / "id.toml")


def test_identify_cli_bad_input_is_one_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,theta\n0,0\n")
    out = tmp_path / "o.toml"
    for args, needle in (
        (["--log", str(bad)], "header"),
        (["--log", str(bad), "--mass", "-1"], "--mass = -1.0"),
    ):
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "validate",
                "identify",
                *args,
                "--params",
                str(PARAMS / "paper.toml"),
                "--out",
                str(out),
            ],
            capture_output=True,
            text=True,
            cwd=ROOT,
        )
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and needle in proc.stderr, proc.stderr
        assert not out.exists()


@pytest.mark.parametrize(
    "rows, needle",
    [
        (lambda t: slice(None, None, 100), r"sample rate is 19.52 Hz: expected at least 50 Hz"),
        (lambda t: t < 0.9, r"rows once 0.5 s are trimmed"),
    ],
)
def test_a_log_too_slow_or_too_short_for_the_filter_is_one_line(rows, needle, tmp_path):
    """The follower's fit low-passes at FILTER_HZ and differentiates: a log at 19.5 Hz (every 100th row of a
    1952 Hz excite log) or of 0.9 s (0.5 s trimmed at each end) is refused in one IdentifyError line, and
    nothing is written, not a filter's or a solver's exception."""
    from validate.experiments.identify import IdentifyError, read_log

    pf = _file("faint_inertia")
    full = read_log(write_run_log(tmp_path / "full.csv", runner.run_followed(SCENARIOS["excite"], pf)))
    r = rows(full.t)
    cut = write_log(tmp_path / "cut.csv", full.t[r], full.theta[r], full.force[r], full.motor_angle[r])
    with pytest.raises(IdentifyError, match=needle) as err:
        identify(cut, pf, tmp_path / "out.toml", mass=load(pf).follower.mass)
    assert "\n" not in str(err.value)
    assert not (tmp_path / "out.toml").exists()


def test_identify_asks_for_the_mass_when_base_cannot_represent_the_follower(tmp_path):
    """mass_plus300's follower with the paper's 73 g: no positive-definite inertia gives its D and G."""
    truth, log = _excite_log("mass_plus300", tmp_path)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "validate",
            "identify",
            "--log",
            str(log),
            "--params",
            str(PARAMS / "paper.toml"),
            "--out",
            str(tmp_path / "o.toml"),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 2 and "--mass" in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    assert not (tmp_path / "o.toml").exists()


def test_identification_with_the_follower_frame_above_the_pivot(tmp_path):
    """l2 = 8 mm (tests/fixtures/zoo/tilted_gravity.toml, its own file as BASE): the regressor's first moment
    is about the pivot, m (rho + l2 e_z), so the identified centre of mass in the follower frame is that
    moment / m less l2; unshifted it would be 8 mm off and G ~20 % off. K_L, r_s, D and G as for the others,
    and the centre of mass itself within 1 mm."""
    truth, log = _excite_log("tilted_gravity", tmp_path)
    assert truth.geometry.l2 > 0.005
    identify(log, _file("tilted_gravity"), tmp_path / "id.toml", mass=truth.follower.mass)
    _check_identified(truth, tmp_path / "id.toml")
    got = load(tmp_path / "id.toml").follower.com
    assert np.max(np.abs(np.array(got) - np.array(truth.follower.com))) < 1e-3, got


def test_the_reachable_box_is_the_largest_grid_square_whose_points_rest_inside_the_stroke_window():
    """runner.reachable_box on certificates' grids (5 points per axis on +-w): every point free gives w; a
    corner outside the stroke window gives w / 2; a point outside at (w/2, 0) leaves no free square."""
    grid = {"theta_max_rad": 0.2, "points_per_axis": 5}
    assert runner.reachable_box({"grid": {**grid, "excluded_outside_stroke_window": []}}) == 0.2
    corner = {**grid, "excluded_outside_stroke_window": [[0.2, 0.2], [-0.1, 0.2]]}
    assert runner.reachable_box({"grid": corner}) == pytest.approx(0.1)
    near = {**grid, "excluded_outside_stroke_window": [[0.1, 0.0]]}
    assert runner.reachable_box({"grid": near}) is None


def test_an_excitation_beyond_the_joints_reach_is_played_inside_it(tmp_path):
    """tests/fixtures/zoo/range_limited_excite.toml rests inside its stroke window only to 0.159 rad, not at
    two grid corners: the multi-sine (0.173 rad on an axis) loses it at every pace. runner.run_followed then
    plays it inside the reachable box (0.0795 rad: 0.458 x its amplitude), fault-free at its own pace, and
    the identification meets the zoo's goals. The paper's joint, followed at full amplitude, keeps it."""
    pf = _file("range_limited_excite")
    run = runner.run_followed(SCENARIOS["excite"], pf)
    assert run.metrics["faults"] == 0 and run.scenario.time_scale == 1.0
    assert run.scenario.amplitude_scale == pytest.approx(0.0795 / 0.17341502, rel=1e-6)
    assert np.max(np.abs(run.log.stack("q", 2))) <= 0.0795 + 1e-9
    got = identify_run(run, pf, tmp_path)
    assert got["amplitude_scale"] == run.scenario.amplitude_scale
    assert got["stiffness_rel_error"] <= 0.03 and got["radius_rel_error"] <= 0.03, got
    assert got["first_moment_rel_error"] <= 0.05, got
    for k in runner.FOLLOWED_TIME_SCALES:  # at full amplitude it is lost at every pace
        full = runner.run(replace(SCENARIOS["excite"], time_scale=k), pf)
        assert full.metrics["faults"] != 0, k
    paper = runner.run_followed(SCENARIOS["excite"], PARAMS / "paper_auto.toml")
    assert paper.metrics["faults"] == 0 and paper.scenario.amplitude_scale == 1.0


def test_an_excitation_too_fast_for_the_drive_is_slowed_until_the_joint_follows_it(tmp_path):
    """tests/fixtures/zoo/drive_limited_excite.toml (a zoo design, current mode, a 0.33 A drive, gravity 76
    deg from the axis): at the multi-sine's own pace the drive saturates and the joint is lost (a fault), and
    that log gave the first moment 72 % off. runner.run_followed plays it twice as slow, fault-free, and the
    identification then meets the zoo's goals: K_L and r_s within 3 %, the first moment within 5 %."""
    pf = _file("drive_limited_excite")
    fast = runner.run(SCENARIOS["excite"], pf)
    assert fast.metrics["faults"] != 0
    slowed = runner.run_followed(SCENARIOS["excite"], pf, first=fast)
    assert slowed.metrics["faults"] == 0 and slowed.scenario.time_scale == 2.0
    got = identify_run(slowed, pf, tmp_path)
    assert got["time_scale"] == 2.0 and got["excite_faults"] == 0
    assert got["stiffness_rel_error"] <= 0.03 and got["radius_rel_error"] <= 0.03, got
    assert got["first_moment_rel_error"] <= 0.05, got
    # a run that follows at its own pace is kept as it is
    assert runner.run_followed(SCENARIOS["excite"], pf, first=slowed) is slowed


def test_a_push_during_the_excitation_is_left_out_by_the_logged_estimate(tmp_path):
    """mass_plus100's excite run with the observer in the bundle and an 8 mN m roll push from 5 s to 7 s that
    the log's forces know nothing of (tau_act = -J f no longer equals Y_b pi_b there): with the bundle's
    estimate as the log's two extra columns, the rows above the contact threshold (and the observer's
    settling) are left out and the follower is identified as without the push; the same log without those
    columns gives a wrong gravity torque."""
    import dataclasses

    from validate.experiments.identify import read_log

    sc = dataclasses.replace(SCENARIOS["excite"], external=((0, 5.0, 7.0, 0.008),))
    base = _file("mass_plus100")
    pf = runner.variant(
        base,
        {**_excite_gains("mass_plus100"), "control.observer": True},
        "mass_plus100_excite_push",
        runner.CACHE / "tuned",
    )
    r = runner.run(sc, pf)
    assert r.metrics["faults"] == 0
    log, truth = r.log, load(base)
    columns = (log["t"], log.stack("theta_meas", 2), log.stack("force_meas", 3), log.stack("motor_angle", 3))
    with_estimate = write_log(tmp_path / "with.csv", *columns, log.stack("external_torque_estimate", 2))
    without = write_log(tmp_path / "without.csv", *columns)
    assert (
        read_log(with_estimate).external_torque.shape == (len(log["t"]), 2)
        and read_log(without).external_torque is None
    )
    got = identify(with_estimate, PARAMS / "paper.toml", tmp_path / "with.toml", mass=truth.follower.mass)
    pushed_rows = int(np.sum((log["t"] >= 5.0) & (log["t"] < 7.0)))
    assert pushed_rows <= got["external_torque"]["rows_left_out"] <= 2 * pushed_rows, got["external_torque"]
    _check_identified(truth, tmp_path / "with.toml")
    identify(without, PARAMS / "paper.toml", tmp_path / "without.toml", mass=truth.follower.mass)
    with pytest.raises(AssertionError):
        _check_identified(truth, tmp_path / "without.toml")


def test_a_log_with_one_estimate_column_is_one_line(tmp_path):
    from validate.experiments.identify import LOG_COLUMNS, IdentifyError, read_log

    bad = tmp_path / "one.csv"
    bad.write_text(",".join(LOG_COLUMNS + ("external_torque_1",)) + "\n")
    with pytest.raises(IdentifyError, match=r"optionally followed by 'external_torque_1,external_torque_2'"):
        read_log(bad)


def test_an_unexcited_inertia_is_one_line_not_a_traceback(tmp_path, monkeypatch):
    """tests/fixtures/identify/faint_inertia.toml (a zoo design, a 21 g follower). Its excite log at its own
    pace left the inertia unexcited while θ̇, θ̈ were a Savitzky-Golay filter's derivatives (the consistent
    fit put it near 1e-13 kg m^2); with the low-pass-then-differences filter (identify._lowpass) it meets
    the zoo's goals there. Its log's first 1.2 s (the multi-sine still fading in over EXCITE_FADE) leave the
    inertia unexcited: identify says so in one IdentifyError line naming the key and writes nothing, and the
    zoo counts it a missed goal with that line."""
    from validate.experiments import zoo
    from validate.experiments.identify import IdentifyError

    pf = _file("faint_inertia")
    run = runner.run_followed(SCENARIOS["excite"], pf)
    own = identify_run(run, pf, tmp_path / "own")
    assert own["time_scale"] == 1.0 and own["first_moment_rel_error"] <= zoo.GOALS["follower_rel_error"], own
    assert run.metrics["faults"] == 0
    fading = dataclasses.replace(run, log=Log(run.log.data[run.log["t"] < 1.2]))
    with pytest.raises(IdentifyError) as err:
        identify_run(fading, pf, tmp_path)
    line = str(err.value)
    assert "\n" not in line and "follower.inertia" in line and "excite" in line, line
    assert not (tmp_path / "identified.toml").exists()
    monkeypatch.setattr(runner, "run_followed", lambda *args, **kwargs: fading)
    got = zoo._identification(pf, tmp_path / "zoo")
    assert zoo.missed_goals({"holds": True, "identify": got}).startswith(
        "identify: the identified follower"
    ), got
