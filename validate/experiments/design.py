"""Design analysis of Section V for any parameter file: string length against motor
angle (Fig. 3), Lambda surfaces (Fig. 5, 23), the TSA against leadscrews and a direct
drive (Fig. 21), and the active stroke window (Fig. 24).

Everything is evaluated with the generated functions of the file's bundle (and of
variants with another triad radius), never with the symbolic model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, minimize

from derive.model.plant_numbers import stroke_limit_angle
from derive.params import Params

from ..loop.sil import load_python_model
from . import runner

RADII = (0.013, 0.010, 0.005)  # m, Fig. 23
FIG23_RANGE = math.pi / 5
FIG5_RANGE = math.pi / 2
MU = 0.1
# Common small leadscrews that fit a joint of this size: (name, pitch diameter d_m, lead), m.
LEADSCREWS = (
    ("M3x0.5", 2.675e-3, 0.5e-3),
    ("M4x0.7", 3.545e-3, 0.7e-3),
    ("M5x0.8", 4.480e-3, 0.8e-3),
    ("Tr8x2", 7.0e-3, 2.0e-3),
    ("Tr8x8 (4-start)", 7.0e-3, 8.0e-3),
)
FMIN_WINDOWS = (1.0, 3.0, 6.0)  # N, Fig. 24


@dataclass
class Model:
    """The generated Python functions of one bundle, as NumPy callables."""

    params: Params
    out: Path

    def __post_init__(self) -> None:
        py = load_python_model(self.out)
        self._lam, self._J = py.load("triad_lambda"), py.load("triad_jacobian")
        self._ls, self._perf = py.load("tsa_string_length"), py.load("tsa_performance")
        self._screw, self._direct = py.load("tsa_compare_leadscrew"), py.load("tsa_compare_direct")

    def lam(self, theta) -> np.ndarray:
        return np.array(self._lam(np.asarray(theta, float))).ravel()

    def lam_grid(self, t1: np.ndarray, t2: np.ndarray) -> np.ndarray:
        """lambda_n on a grid: shape (3,) + t1.shape (vectorised through CasADi's map)."""
        f = self._lam.map(t1.size)
        out = np.array(f(np.vstack([t1.ravel(), t2.ravel()])))
        return out.reshape((3,) + t1.shape)

    def jac(self, theta) -> np.ndarray:
        return np.array(self._J(np.asarray(theta, float)))

    def string_length(self, theta_s: np.ndarray) -> np.ndarray:
        f = self._ls.map(np.size(theta_s))
        return np.array(f(np.atleast_1d(theta_s)[None, :])).ravel()

    def performance(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        f = self._perf.map(np.size(p))
        fm, pd = f(np.atleast_1d(p)[None, :])
        return np.array(fm).ravel(), np.array(pd).ravel()

    def leadscrew(self, d_m: float, lead: float, mu: float = MU) -> tuple[float, float]:
        fm, pd = self._screw(d_m, lead, mu)
        return float(fm), float(pd)

    def direct(self) -> tuple[float, float]:
        r = self._direct()
        return float(r["f_max"]), float(r["p_dot_max"])


def model_for(params_file: Path | str) -> Model:
    p, out = runner.bundle_for(params_file)
    return Model(p, out)


def stroke(p: Params) -> tuple[float, float]:
    """(l_min, contraction at l_min) with the derived stroke limit."""
    th = stroke_limit_angle(p)
    l_min = math.sqrt(p.string.unwound_length**2 - (th * p.string.radius) ** 2)
    return l_min, p.string.unwound_length - l_min


def lambda_extrema(m: Model, bound: float = FIG23_RANGE, grid: int = 41) -> dict:
    """Min and max of each lambda_n over theta in [-bound, bound]^2: the best grid point refined
    by bounded L-BFGS-B with the generated Jacobian (corners and edges included)."""
    t = np.linspace(-bound, bound, grid)
    T1, T2 = np.meshgrid(t, t, indexing="ij")
    L = m.lam_grid(T1, T2)
    out = {"min": [], "max": [], "argmin": [], "argmax": []}
    for n in range(3):
        for sense, key in ((1.0, "min"), (-1.0, "max")):
            vals = sense * L[n]
            starts = [np.unravel_index(i, vals.shape) for i in np.argsort(vals, axis=None)[:4]]
            best = None
            for i, j in starts:
                res = minimize(
                    lambda x, sense=sense, n=n: sense * m.lam(x)[n],
                    [T1[i, j], T2[i, j]],
                    jac=lambda x, sense=sense, n=n: sense * m.jac(x)[:, n],
                    bounds=[(-bound, bound)] * 2,
                    method="L-BFGS-B",
                    options={"ftol": 1e-15, "gtol": 1e-12},
                )
                if best is None or res.fun < best.fun:
                    best = res
            out[key].append(float(sense * best.fun))
            out["arg" + key].append([float(v) for v in best.x])
    return out


def crossovers(m: Model, p_hi: float) -> dict:
    """For each leadscrew: the contraction p at which the TSA's f_max and p_dot_max equal the
    leadscrew's (None where they do not cross inside the stroke (0, p_hi])."""
    ps = np.linspace(1e-7, p_hi, 2001)
    fm, pd = m.performance(ps)
    out = {}
    for name, d_m, lead in LEADSCREWS:
        f_s, v_s = m.leadscrew(d_m, lead)
        entry = {"d_m": d_m, "lead": lead, "mu": MU, "f_max": f_s, "p_dot_max": v_s}
        for key, curve, level, fn in (("f_max", fm, f_s, 0), ("p_dot_max", pd, v_s, 1)):
            diff = curve - level
            idx = np.where(np.sign(diff[:-1]) * np.sign(diff[1:]) < 0)[0]
            if len(idx):
                a, b = ps[idx[0]], ps[idx[0] + 1]
                root = brentq(
                    lambda x, fn=fn, level=level: m.performance(np.array([x]))[fn][0] - level,
                    a,
                    b,
                    xtol=1e-14,
                )
                entry[f"{key}_crossover_p"] = float(root)
            else:
                entry[f"{key}_crossover_p"] = None
        out[name] = entry
    return out


def stroke_window(m: Model, f_min: float, bound: float = FIG23_RANGE) -> tuple[float, float]:
    """Contraction range used over theta in [-bound, bound]^2 at tension f_min:
    p = l_u - (lambda - f_min / K_L)."""
    ext = lambda_extrema(m, bound, grid=21)
    lu, k = m.params.string.unwound_length, m.params.string.stiffness
    return lu - (max(ext["max"]) - f_min / k), lu - (min(ext["min"]) - f_min / k)


def analyse(params_file: Path | str, directory: Path) -> tuple[dict, dict]:
    """Numbers for metrics.json and the data the figures need."""
    base = model_for(params_file)
    p = base.params
    l_min, p_max = stroke(p)
    radius_models = {}
    for r in RADII:
        pf = runner.variant(params_file, {"geometry.r": r}, f"{p.name}_r{int(round(r * 1e4)):03d}", directory)
        radius_models[r] = model_for(pf)
    lambda_range = {
        f"{r:g}": {k: v for k, v in lambda_extrema(mr).items()} for r, mr in radius_models.items()
    }
    numbers = {
        "lambda_range": {k: {"min": v["min"], "max": v["max"]} for k, v in lambda_range.items()},
        "lambda_range_arg": {
            k: {"argmin": v["argmin"], "argmax": v["argmax"]} for k, v in lambda_range.items()
        },
        "crossover": crossovers(base, p_max),
        "l_min_ratio": l_min / p.string.unwound_length,
        "l_min_ratio_printed_eq2": 1 / math.sqrt(math.pi**2 / 2 + 1),
        "direct_drive": dict(zip(("f_max", "p_dot_max"), base.direct(), strict=True)),
        "stroke_windows": {f"{f:g}": list(stroke_window(base, f)) for f in FMIN_WINDOWS},
        "stroke_windows_r_0.005": {
            f"{f:g}": list(stroke_window(radius_models[0.005], f)) for f in FMIN_WINDOWS
        },
        "params": str(params_file),
    }
    return numbers, {
        "base": base,
        "radii": radius_models,
        "lambda_range": lambda_range,
        "p_max": p_max,
        "l_min": l_min,
    }
