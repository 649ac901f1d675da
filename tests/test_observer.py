"""External forces (issue 31, Section V-E): the momentum observer's terms against a second derivation,
its estimate against the torque the harness applies (the compiled plant and MuJoCo), the contact flag
(no false flags, a push seen in time), the reaction "stop", and disturbance rejection."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from derive.params import ParamsError, load, parse
from validate.experiments import runner
from validate.experiments.contact_study import false_flags
from validate.experiments.rejection_study import WINDOW_S, departure
from validate.experiments.scenarios import SCENARIOS
from validate.loop.binding import CController
from validate.loop.sil import load_python_model

from .conftest import PARAMS, ROOT, variant_doc


def test_the_drift_is_the_christoffel_form():
    """n = Ḋ θ̇ − h, h = C θ̇ + G the bias torque (chain rule, derive/model/observer.py), equals Cᵀ θ̇ − G, the
    textbook term that holds because eq. 5's C comes from Christoffel symbols (Ḋ = C + Cᵀ), on a general
    follower."""
    from derive.model import assemble
    from derive.model import symbols as S
    from derive.model.observer import momentum_drift

    m = assemble.build()
    p = load(ROOT / "tests" / "fixtures" / "zoo" / "lateral_com.toml")
    n = momentum_drift(m.mass, m.bias)
    textbook = m.coriolis.T * S.theta_dot - m.gravity
    rng = np.random.default_rng(31)
    values = S.values(p)
    for _ in range(5):
        point = {
            **values,
            **dict(zip(S.theta, rng.uniform(-0.3, 0.3, 2), strict=True)),
            **dict(zip(S.theta_dot, rng.normal(0, 2, 2), strict=True)),
        }
        a = np.array(n.xreplace(point).evalf(), float).ravel()
        b = np.array(textbook.xreplace(point).evalf(), float).ravel()
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-14)


def test_generated_terms_against_finite_differences_of_the_mass_matrix():
    """triad_observer's p = D θ̇ (triad_mass) and τ_act + n with Ḋ θ̇ by central differences of the generated
    D along θ̇, and C, G, J from their own generated functions: a second way to the same numbers."""
    p, out = runner.bundle_for(ROOT / "tests" / "fixtures" / "zoo" / "tilted_gravity.toml")
    py = load_python_model(out)
    obs, D, C, G, J = (
        py.load(n)
        for n in ("triad_observer", "triad_mass", "triad_coriolis", "triad_gravity", "triad_jacobian")
    )
    rng = np.random.default_rng(7)
    for _ in range(5):
        th, thd, f = rng.uniform(-0.2, 0.2, 2), rng.normal(0, 1.5, 2), rng.uniform(2, 8, 3)
        pm, rhs = (np.array(v).ravel() for v in obs(th, thd, f))
        np.testing.assert_allclose(pm, np.array(D(th)) @ thd, rtol=1e-12)
        h = 1e-6
        D_dot = (np.array(D(th + h * thd)) - np.array(D(th - h * thd))) / (2 * h)
        expected = -np.array(J(th)) @ f + D_dot @ thd - np.array(C(th, thd)) @ thd - np.array(G(th)).ravel()
        np.testing.assert_allclose(rhs, expected, rtol=1e-6, atol=1e-9)


def test_at_rest_the_estimate_is_the_torque_the_strings_do_not_balance(tmp_path):
    """A joint held still by something else while its strings pull unevenly: ṗ = 0, so the external torque
    holding it is −(τ_act + n) = J_Λ f + G; after five observer time constants the estimate is that, the
    contact flag is up, and clear_contact lowers it."""
    doc = variant_doc(**{"control.observer": True})
    doc.pop("name", None)
    p = parse({**doc, "name": "observer_rest"}, "observer_rest")

    from derive.generate import generate
    from derive.model.observer import observer_constants

    out = tmp_path / "observer-rest"
    generate(p, out)
    c, py = CController(out / "c"), load_python_model(out)
    th, f = np.array([0.05, -0.04]), np.array([3.4, 3.0, 3.2])
    x = dict(
        q=[0.05, -0.04],
        qd=[0.0, 0.0],
        qdd=[0.0, 0.0],
        theta=list(th),
        theta_dot=[0.0, 0.0],
        force=list(f),
        motor_angle=[78.0, 78.0, 78.0],
    )
    c.init()
    k_o = observer_constants(p)["gain"]
    for _ in range(int(5 / k_o * p.control.rate)):
        r = c.step(x["q"], x["qd"], x["qdd"], x["theta"], x["theta_dot"], x["force"], x["motor_angle"])
    held = np.array(py.load("triad_jacobian")(th)) @ f + np.array(py.load("triad_gravity")(th)).ravel()
    np.testing.assert_allclose(r.external_torque, held, rtol=0.01, atol=1e-6)
    np.testing.assert_allclose(c.external_torque(), r.external_torque, rtol=0, atol=0)
    assert r.contact == 1
    c.clear_contact()
    assert (
        c.external_torque() is not None
        and c.step(*[x[k] for k in ("q", "qd", "qdd", "theta", "theta_dot", "force", "motor_angle")]).contact
        == 1
    )


@pytest.mark.parametrize("engine", ["compiled", "mujoco"])
def test_a_load_step_is_estimated_and_flagged(engine):
    """load_step on the compiled plant and on MuJoCo (qfrc_applied, its own multibody model): within 5 %
    or 1 mN m after three observer time constants, flagged within 10 ms, no flag before, fault-free."""
    r = runner.run(SCENARIOS["load_step"], engine=engine)
    o = r.metrics["observer"]
    assert r.metrics["faults"] == 0
    (push,) = o["pushes"]
    assert push["estimate_met"] and push["detection_met"] and not o["false_contact"], o
    assert o["max_estimate_before_Nm"] < 0.05 * o["threshold_Nm"]


@pytest.mark.parametrize("params", ["paper_auto", "mass_plus300"])
def test_a_20_mNm_step_is_flagged_within_10_ms(params):
    """Issue goal (detection): a 20 mN m roll step flagged within 10 ms, nothing flagged before it, on the
    paper's follower and Table IV's heaviest (each with its own auto gains). The step is larger than these
    cascades ride out (docs/control.md: beyond about 5 mN m the paper's follower is driven to a limit), so
    only the flag is asserted here: it is what tells the firmware, before any fault."""
    pf = f"params/{params}.toml"
    sc = dataclasses.replace(
        SCENARIOS["load_step"], params=pf, gains_from=pf, external=((0, 4.0, None, 0.02),)
    )
    o = runner.run(sc).metrics["observer"]
    (push,) = o["pushes"]
    assert push["detection_met"] and push["contact_latency_s"] <= 0.010 and not o["false_contact"], o


def test_a_load_step_in_current_mode():
    """The fused call's outputs sit after the motor-rate output in current mode: the same estimate there."""
    sc = dataclasses.replace(
        SCENARIOS["load_step"],
        params="params/paper_simulation.toml",
        gains_from="params/paper_simulation.toml",
        external=((0, 4.0, None, 0.002),),
    )
    r = runner.run(sc)
    assert r.params.control.output == "current" and r.metrics["faults"] == 0
    (push,) = r.metrics["observer"]["pushes"]
    assert push["estimate_met"] and not r.metrics["observer"]["false_contact"]


def test_the_observer_only_watches_unless_asked_to_reject():
    """Compiled in with reject off, the control is the plain bundle's bit for bit (the same joint angles)."""
    plain = runner.run(SCENARIOS["both"], PARAMS / "paper_auto.toml", short=True)
    watched = runner.run(
        dataclasses.replace(SCENARIOS["both"], param_changes=(("control.observer", True),)),
        PARAMS / "paper_auto.toml",
        short=True,
    )
    assert np.array_equal(plain.log.stack("theta", 2), watched.log.stack("theta", 2))
    assert not np.any(plain.log.stack("external_torque_estimate", 2))


def test_stop_holds_the_angle_where_the_push_was_seen():
    r = runner.run(SCENARIOS["push_stop"])
    log = r.log
    k = int(np.argmax(log["contact"] > 0))
    assert r.metrics["faults"] == 0 and k > 0
    held = log.stack("theta", 2)[k]
    assert np.degrees(np.abs(log.stack("theta", 2)[-1] - held)).max() < 0.1


@pytest.fixture(scope="module", params=["compiled", "mujoco"])
def wall_runs(request):
    """wall, wall_comply, wall_stop over their first 4.5 s (the contact is flagged at about 2.1 s), on the
    compiled plant and on MuJoCo (the same obstacle as qfrc_applied on MuJoCo's own multibody model)."""
    out = {}
    for key in ("wall", "wall_comply", "wall_stop"):
        sc = SCENARIOS[key]
        q, qd, qdd = (a[:4500] for a in sc.setpoints(1000.0))
        out[key] = runner.run(sc, setpoints=(q, qd, qdd), engine=request.param).metrics
    return out


def test_comply_yields_to_the_wall(wall_runs):
    """Issue goal (comply): the peak contact torque with on_contact = "comply" at most half of "continue"'s,
    no fault, C3 asking every string for at least f_min throughout and the strings carrying it (within 1 %:
    the force loop's own lag); the contact seen where the follower met the obstacle (the wall at 0.05 rad)."""
    cont, comply = wall_runs["wall"], wall_runs["wall_comply"]
    assert comply["faults"] == 0
    w, wc = cont["wall"], comply["wall"]
    assert wc["peak_contact_torque_Nm"] <= 0.5 * w["peak_contact_torque_Nm"], (wc, w)
    assert (
        wc["min_tension_asked_N"] >= wc["f_min_N"] * (1 - 1e-9)
        and wc["min_tension_N"] >= 0.99 * wc["f_min_N"]
    ), wc
    assert wc["contact_angle_deg"] == pytest.approx(np.degrees(0.05), abs=0.3)
    # continue keeps pushing into the wall: the tracking error it cannot close stays, and so does the torque
    assert w["peak_contact_torque_Nm"] > 5 * wc["peak_contact_torque_Nm"]


def test_stop_holds_at_the_wall(wall_runs):
    """Issue goal: "stop" holds within 0.1 deg of the angle at contact (from 0.2 s after the flag),
    fault-free."""
    stop = wall_runs["wall_stop"]
    assert stop["faults"] == 0 and stop["wall"]["hold_max_deviation_deg"] <= 0.1, stop["wall"]


def deviation_after_the_step(key: str) -> float:
    """deg: the roll angle's largest departure from the same run without the load, 0.1 to 1 s after it
    (validate/experiments/rejection_study.py's measure), both runs fault-free."""
    d = departure(key)
    assert d["faults"] == d["unloaded_faults"] == 0, d
    return d["departure_deg"]


def test_rejection_shortens_what_the_load_costs():
    """With the estimate in C2 the departure the load causes, 0.1 to 1 s after it, is at most 0.7 of the
    observer-only run's (measured 0.63 against 1.16 deg); the first 100 ms are the actuators' to bound."""
    assert WINDOW_S == (0.1, 1.0)
    assert deviation_after_the_step("load_step_reject") < 0.7 * deviation_after_the_step("load_step")


def test_no_false_flags_on_healthy_runs():
    """The derived threshold over healthy runs, noisy sensors (the estimator's rate noise declared), a
    Table IV payload and an unwound start: the flag never rises."""
    flags = false_flags(
        ["both_noisy_imu_filtered", "mass_plus300", "startup_offset", "chirp_roll"], short=True
    )
    for key, v in flags.items():
        assert not v["contact"] and v["faults"] == 0, (key, v)


def test_rejection_with_the_imu_estimator_keeps_a_healthy_run_healthy():
    """control.reject on both_noisy_imu_filtered (the joint's rate from the bundle's IMU estimator, the angle
    noisy and quantized, the estimator's rate noise declared): no flag, no fault. C2 takes the residual
    low-passed at K_O; fed r itself, whose K_O D theta_dot carries the rate's noise unfiltered, the healthy
    run faulted (the joint angle) with the residual at 14 mN m against a 2.2 mN m threshold."""
    flags = false_flags(["both_noisy_imu_filtered"], short=True, changes=(("control.reject", True),))
    v = flags["both_noisy_imu_filtered"]
    assert v["faults"] == 0 and not v["contact"], v


@pytest.mark.parametrize(
    "changes, key",
    [
        ({"control.reject": True}, "control.reject"),
        ({"control.on_contact": "stop"}, "control.on_contact"),
        ({"control.observer": True, "control.on_contact": "yield"}, "control.on_contact"),
        ({"control.observer": True, "observer.comply_time": 0.0}, "observer.comply_time"),
        ({"control.observer": True, "observer.bandwidth_hz": 400.0}, "observer.bandwidth_hz"),
    ],
)
def test_observer_keys_are_checked(changes, key):
    with pytest.raises(ParamsError, match=key.replace(".", r"\.")):
        parse(variant_doc(**changes), "bad.toml")


def test_clear_contact_fades_the_position_gains_back_in(tmp_path):
    """on_contact = "comply" and its way back (PREFIX_controller_clear_contact), on the compiled bundle. Two
    controllers see the same joint held still by something else, one with a roll setpoint 10 mrad away: the
    difference of their C2 torques is C1's position term (D times the faded k_p e + k_i ∫e). Once the
    contact is flagged it is zero (both setpoints held where the contact was seen, the gains faded out); with
    the strings then balancing the follower the latched flag stays up until clear_contact; after it the flag
    stays down, each controller's own setpoint is back and the position term returns with the gains over
    comply_time, growing monotonically (issue 31's "documented way back")."""

    from derive.generate import generate

    doc = variant_doc(**{"control.observer": True, "control.on_contact": "comply"})
    doc.pop("name", None)
    p = parse({**doc, "name": "observer_comply"}, "observer_comply")
    out = tmp_path / "observer-comply"
    generate(p, out)
    py = load_python_model(out)
    th = np.array([0.05, -0.04])
    uneven = np.array([3.4, 3.0, 3.2])
    jac = np.array(py.load("triad_jacobian")(th))
    held = jac @ uneven + np.array(py.load("triad_gravity")(th)).ravel()  # what holds the joint: tau_ext
    balanced = uneven - np.linalg.pinv(jac) @ held  # J f + G = 0: no external torque
    assert np.all(balanced > p.string.f_min) and np.abs(jac @ balanced + held - jac @ uneven).max() < 1e-12
    a, b = CController(out / "c"), CController(out / "c")
    a.init(), b.init()
    fade_steps = int(round(p.observer.comply_time * p.control.rate))

    def step(force):
        common = dict(
            qd=[0.0, 0.0],
            qdd=[0.0, 0.0],
            theta=list(th),
            theta_dot=[0.0, 0.0],
            force=list(force),
            motor_angle=[78.0, 78.0, 78.0],
        )
        ra = a.step([th[0] + 0.01, th[1]], **common)
        rb = b.step(list(th), **common)
        assert ra.faults == rb.faults == 0 and ra.contact == rb.contact
        return float(ra.torque[0] - rb.torque[0]), ra.contact

    first, contact = step(uneven)
    assert contact == 0 and abs(first) > 0
    n = 0
    while contact == 0:
        _, contact = step(uneven)
        n += 1
        assert n < p.control.rate, "the held joint was never flagged"
    for _ in range(fade_steps + 2):
        faded, contact = step(uneven)
    assert contact == 1 and faded == pytest.approx(0.0, abs=1e-12)
    k_o = 2 * np.pi * p.observer.bandwidth_hz
    for _ in range(int(8 / k_o * p.control.rate)):  # the residual decays; the flag stays latched
        faded, contact = step(balanced)
    assert contact == 1 and faded == pytest.approx(0.0, abs=1e-12)
    a.clear_contact(), b.clear_contact()
    back = [step(balanced) for _ in range(fade_steps + 5)]
    assert all(c == 0 for _, c in back)
    terms = np.array([d for d, _ in back])
    assert np.all(
        np.diff(terms[:fade_steps]) * np.sign(first) > 0
    )  # growing back, never overshooting the sign
    # full again comply_time after the clear (the fade steps down from its first step): from then on only the
    # (unfrozen) integral moves it, a small fraction per step
    during, after = np.diff(terms[:fade_steps]), np.diff(terms[fade_steps - 1 :])
    assert np.abs(after).max() < 0.05 * np.abs(during).min()
    assert abs(terms[-1]) >= 0.9 * abs(first)


def test_the_rejection_study_runs_the_stiffest_designs_that_meet_every_goal():
    """validate/experiments/rejection_study.py's joints: designs of the recorded 200-design zoo that meet
    every goal, stiffest triad (1.5 K_L r^2) first; the recorded results/observer.json rows are those."""
    from derive.params import parse_as_file
    from validate.experiments.rejection_study import stiffest_held

    zoo = json.loads((ROOT / "results" / "zoo200.json").read_text())["speed_set"]
    recorded = json.loads((ROOT / "results" / "observer.json").read_text())["rejection"]["load_bearing"]
    docs = stiffest_held(recorded["designs_run"], ROOT)
    names = [d["name"] for d in docs]
    assert names == [row["design"] for row in recorded["designs"]]
    assert not set(names) & (set(zoo["missed_goal_designs"]) | set(zoo["refused_designs"]))
    stiffness = [
        1.5 * p.string.stiffness * p.geometry.r**2 for p in (parse_as_file(d, d["name"]) for d in docs)
    ]
    assert stiffness == sorted(stiffness, reverse=True)
