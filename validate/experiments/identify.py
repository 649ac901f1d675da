"""Offline identification (``python -m validate identify``): a joint's strings and follower from a log.

Input: a CSV log with the header of :data:`LOG_COLUMNS` (s, rad, N, rad; at least MIN_RATE_HZ; noisy),
optionally followed by :data:`ESTIMATE_COLUMNS` (N m: the bundle's external-torque estimate; its rows
above the contact threshold are left out of step 2), from the harness (``validate run --log DIR``) or
from hardware, and a BASE parameter file for what is not identified (geometry, l_u, motors, control).

1. Strings, eq. 1: f_n = K_L (lambda_n(theta) - sqrt(l_u^2 - theta_s,n^2 r_s^2)) on the samples
   where the string is taut, for (K_L, r_s) by nonlinear least squares (scipy.optimize.least_squares).
2. Follower: tau = -J_Lambda(theta) f = Y_b(theta, theta_dot, theta_ddot) pi_b (derive.model.regressor),
   by least squares with the columns scaled to unit norm; standard errors from the residual variance.
   Both sides through the same zero-phase low-pass (Butterworth, FILTER_ORDER, FILTER_HZ, forward and
   backward), theta_dot and theta_ddot the derivatives of the filtered theta: a linear time-invariant
   filter commutes with d/dt, so what it does to theta_ddot it does to the torque's terms linear in it
   (the inertia's; the rest, nonlinear in theta and theta_dot, alike where they vary slowly against the
   filter) (:func:`_lowpass`). The log's rate must be at least MIN_RATE_HZ.
3. OUT.toml: BASE with the identified K_L, r_s and the physically consistent follower nearest the data
   (centre of mass and a Cholesky factor of its inertia fitted to the same equations: a positive-definite
   inertia by construction, poorly excited directions kept physical), with the weighed mass (--mass: the
   mass alone is not identifiable, the pivot is fixed) or BASE's mass when its consistent fit explains the
   data within 5 % of the unconstrained fit; OUT.json beside it (estimates, standard errors, condition
   number, residuals).
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import scipy.optimize

from derive.functions import build_functions
from derive.model import regressor as reg
from derive.params import Params, ParamsError, dump_params, load, parse

from .identify_log import ESTIMATE_COLUMNS as ESTIMATE_COLUMNS
from .identify_log import LOG_COLUMNS as LOG_COLUMNS
from .identify_log import MIN_ROWS as MIN_ROWS
from .identify_log import IdentifyError as IdentifyError
from .identify_log import Log as Log
from .identify_log import read_log as read_log
from .identify_log import write_log as write_log
from .identify_log import write_run_log as write_run_log

CONTACT_SETTLE_TIME_CONSTANTS = 3.0  # after a row above the threshold: 3 / K_O s of the estimate's decay
TAUT_FORCE = 0.5  # N: samples with every tension above this enter the string fit
FILTER_HZ = 5.0  # Hz: the low-pass on theta and the torque (the excite multi-sine reaches 2.3 Hz)
FILTER_ORDER = 4  # forward and backward: a zero-phase filter of twice this order
FILTER_REACH_S = 1.0 / FILTER_HZ  # s: how far a sample spreads through the filter
# s trimmed at each end: the filter's edge transient (at 0.2 s θ̈ is off by up to 6 %, at 0.5 s 0.2 %)
EDGE_S = 0.5
MIN_RATE_HZ = 10 * FILTER_HZ  # a slower log cannot carry the filtered band through central differences


def contact_rows(p: Params, log: Log) -> tuple[np.ndarray, float]:
    """(rows to leave out of the follower's fit, the threshold in N m): where the logged estimate exceeds
    BASE's contact threshold (derive.model.observer.observer_constants, the bundle's TSA_CONTACT_THRESHOLD)
    on either axis, widened by the filter's reach before and CONTACT_SETTLE_TIME_CONSTANTS / K_O after."""
    from derive.model.observer import observer_constants

    obs = observer_constants(p)
    above = np.any(np.abs(log.external_torque) > obs["threshold"], axis=1)
    dt = float(np.median(np.diff(log.t)))
    before = int(math.ceil(FILTER_REACH_S / dt))
    after = int(math.ceil(CONTACT_SETTLE_TIME_CONSTANTS / obs["gain"] / dt)) + before
    rows = np.flatnonzero(above)
    marks = np.zeros(len(above) + 1, int)  # difference array: +1 where a left-out span starts, -1 past it
    np.add.at(marks, np.maximum(rows - before, 0), 1)
    np.add.at(marks, np.minimum(rows + after + 1, len(above)), -1)
    return np.cumsum(marks[:-1]) > 0, float(obs["threshold"])


def identify_strings(p: Params, fns, log: Log) -> tuple[np.ndarray, np.ndarray, float]:
    """(K_L, r_s), their standard errors and the residual RMS (N) of eq. 1 on the taut samples."""
    taut = np.all(log.force > TAUT_FORCE, axis=1)
    if taut.sum() < 50:
        raise IdentifyError(
            f"the log has {int(taut.sum())} samples with every string above {TAUT_FORCE} N: expected at "
            "least 50 (wound strings)"
        )
    lam = np.array(fns["triad_lambda"].map(int(taut.sum()))(log.theta[taut].T)).T
    ts, f, lu = log.motor_angle[taut], log.force[taut], p.string.unwound_length

    def residual(x):
        kl, rs = x
        return (kl * (lam - np.sqrt(np.maximum(lu**2 - (ts * rs) ** 2, 0.0))) - f).ravel()

    x0 = np.array([p.string.stiffness, p.string.radius])
    sol = scipy.optimize.least_squares(residual, x0, x_scale=x0, method="lm")
    dof = max(1, sol.fun.size - 2)
    s2 = float(sol.fun @ sol.fun) / dof
    norms = np.linalg.norm(sol.jac, axis=0)  # columns scaled: K_L and r_s differ by 10^7
    Js = sol.jac / norms
    cov = s2 * np.linalg.inv(Js.T @ Js) / np.outer(norms, norms)
    return sol.x, np.sqrt(np.diag(cov)), math.sqrt(s2)


def _lowpass(x: np.ndarray, dt: float) -> np.ndarray:
    """x (rows: samples dt apart) low-passed at FILTER_HZ, zero phase. Its derivatives are taken as central
    differences of this, not a differentiating filter's own: a Savitzky-Golay derivative is not the
    derivative of the Savitzky-Golay smoothing, and on a log with a 6.5 Hz oscillation beside the
    excitation (zoo_1_127 of seed 1, its drive at its speed limit on 10 % of the periods) that mismatch
    alone moved the identified first moment by 9 %."""
    import scipy.signal  # here: its import costs every `validate` process a second

    sos = scipy.signal.butter(FILTER_ORDER, FILTER_HZ, fs=1.0 / dt, output="sos")
    return scipy.signal.sosfiltfilt(sos, x, axis=0)


def identify_follower(p: Params, fns, log: Log, leave_out: np.ndarray | None = None) -> dict:
    """pi_b by least squares on tau - tau_known = Y_b pi_b, tau = -J_Lambda f (tau_known: the model's torque
    beyond the follower's inertia, 0 for eq. 5), with standard errors, cond(Y) and residual RMS;
    ``leave_out``: rows (of the log) kept out of the fit after the filtering, e.g. :func:`contact_rows`."""
    dt = float(np.median(np.diff(log.t)))
    if not 1.0 / dt >= MIN_RATE_HZ:
        raise IdentifyError(
            f"the log's sample rate is {1.0 / dt:.4g} Hz: expected at least {MIN_RATE_HZ:g} Hz "
            f"(the follower's fit low-passes at {FILTER_HZ:g} Hz and differentiates twice)"
        )
    theta = _lowpass(log.theta, dt)
    theta_dot = np.gradient(theta, dt, axis=0)
    theta_ddot = np.gradient(theta_dot, dt, axis=0)
    n_all = len(log.t)
    keep = np.zeros(n_all, bool)
    keep[int(EDGE_S / dt) : n_all - int(EDGE_S / dt)] = True
    if leave_out is not None:
        keep &= ~leave_out
        if keep.sum() < MIN_ROWS:
            raise IdentifyError(
                f"the log has {int(keep.sum())} rows without an external torque above the contact threshold: "
                f"expected at least {MIN_ROWS}"
            )
    if keep.sum() < MIN_ROWS:
        raise IdentifyError(
            f"the log has {int(keep.sum())} rows once {EDGE_S:g} s are trimmed at each end (the filter's "
            f"edges): expected at least {MIN_ROWS}; log a longer excitation"
        )
    J_all = np.array(fns["triad_jacobian"].map(n_all)(theta.T)).reshape(2, 3, n_all, order="F")
    # The same zero-phase filter on both sides of tau = Y pi: what it does to theta_ddot it does to tau.
    tau_all = _lowpass(-np.einsum("isk,ks->ki", J_all, log.force), dt)  # n x 2: -J_Lambda f
    th, thd, thdd, tau = theta[keep], theta_dot[keep], theta_ddot[keep], tau_all[keep]
    n = len(th)
    Y = np.array(fns["triad_regressor"].map(n)(th.T, thd.T, thdd.T)).reshape(2, 9, n, order="F")
    # The model's torque beyond the follower's inertia (tau - Y_b pi_b: a joint term with a parameter of its
    # own, derive/model/regressor.py known_torque; 0 for eq. 5) is not the follower's to fit.
    pi_file = np.array(fns["triad_base_parameters"]()["pi_b"]).ravel()
    known = np.array(fns["triad_inverse_dynamics"].map(n)(th.T, thd.T, thdd.T)).T - np.einsum(
        "ijk,j->ki", Y, pi_file
    )
    A = np.transpose(Y, (2, 0, 1)).reshape(2 * n, 9)
    b = (tau - known).reshape(2 * n)
    scale = np.linalg.norm(A, axis=0)
    if np.any(scale == 0):
        raise IdentifyError("the log does not excite every base parameter (a regressor column is zero)")
    As = A / scale
    sol, *_ = np.linalg.lstsq(As, b, rcond=None)
    pi_b = sol / scale
    res = b - A @ pi_b
    s2 = float(res @ res) / max(1, len(b) - 9)
    cov = s2 * np.linalg.inv(As.T @ As) / np.outer(scale, scale)
    return {
        "pi_b": pi_b,
        "std": np.sqrt(np.diag(cov)),
        "condition_number": float(np.linalg.cond(As)),
        "residual_rms_Nm": math.sqrt(s2),
        "samples": int(n),
        "A": A,
        "b": b,
    }


def _tril(x: np.ndarray) -> np.ndarray:
    return np.array([[x[0], 0.0, 0.0], [x[1], x[2], 0.0], [x[3], x[4], x[5]]])


def consistent_fit(fit: dict, mass: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The physically consistent follower nearest the data: minimise |A pi_b(c, L) - b| over the centre of
    mass c and a Cholesky factor L of the inertia about it (I_c = L L^T, positive semi-definite by
    construction) with the mass fixed; starts from the unconstrained estimate, its inertia's eigenvalues
    clipped. Returns (c, I_c, residual RMS in N m)."""
    A, b = fit["A"], fit["b"]
    c0, I0 = reg.follower_from_base(fit["pi_b"], mass)
    w, V = np.linalg.eigh(0.5 * (I0 + I0.T))
    w = np.maximum(w, 1e-3 * max(w.max(), 1e-12))
    L0 = np.linalg.cholesky(V @ np.diag(w) @ V.T)
    x0 = np.concatenate([c0, L0[np.tril_indices(3)]])

    def pi_of(x):
        L = _tril(x[3:])
        return reg.base_parameters(mass, x[:3], L @ L.T)

    def residual(x):
        return A @ pi_of(x) - b

    scale = np.concatenate(
        [np.full(3, max(np.abs(c0).max(), 1e-3)), np.full(6, math.sqrt(max(w.max(), 1e-12)))]
    )
    sol = scipy.optimize.least_squares(residual, x0, x_scale=scale, method="trf")
    L = _tril(sol.x[3:])
    return sol.x[:3], L @ L.T, math.sqrt(float(sol.fun @ sol.fun) / max(1, len(b) - 9))


REPRESENT_TOLERANCE = 1.05  # a mass represents the data when the consistent fit's residual is within 5 %


def follower_for(p: Params, fit: dict, mass: float | None) -> tuple[float, np.ndarray, np.ndarray, float]:
    """(mass, rho, inertia about the centre of mass, residual RMS) of the consistent follower: with the
    weighed mass, else BASE's mass when its consistent fit explains the data as well as the unconstrained one.
    """
    m = mass if mass is not None else p.follower.mass
    c, inertia, rms = consistent_fit(fit, m)
    if mass is None and rms > REPRESENT_TOLERANCE * fit["residual_rms_Nm"]:
        raise IdentifyError(
            f"follower.mass = {m!r} (BASE's) cannot represent the identified follower with a "
            f"positive-definite inertia (residual {rms:.3g} against {fit['residual_rms_Nm']:.3g} N m): "
            "expected --mass KG, the weighed follower"
        )
    return m, c - np.array([0.0, 0.0, p.geometry.l2]), inertia, rms


def identify(log_path: Path, base_path: Path, out: Path, mass: float | None = None) -> dict:
    """Identify from ``log_path`` with BASE ``base_path``; write OUT.toml and OUT.json; returns the JSON
    dict."""
    if mass is not None and not (math.isfinite(mass) and mass > 0):
        raise IdentifyError(f"--mass = {mass!r}: expected a positive mass in kg")
    p = load(base_path)
    log = read_log(log_path)
    fns = {s.name: s.function for s in build_functions(p)}
    strings, strings_std, strings_rms = identify_strings(p, fns, log)
    # J_Lambda depends on the geometry and Y_b on gravity alone: BASE's functions serve the follower fit too.
    contact, threshold = contact_rows(p, log) if log.external_torque is not None else (None, None)
    fol = identify_follower(p, fns, log, leave_out=contact)
    m, rho, inertia, consistent_rms = follower_for(p, fol, mass)
    doc = {
        **p.raw,
        "name": f"{p.name}_identified",
        "string": {**p.raw["string"], "stiffness": float(strings[0]), "radius": float(strings[1])},
        "follower": {
            **p.raw["follower"],
            "mass": float(m),
            "com": [float(v) for v in rho],
            "inertia": [[float(v) for v in row] for row in 0.5 * (inertia + inertia.T)],
        },
    }
    text = dump_params(doc)
    try:
        parse(tomllib.loads(text), str(out))  # the result is a valid parameter file
    except ParamsError as err:  # e.g. an inertia the log never excited, fitted to ~0
        raise IdentifyError(
            f"the identified follower is no valid parameter file ({err}): the log does not excite it enough; "
            "log a longer or larger excitation"
        ) from None
    result = {
        "log": str(log_path),
        "base": str(base_path),
        "samples": len(log.t),
        "strings": {
            "stiffness_N_per_m": float(strings[0]),
            "stiffness_std": float(strings_std[0]),
            "radius_m": float(strings[1]),
            "radius_std": float(strings_std[1]),
            "residual_rms_N": strings_rms,
        },
        "base_parameters": {
            name: {"value": float(v), "std": float(s), "unit": u}
            for name, v, s, u in zip(reg.BASE_NAMES, fol["pi_b"], fol["std"], reg.BASE_UNITS, strict=True)
        },
        "condition_number": fol["condition_number"],
        "residual_rms_Nm": fol["residual_rms_Nm"],
        "consistent_residual_rms_Nm": consistent_rms,
        "follower": {
            "mass_kg": float(m),
            "mass_from": "--mass" if mass is not None else "BASE",
            "com_m": [float(v) for v in rho],
            "inertia_kg_m2": doc["follower"]["inertia"],
        },
    }
    if contact is not None:
        result["external_torque"] = {
            "threshold_Nm": threshold,
            "rows_left_out": int(contact.sum()),
            "max_abs_Nm": float(np.max(np.abs(log.external_torque))),
        }
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for path, body in ((out, text), (out.with_suffix(".json"), json.dumps(result, indent=1) + "\n")):
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(body)
        tmp.replace(path)
    return result


def identify_run(result, params_file: Path, directory: Path) -> dict:
    """A closed-loop run's sensor log (its measured angles and tensions, the motor angles) through
    :func:`identify` with the weighed mass given, scored against the plant that produced it: relative
    errors of K_L, r_s and the follower's first moment about the pivot, m (ρ + l2 e_z)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    csv = write_run_log(directory / f"{result.key}.csv", result)
    p = load(params_file)
    got = identify(csv, params_file, directory / "identified.toml", mass=p.follower.mass)
    l2 = np.array([0.0, 0.0, p.geometry.l2])
    true_moment = p.follower.mass * (np.array(p.follower.com) + l2)
    got_moment = got["follower"]["mass_kg"] * (np.array(got["follower"]["com_m"]) + l2)
    scale = p.follower.mass * max(np.linalg.norm(np.array(p.follower.com) + l2), 1e-3)
    return {
        "stiffness_rel_error": float(abs(got["strings"]["stiffness_N_per_m"] / p.string.stiffness - 1)),
        "radius_rel_error": float(abs(got["strings"]["radius_m"] / p.string.radius - 1)),
        "first_moment_rel_error": float(np.linalg.norm(got_moment - true_moment) / scale),
        "excite_faults": int(result.metrics["faults"]),
        "time_scale": float(result.scenario.time_scale),
        "amplitude_scale": float(result.scenario.amplitude_scale),
        "log": result.key,
    }
