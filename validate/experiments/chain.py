"""``python -m validate chain``: the multi-segment arm (Section V-F, Fig. 27) in closed loop.

The arm's outputs (``python -m derive chain``, cached by the files' and the generator's hashes),
its segment bundles and primary controller against the chain plant (validate/loop/chain.py), on
a tip circle in the plane normal to the resting arm, faded in from rest; the same run with the
primary's coupling torques off (``-DARM_COUPLING=0``) for the comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from derive.cache_key import cache_key
from derive.params.chain import ChainParams, chain_hash, load_chain
from derive.resources import BUILD, DATA, PARAMS

CACHE = BUILD / "validate"
DEFAULT_ARM = PARAMS / "arm3.toml"
CIRCLE_RADIUS = 0.02  # m
CIRCLE_HZ = 0.2  # Hz
SETTLE = 1.0  # s at the resting tip; errors are measured after it
FADE = 5.0  # s: the radius fades in from 0 (quintic smoothstep)
CIRCLES = 2  # full circles at the full radius
GOALS = {"tip_max_error_mm": 1.0, "joint_max_error_deg": 0.5, "real_time_factor": 600.0, "coupling_gain": 5.0}


def chain_outputs(params_file: Path | str) -> tuple[ChainParams, Path]:
    """The arm's generated folder, cached by the chain file, its segments and the generator's sources."""
    from derive.targets.chain import generate_chain

    chain = load_chain(params_file)
    out = CACHE / f"chain-{chain.name}-{cache_key(chain_hash(chain), length=12)}"
    if not (out / "chain.json").exists():
        generate_chain(chain, out)
    return chain, out


def circle(
    p0: np.ndarray,
    rate: float,
    reach: float,
    radius: float = CIRCLE_RADIUS,
    hz: float = CIRCLE_HZ,
    settle: float = SETTLE,
    fade: float = FADE,
    circles: int = CIRCLES,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tip setpoint (p, pd, pdd), rows at the control rate: at the resting tip p0 for ``settle`` s,
    then p0 + rho(t) (cos wt, sin wt, 0) - delta(t) e_z, both faded in over ``fade`` s by one
    quintic smoothstep s(t): rho = radius s, delta = (radius^2 / reach) s; then ``circles`` full
    circles. The plane normal to the resting arm sits delta below its tip because the resting tip's
    own plane is out of reach: an arm swung sideways by x from straight drops at least
    x^2 / (2 reach) (reach: segment 1's pivot to the tip), and the circle keeps twice that margin."""
    n = int(round((settle + fade + circles / hz) * rate))
    t = np.arange(1, n + 1) / rate
    tau = np.clip(t - settle, 0.0, None)
    x = np.clip(tau / fade, 0.0, 1.0)
    s = x**3 * (10 - 15 * x + 6 * x * x)
    ds = np.where(x < 1, 30 * x**2 * (1 - x) ** 2 / fade, 0.0)
    dds = np.where(x < 1, 60 * x * (1 - x) * (1 - 2 * x) / fade**2, 0.0)
    w = 2 * math.pi * hz
    rho, drho, ddrho = radius * s, radius * ds, radius * dds
    drop = radius**2 / reach
    c, sn = np.cos(w * tau), np.sin(w * tau)
    p = np.tile(p0, (n, 1)).astype(float)
    pd, pdd = np.zeros((n, 3)), np.zeros((n, 3))
    p[:, 0] += rho * c
    p[:, 1] += rho * sn
    p[:, 2] -= drop * s
    pd[:, 0] = drho * c - rho * w * sn
    pd[:, 1] = drho * sn + rho * w * c
    pd[:, 2] = -drop * ds
    pdd[:, 0] = ddrho * c - 2 * drho * w * sn - rho * w * w * c
    pdd[:, 1] = ddrho * sn + 2 * drho * w * c - rho * w * w * sn
    pdd[:, 2] = -drop * dds
    return p, pd, pdd


@dataclass
class ChainRun:
    log: np.ndarray
    columns: list[str]
    tip: np.ndarray  # the actual tip, rows x 3, m
    metrics: dict

    def __getitem__(self, name: str) -> np.ndarray:
        return self.log[:, self.columns.index(name)]


def run(
    params_file: Path | str = DEFAULT_ARM,
    coupling: bool = True,
    short: bool = False,
    engine: str = "compiled",
    substeps: int = 0,
    outputs: Path | None = None,
) -> ChainRun:
    """One closed-loop run of the arm on the tip circle (short: 1 s settle + 3 s, for tests); engine:
    the arm's multibody engine ("compiled": the generated chain plant, or "mujoco"); substeps: plant steps
    per segment period (0: from the arm's fastest mode); outputs: the arm's ``derive chain`` folder (None:
    generated into the cache)."""
    from ..loop.chain import ChainLoop

    chain, out = (
        (load_chain(params_file), Path(outputs)) if outputs is not None else chain_outputs(params_file)
    )
    loop = ChainLoop(out, coupling=coupling, engine=engine, chain=chain, substeps=substeps)
    rate = loop.params[0].control.rate
    p0 = loop.rest_tip()
    reach = float(p0[2] - chain.segments[0].geometry.l1)  # segment 1's pivot to the resting tip
    p, pd, pdd = circle(p0, rate, reach)
    if short:
        p, pd, pdd = (a[: int(4.0 * rate)] for a in (p, pd, pdd))
    log = loop.run(p, pd, pdd)
    wall = loop.wall_s
    cols = loop.columns
    n = loop.n
    q = log[:, [cols.index(f"q_{k + 1}{a}") for k in range(n) for a in ("roll", "pitch")]]
    q_sp = log[:, [cols.index(f"q_sp_{k + 1}{a}") for k in range(n) for a in ("roll", "pitch")]]
    tip_fn = loop.py.load("chain_tip").map(len(q))
    tip = np.array(tip_fn(q.T)).T
    faults = log[:, [cols.index(f"faults_{k + 1}") for k in range(n)]].astype(int)
    t = log[:, 0]
    healthy = np.all(faults == 0, axis=1)
    after = (t > SETTLE + 1e-9) & healthy
    tip_err = np.linalg.norm(tip - log[:, 1:4], axis=1) * 1e3
    joint_err = np.degrees(np.abs(q_sp - q))
    sim = len(t) * loop.params[0].control.dt
    first_fault = float(t[np.argmax(~healthy)]) if not healthy.all() else None
    metrics = {
        "segments": n,
        "coupling": coupling,
        "plant_engine": engine,
        "tip_max_error_mm": float(tip_err[after].max()) if after.any() else None,
        "tip_rms_error_mm": float(np.sqrt(np.mean(tip_err[after] ** 2))) if after.any() else None,
        "joint_max_error_deg": float(joint_err[after].max()) if after.any() else None,
        "joint_max_error_deg_per_axis": [float(v) for v in joint_err[after].max(axis=0)]
        if after.any()
        else None,
        "faults": [int(np.bitwise_or.reduce(faults[:, k])) for k in range(n)],
        "first_fault_s": first_fault,
        "sim_time_s": sim,
        "wall_time_s": wall,
        "real_time_factor": sim / wall if wall > 0 else math.inf,
        "substeps": loop.substeps,
        "primary_rate_hz": chain.primary_rate,
        "rate_hz": chain.rate,
        "max_tension_N": float(log[:, [cols.index(c) for c in cols if c.startswith("force_")]].max()),
        "max_torque_offset_Nm": float(
            np.abs(log[:, [cols.index(c) for c in cols if c.startswith("offset_")]]).max()
        ),
        # The poses derive chain's coupled certificate covers (chain.json), against the joints' largest
        # setpoint: beyond them the arm runs where nothing certified it (derive/synthesis/coupled.py).
        "max_joint_setpoint_rad": float(np.abs(q_sp).max()),
        "certified_joint_rad": _certified_joint(out),
        "trajectory": {
            "radius_m": CIRCLE_RADIUS,
            "hz": CIRCLE_HZ,
            "settle_s": SETTLE,
            "fade_s": FADE,
            "circles": CIRCLES,
            "plane_below_rest_tip_m": CIRCLE_RADIUS**2 / reach,
            "plane": "normal to the resting arm, radius^2 / reach below its tip (the reachable margin)",
        },
    }
    return ChainRun(log, cols, tip, metrics)


def _certified_joint(out: Path) -> float | None:
    """rad: the largest |q| of the coupled certificate's poses in OUT/chain.json (None before it existed)."""
    import json

    poses = json.loads((Path(out) / "chain.json").read_text()).get("coupled", {}).get("poses_rad")
    return float(np.abs(np.array(poses)).max()) if poses else None


def study(
    params_file: Path | str = DEFAULT_ARM,
    out: Path | None = None,
    figures: bool = True,
    engine: str = "compiled",
) -> dict:
    """The arm with and without the coupling torques; metrics (issue keys) and, with ``out``, figures."""
    a, b = run(params_file, True, engine=engine), run(params_file, False, engine=engine)
    m = dict(a.metrics)
    m["without_coupling_tip_max_error_mm"] = b.metrics["tip_max_error_mm"]
    m["without_coupling_joint_max_error_deg"] = b.metrics["joint_max_error_deg"]
    m["without_coupling_faults"] = b.metrics["faults"]
    pf = Path(params_file).resolve()
    m["params"] = str(pf.relative_to(DATA) if pf.is_relative_to(DATA) else pf)
    gain = (
        b.metrics["tip_max_error_mm"] / a.metrics["tip_max_error_mm"]
        if a.metrics["tip_max_error_mm"] and b.metrics["tip_max_error_mm"] is not None
        else None
    )
    m["coupling_gain"] = gain
    m["goals"] = {
        "tip_max_error_mm": {"value": m["tip_max_error_mm"], "goal": GOALS["tip_max_error_mm"]},
        "joint_max_error_deg": {"value": m["joint_max_error_deg"], "goal": GOALS["joint_max_error_deg"]},
        "fault_free": {"value": not any(m["faults"]), "goal": True},
        "real_time_factor": {"value": m["real_time_factor"], "goal": GOALS["real_time_factor"]},
        "coupling_gain": {"value": gain, "goal": GOALS["coupling_gain"]},
    }
    for key, g in m["goals"].items():
        v = g["value"]
        g["met"] = (
            bool(v)
            if key == "fault_free"
            else (
                v is not None
                and (v >= g["goal"] if key in ("real_time_factor", "coupling_gain") else v <= g["goal"])
            )
        )
    if out is not None and figures:
        from ..report.figures import chain_figure

        m["figure"] = chain_figure(a, b, Path(out) / "chain.png").name
    return m
