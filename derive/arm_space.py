"""Arms drawn from the design space (issue 27 item 5): chains of joints of ``params/space.toml``.

An arm of S segments is S consecutive designs of :func:`derive.space.sample` (followers up to
``max_mass``), base to tip, sharing segment 1's ``control.rate`` (one bus clock) and gravity (one base
frame), ``spacing`` m apart, the primary at the largest whole fraction of the rate not above 200 Hz.
Segment k carries its own follower and every distal one: an arm is kept only when every segment, its
follower replaced by that lumped body (:func:`derive.targets.chain.lumped_bodies`, what ``derive chain``
synthesizes it for), still passes the space's ``[constraints]`` (it holds its load at rest to
``min_reach`` inside the stroke window), the rule by which the joint sampler redraws a design a user
would not build, and every motor holds its string at rest within its current limit (h f ≤ K_t I_s: a
segment whose lumped load back-drives a motor is refused by the synthesis). The order is fixed, so a seed
always gives the same arms.

A modular arm (``modular=True``, ``validate zoo --arms N --modular``) repeats one joint design, as a snake
robot repeats one module: the group's first design's joint in every segment, each segment with its own
design's follower.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .params import ParamsError, parse_as_file, patched
from .params.chain import DEFAULT_PRIMARY_RATE, ChainParams
from .space import DesignSpace, holding_torques, sample, violated
from .targets.chain import lumped_bodies, lumped_follower

MAX_MASS = 0.25  # kg: the "followers up to 250 g per segment"
SPACING = 0.06  # m: follower-triangle centroid k to base-triangle centroid k + 1, as params/arm3.toml
POOL_FACTOR = 40  # joint designs drawn per arm asked for: about 1 in 10 random arms holds its loads


def light_space(space: DesignSpace, max_mass: float = MAX_MASS) -> DesignSpace:
    """The space with follower.mass at most ``max_mass`` (kg)."""
    ranges = tuple(
        replace(r, hi=min(r.hi, max_mass)) if r.key == "follower.mass" else r for r in space.ranges
    )
    return replace(space, ranges=ranges)


def primary_rate(rate: float) -> float:
    """Hz: rate / N for the least whole N that brings it to at most DEFAULT_PRIMARY_RATE."""
    n = 1
    while rate / n > DEFAULT_PRIMARY_RATE + 1e-9:
        n += 1
    return rate / n


def arm_documents(joints: list[dict], name: str, spacing: float = SPACING) -> tuple[list[dict], dict]:
    """(segment documents, chain document) of an arm of ``joints`` (base to tip), each segment named
    NAME_segK with segment 1's rate and gravity; the chain document names the files ``segK.toml``."""
    rate, gravity = joints[0]["control"]["rate"], joints[0]["follower"]["gravity"]
    segs = [
        patched(j, {"name": f"{name}_seg{k + 1}", "control.rate": rate, "follower.gravity": list(gravity)})
        for k, j in enumerate(joints)
    ]
    chain = {
        "name": name,
        "chain": {
            "segments": [f"seg{k + 1}.toml" for k in range(len(segs))],
            "spacing": [spacing] * (len(segs) - 1),
            "primary_rate": primary_rate(rate),
        },
    }
    return segs, chain


def overloaded(space: DesignSpace, segs: list[dict], name: str, spacing: float = SPACING) -> str:
    """'' when every segment holds its lumped load within the space's constraints, else 'segment K: RULE'."""
    try:
        params = tuple(parse_as_file(d, f"{name}#seg{k + 1}") for k, d in enumerate(segs))
    except ParamsError as err:
        return f"loader: {err}"
    chain = ChainParams(
        name, params, (spacing,) * (len(segs) - 1), tuple(f"seg{k + 1}.toml" for k in range(len(segs)))
    )
    for k, (doc, lumped) in enumerate(zip(segs, lumped_bodies(chain), strict=True)):
        try:
            p = parse_as_file(
                {**doc, "follower": lumped_follower(doc["follower"], lumped)}, f"{name}#seg{k + 1}"
            )
        except ParamsError as err:
            return f"segment {k + 1}: loader: {err}"
        rule = violated(space, p)
        if rule:
            return f"segment {k + 1}: {rule}"
        if np.any(holding_torques(p, (0.0, 0.0)) > p.motor.torque_constant * p.motor.max_current):
            return f"segment {k + 1}: a motor cannot hold its string at rest (h f > K_t I_s)"
    return ""


def modular_joints(group: list[dict]) -> list[dict]:
    """A modular arm's joints from a group of sampled designs: the first design's joint (geometry, strings,
    motor, drive, control, limits) in every segment, each segment carrying its own design's follower."""
    return [group[0], *({**group[0], "follower": dict(d["follower"])} for d in group[1:])]


def sample_arms(
    space: DesignSpace,
    n: int,
    seed: int,
    segments: int = 3,
    max_mass: float = MAX_MASS,
    prefix: str = "arm",
    modular: bool = False,
) -> list[tuple[list[dict], dict]]:
    """n arms (segment documents, chain document), named PREFIX_SEED_I: consecutive groups of ``segments``
    joint designs of the light space, an overloaded group skipped (module docstring). ``modular``: each
    group one joint design repeated, the segments' followers the group's (:func:`modular_joints`), as a
    snake robot is built of one module."""
    light = light_space(space, max_mass)
    pool = sample(light, POOL_FACTOR * segments * n, seed, prefix=f"{prefix}_{seed}_joint")
    out: list[tuple[list[dict], dict]] = []
    for i in range(0, len(pool) - segments + 1, segments):
        name = f"{prefix}_{seed}_{len(out)}"
        group = pool[i : i + segments]
        segs, chain = arm_documents(modular_joints(group) if modular else group, name)
        if not overloaded(space, segs, name):
            out.append((segs, chain))
            if len(out) == n:
                return out
    raise RuntimeError(
        f"{space.source}: fewer than {n} arms of {segments} segments hold their loads in {len(pool)} joint "
        "designs"
    )
