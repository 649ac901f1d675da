"""The design space (``params/space.toml``): the joints a user may describe, and a seeded sampler.

A design is a parameter document: the space's base file with the keys of ``[set]`` set (the
configuration the project recommends for a new joint), every key of ``[ranges]`` drawn, and
the quantities of ``[derived]`` computed the way a user would choose them:

- l_u = (λ(0) − f_min/K_L)(1 + margin): strings a little longer than the span they hold at rest;
- follower.com = (c_x, c_y, c_z), lateral and axial offsets drawn separately;
- follower.inertia = R diag(I_1, I_2, I_3) Rᵀ of a box of the drawn side lengths a, b, c carrying the
  follower's mass, I_1 = m (b² + c²)/12 and cyclic (so the triangle inequality of principal moments
  holds), turned by a rotation R drawn uniformly (three more dimensions of the sample);
- follower.gravity = 9.81 (sin t cos a, sin t sin a, −cos t), t the tilt from the joint's axis.

Samples come from a scrambled Latin hypercube (scipy.stats.qmc) in the fixed order of the keys, one
row per candidate; a candidate that breaks a ``[constraints]`` rule or that the loader refuses is
skipped, so a seed always gives the same designs.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from .params import Params, ParamsError, load, parse, patched, stroke_limit_ratio
from .resources import PARAMS, data_path

SPACE_FILE = PARAMS / "space.toml"
GRAVITY = 9.81
DERIVED_KEYS = ("unwound_margin", "com_lateral", "com_axial", "box_side", "gravity_tilt_deg")
CONSTRAINT_KEYS = ("max_rest_stretch", "min_rest_twist", "min_reach")
SAMPLE_BATCH = 64  # candidates per Latin hypercube draw


@dataclass(frozen=True)
class Range:
    """One sampled key: uniform or log-uniform on [lo, hi], or a choice among ``choices``."""

    key: str
    lo: float = 0.0
    hi: float = 0.0
    log: bool = False
    choices: tuple = ()

    def value(self, u: float) -> object:
        if self.choices:
            return self.choices[min(int(u * len(self.choices)), len(self.choices) - 1)]
        if self.log:
            return float(math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo))))
        return float(self.lo + u * (self.hi - self.lo))


@dataclass(frozen=True, eq=False)
class DesignSpace:
    source: str
    sha256: str
    base: dict
    ranges: tuple[Range, ...]
    derived: dict[str, tuple[float, float]]
    constraints: dict[str, float]
    fixed: dict[str, object] = field(default_factory=dict)  # [set]: dotted key = the value every design takes

    @property
    def dimensions(self) -> int:
        """Sampled dimensions: the ranges, the derived quantities (com lateral twice, the box's three
        sides and gravity's azimuth beside its tilt) and the inertia's rotation (three)."""
        return len(self.ranges) + len(DERIVED_KEYS) + 1 + 2 + 1 + 3


def _bad(key: str, value: object, expected: str, source: str) -> ParamsError:
    return ParamsError(key, value, expected, source)


def _range(key: str, v: list, source: str) -> Range:
    if isinstance(v, list) and v and all(isinstance(x, str) for x in v):
        return Range(key, choices=tuple(v))
    if (
        isinstance(v, list)
        and v
        and all(isinstance(x, int) and not isinstance(x, bool) for x in v)
        and len(v) != 2
    ):
        return Range(key, choices=tuple(v))
    ok = (
        isinstance(v, list)
        and len(v) in (2, 3)
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v[:2])
        and (len(v) == 2 or v[2] == "log")
    )
    if not ok or not v[0] <= v[1] or (len(v) == 3 and v[0] <= 0):
        raise _bad(
            f"ranges.{key}",
            v,
            '[min, max] with min <= max, [min, max, "log"] with 0 < min, or a list of choices',
            source,
        )
    if all(isinstance(x, int) for x in v[:2]) and len(v) == 2 and key == "string.count":
        return Range(key, choices=tuple(range(int(v[0]), int(v[1]) + 1)))
    return Range(key, float(v[0]), float(v[1]), len(v) == 3)


def load_space(path: str | Path = SPACE_FILE) -> DesignSpace:
    """Read and check a design-space file; its base parameter file must load."""
    path = Path(path)
    source = str(path)
    try:
        data = path.read_bytes()
        doc = tomllib.loads(data.decode())
    except OSError as err:
        raise _bad("space", source, f"a readable file ({err.strerror})", source) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise _bad("space", source, f"valid TOML ({err})", source) from None
    if not isinstance(doc.get("base"), str):
        raise _bad("base", doc.get("base"), "the path of a parameter file", source)
    base_path = Path(doc["base"]) if Path(doc["base"]).is_absolute() else data_path(doc["base"])
    base = load(base_path).raw  # one line on a bad base file
    ranges = tuple(_range(k, v, source) for k, v in doc.get("ranges", {}).items())
    derived = {}
    for key in DERIVED_KEYS:
        v = doc.get("derived", {}).get(key)
        if not (
            isinstance(v, list)
            and len(v) == 2
            and all(isinstance(x, (int, float)) for x in v)
            and v[0] <= v[1]
        ):
            raise _bad(f"derived.{key}", v, "[min, max] with min <= max", source)
        derived[key] = (float(v[0]), float(v[1]))
    constraints = {}
    for key in CONSTRAINT_KEYS:
        v = doc.get("constraints", {}).get(key)
        if not isinstance(v, (int, float)) or isinstance(v, bool) or v < 0:
            raise _bad(f"constraints.{key}", v, "a non-negative number", source)
        constraints[key] = float(v)
    for section in doc.get("derived", {}), doc.get("constraints", {}):
        for key in section:
            if key not in DERIVED_KEYS + CONSTRAINT_KEYS:
                raise _bad(
                    key,
                    section[key],
                    f"no such key (known: {', '.join(DERIVED_KEYS + CONSTRAINT_KEYS)})",
                    source,
                )
    fixed = doc.get("set", {})
    if not isinstance(fixed, dict) or any(isinstance(v, dict) for v in fixed.values()):
        raise _bad("set", fixed, 'a table of dotted keys, e.g. "control.feedforward" = true', source)
    for key in fixed:
        if key in {r.key for r in ranges} or key == "name" or key.startswith("control.gains"):
            raise _bad(
                f"set.{key}", fixed[key], "a key not sampled in [ranges] (nor name, control.gains)", source
            )
    space = DesignSpace(
        source, hashlib.sha256(data).hexdigest(), base, ranges, derived, constraints, dict(fixed)
    )
    for u in (0.0, 0.999999):  # every key must exist in a parameter file and take its values' type
        doc = design_document(space, np.full(space.dimensions, u), "space_check")
        try:
            parse(doc, source)
        except ParamsError as err:
            if err.key.split("[")[0] in fixed:
                raise _bad(f"set.{err.key}", err.value, err.expected, source) from None
            if (
                err.key.split("[")[0] in {r.key for r in ranges}
                or "no such key" in str(err)
                or "integer" in str(err)
            ):
                raise _bad(
                    f"ranges.{err.key}",
                    err.value,
                    f"a range the parameter files accept ({err.expected})",
                    source,
                ) from None
    return space


def _rotation(u: np.ndarray) -> np.ndarray:
    """A rotation matrix uniformly distributed on SO(3) from three uniforms (Shoemake's quaternion)."""
    a, b, c = u
    q = np.array(
        [
            math.sqrt(1 - a) * math.sin(2 * math.pi * b),
            math.sqrt(1 - a) * math.cos(2 * math.pi * b),
            math.sqrt(a) * math.sin(2 * math.pi * c),
            math.sqrt(a) * math.cos(2 * math.pi * c),
        ]
    )
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def design_document(space: DesignSpace, u: np.ndarray, name: str) -> dict:
    """The parameter document of one row u ∈ [0, 1)^dimensions of the sample."""
    values = {r.key: r.value(float(u[i])) for i, r in enumerate(space.ranges)}
    doc = patched(
        space.base,
        {
            "name": name,
            "control.gains": "auto",
            **space.fixed,
            **{
                key: float(f"{v:.4g}") if isinstance(v, float) else v  # numbers a person can read
                for key, v in values.items()
            },
        },
        remove=("control.kps", "control.kw", "control.windup", "control.tracking"),
    )
    k = len(space.ranges)
    lin = lambda key, x: space.derived[key][0] + x * (space.derived[key][1] - space.derived[key][0])  # noqa: E731
    us = [float(x) for x in u]
    margin = lin("unwound_margin", us[k])
    cx, cy, cz = lin("com_lateral", us[k + 1]), lin("com_lateral", us[k + 2]), lin("com_axial", us[k + 3])
    sides = [lin("box_side", us[k + 4 + i]) for i in range(3)]
    tilt = math.radians(lin("gravity_tilt_deg", us[k + 7]))
    azimuth = 2 * math.pi * us[k + 8]
    rot = _rotation(np.array(us[k + 9 : k + 12]))
    g, s = doc["geometry"], doc["string"]
    working = g["l1"] + g["l2"] - s["f_min"] / s["stiffness"]
    s["unwound_length"] = round(working * (1 + margin), 9)
    m = doc["follower"]["mass"]
    a, b, c = sides
    principal = np.diag([m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12])
    inertia = rot @ principal @ rot.T
    inertia = (inertia + inertia.T) / 2
    doc["follower"]["inertia"] = [[float(f"{v:.6g}") for v in row] for row in inertia]
    doc["follower"]["inertia"] = [
        [doc["follower"]["inertia"][min(i, j)][max(i, j)] for j in range(3)] for i in range(3)
    ]
    doc["follower"]["com"] = [round(cx, 6), round(cy, 6), round(cz, 6)]
    doc["follower"]["gravity"] = [
        round(GRAVITY * math.sin(tilt) * math.cos(azimuth), 6),
        round(GRAVITY * math.sin(tilt) * math.sin(azimuth), 6),
        round(-GRAVITY * math.cos(tilt), 6),
    ]
    return doc


@lru_cache(maxsize=1)
def _rest_model() -> tuple[Callable[..., tuple], tuple]:
    """(λ(θ), J_Λ(θ), the model's torque at rest h(θ, 0) = G(θ) and any joint term) of eq. 4-6 as one NumPy
    function of θ and the parameters they hold (returned beside it, their values from symbols.values): the
    derivation, lambdified once for every design."""
    import sympy as sp

    from .model import build
    from .model import symbols as S

    M = build()
    rest = M.bias.xreplace({v: 0 for v in S.theta_dot})
    exprs = [M.string_lengths, M.jacobian, rest]
    params = tuple(sorted(set().union(*(e.free_symbols for e in exprs)) - set(S.theta), key=str))
    return sp.lambdify([*S.theta, *params], exprs, "numpy"), params


def rest_tensions(p: Params, theta: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(λ(θ), the allocation's tensions that hold the follower at rest at θ: eq. 6, τ = G(θ), the selected
    column; NaN when no column is admissible)."""
    from .model import symbols as S
    from .model.allocation import force_matrix_entries, select_column

    values = S.values(p)
    fn, params = _rest_model()
    lam, jac, grav = fn(theta[0], theta[1], *(values[k] for k in params))
    lam, jac, tau = np.array(lam, float).ravel(), np.array(jac, float), np.array(grav, float).ravel()
    F = np.array(force_matrix_entries(jac, tau, p.string.f_min), float)
    col = select_column(F, p.string.f_min, 1e-9)
    return lam, (np.full(3, np.nan) if col is None else F[:, col])


def rest_lengths(p: Params, theta: tuple[float, float]) -> np.ndarray:
    """The string lengths l_s = λ − f/K_L that hold the follower at rest at θ with the allocation's
    tensions."""
    lam, f = rest_tensions(p, theta)
    return lam - f / p.string.stiffness


@lru_cache(maxsize=1)
def _transmission_at_length() -> Callable[..., float]:
    import sympy as sp

    from .model import symbols as S
    from .model.tsa import transmission_at_length

    return sp.lambdify((S.l_s, S.l_u, S.r_s), transmission_at_length(), "numpy")


def holding_torques(p: Params, theta: tuple[float, float]) -> np.ndarray:
    """N m: h(l_s) f, the torque each motor holds its string with at rest at θ (eq. 7 at ω̇ = 0, h of the
    derivation's eq. 1 inverted), with rest_tensions' tensions."""
    lam, f = rest_tensions(p, theta)
    ls = lam - f / p.string.stiffness
    return np.array(_transmission_at_length()(ls, p.string.unwound_length, p.string.radius), float) * f


def violated(space: DesignSpace, p: Params) -> str:
    """The first ``[constraints]`` rule design p breaks ('' when none): a joint a user would not build."""
    g, s, lim = p.geometry, p.string, p.limits
    lam0 = g.l1 + g.l2
    c = space.constraints
    if s.f_min / s.stiffness > c["max_rest_stretch"] * lam0:
        return "max_rest_stretch"
    ls0 = lam0 - s.f_min / s.stiffness
    twist = math.sqrt(max(s.unwound_length**2 - ls0**2, 0.0)) / s.radius
    if twist < c["min_rest_twist"] * lim.motor_angle_min:
        return "min_rest_twist"
    # Along each axis to ±min_reach the joint holds its follower at rest with every string between the
    # motor-angle floor and ceiling (a joint that cannot carry its own payload is not a design).
    l_floor = math.sqrt(max(s.unwound_length**2 - (s.radius * lim.motor_angle_min) ** 2, 0.0))
    l_ceiling = math.sqrt(max(s.unwound_length**2 - (s.radius * lim.motor_angle_max) ** 2, 0.0))
    l_ceiling = max(l_ceiling, s.unwound_length * stroke_limit_ratio(s.count))
    for t in np.linspace(-c["min_reach"], c["min_reach"], 9):
        for th in ((t, 0.0), (0.0, t)):
            ls = rest_lengths(p, th)
            if not np.all((ls <= l_floor) & (ls >= l_ceiling)):
                return "min_reach"
    return ""


def sample(space: DesignSpace, n: int, seed: int, prefix: str = "zoo") -> list[dict]:
    """n design documents (named PREFIX_SEED_I), drawn in a fixed order from a scrambled Latin hypercube
    of seed ``seed``; candidates that break a constraint or that the loader refuses are skipped."""
    from scipy.stats import qmc

    out: list[dict] = []
    batch, drawn = SAMPLE_BATCH, 0  # fixed: the first k designs are the same for every n >= k
    while len(out) < n:
        u = qmc.LatinHypercube(d=space.dimensions, seed=seed + 7919 * drawn).random(batch)
        drawn += 1
        for row in u:
            doc = design_document(space, row, f"{prefix}_{seed}_{len(out)}")
            try:
                p = parse(doc, f"{space.source}#{doc['name']}")
            except ParamsError:
                continue
            if violated(space, p):
                continue
            out.append(doc)
            if len(out) == n:
                break
        if drawn > 50 + n // 8:
            raise RuntimeError(
                f"{space.source}: fewer than {n} designs pass the constraints in {drawn * batch} draws"
            )
    return out
