"""The online adaptation's recursive-least-squares step as one generated function (the bundle's
control.adapt; its README, "Adaptation").

On the low-passed regressor Y_f (2 x 9) and measured torque y_f (2), with the covariance P (9 x 9) and the raw
estimate pi_raw of the base parameters pi_b (derive/model/regressor.py):

    S = lambda sigma_tau^2 I + Y_f P Y_f^T,            K = P Y_f^T S^-1  (S by its adjugate over det S)
    pi_raw <- clamp(pi_raw + K (y_f - Y_f pi_raw),  pi_file +- ADAPT_RAW_LIMIT sigma)
    P      <- clamp((P - K Y_f P) g,  +- ADAPT_P_LIMIT sigma_j sigma_k),  g = 1/lambda while
              trace(P_new / sigma^2) < 9 (the prior's), else 1: forgetting, but never above the prior

then the estimate used moves towards the raw one projected (the [envelope]'s box or pi_file +- ADAPT_RANGE
sigma, principal inertias >= ADAPT_J_MIN) by at most ADAPT_RATE sigma per second. In the order of operations
of the loops it replaced in the bundle's C (sums left to right), but for S's off-diagonal, taken once (S is
symmetric), and with the upper triangle of P read only. Where det S <= ADAPT_DET_MIN the period carries no
information: the function itself leaves every state as it is (a zero gain, no forgetting, a zero rate bound).
The file's pi_b is folded in; the bundle's ADAPT_* macros, which a firmware build may override, enter as the
run-time input ``tuning`` (TUNING's order). Unrolled, it costs fewer instructions than the loops did
(bench/results.md, the adaptation's step).
"""

from __future__ import annotations

import casadi as ca

from .. import constants as K
from ..model import regressor as reg
from .common import ModelSX
from .spec import FunctionSpec, make_function

NAME = "triad_adapt_rls"


TUNING = (
    "noise",  # lambda sigma_tau^2 (N^2 m^2)
    "inv_forgetting",  # 1 / lambda
    "inv_var_h",  # 1 / sigma_h^2, 1 / sigma_J^2: the trace's weights
    "inv_var_j",
    "p_bound_hh",  # ADAPT_P_LIMIT sigma_j sigma_k: two first moments, a moment and an inertia, two inertias
    "p_bound_hj",
    "p_bound_jj",
    "raw_h",  # ADAPT_RAW_LIMIT sigma_h, ADAPT_RAW_LIMIT sigma_J
    "raw_j",
    "det_min",  # ADAPT_DET_MIN (N^2 m^2): the gate (below it the period carries no information)
    "range_h",  # ADAPT_RANGE sigma_h, ADAPT_RANGE sigma_J: the projection about the file's pi_b
    "range_j",
    "fault_h",  # ADAPT_FAULT_RANGE sigma_h, ADAPT_FAULT_RANGE sigma_J: beyond it, the fault bit
    "fault_j",
    "rate_h",  # ADAPT_RATE sigma_h DT ADAPT_EVERY, the same for sigma_J: the used estimate's largest change
    "rate_j",
    "j_min",  # ADAPT_J_MIN (kg m^2): the least principal inertia about the pivot the estimate used takes
)  # the bundle's overridable ADAPT_* macros as a run-time input (tsa_config.h), in this order


def _between(v: ca.SX, lo: ca.SX | float, hi: ca.SX | float) -> ca.SX:
    """v clamped to [lo, hi] by fmax and fmin (C ternaries in the generated code, which an interval analysis
    bounds; CasADi's if_else is a sum of products, which it does not). A NaN comes out as lo: the state stays
    bounded and finite."""
    return ca.fmin(ca.fmax(v, lo), hi)


def _sum(terms: list[ca.SX], start: ca.SX | float = 0.0) -> ca.SX:
    """start + terms[0] + terms[1] + ..., left to right (the C's accumulation order)."""
    acc = ca.SX(start)
    for t in terms:
        acc = acc + t
    return acc


IN_PLACE = {0: 1, 3: 2, 4: 3}  # input -> the output the bundle writes over it: P, pi_raw, pi


def in_place(fn: ca.Function, pairs: dict[int, int]) -> bool:
    """Whether output pairs[i] may overwrite input i (res[pairs[i]] = arg[i]) in fn's generated C: in fn's
    algorithm (the order its C runs in) every entry of input i is read once, before the output writes the same
    entry; an entry the function does not read may be written at any time."""
    if not fn.is_a("SXFunction"):  # an MX function's algorithm is not its generated C's order
        return False
    read: dict[tuple[int, int], int] = {}
    written: dict[tuple[int, int], int] = {}
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        if op == ca.OP_INPUT and fn.instruction_input(k)[0] in pairs:
            i, nz = fn.instruction_input(k)
            if (i, nz) in read:
                return False
            read[(i, nz)] = k
        elif op == ca.OP_OUTPUT:
            o, nz = fn.instruction_output(k)
            written.setdefault((o, nz), k)
    return all(written.get((pairs[i], nz), fn.n_instructions()) > at for (i, nz), at in read.items())


def build(m: ModelSX) -> list[FunctionSpec]:
    P, Yf_in = ca.SX.sym("P", 9, 9), ca.SX.sym("Yf", 2, 9)
    yf, pi_raw, tuning = ca.SX.sym("yf", 2), ca.SX.sym("pi_raw", 9), ca.SX.sym("tuning", len(TUNING))
    pi_used = ca.SX.sym("pi", 9)
    t = dict(zip(TUNING, ca.vertsplit(tuning), strict=True))
    # An entry of Y_b that is 0 in the derivation stays 0 in its low-pass (which starts at 0): 0 here.
    Yf = ca.SX(2, 9)
    for k in reg.adapt_signals():
        Yf[k % 2, k // 2] = Yf_in[k % 2, k // 2]
    moment = [j < 3 for j in range(9)]  # pi_b = (h_1, h_2, h_3, J_xx, ...): first moments, then inertias
    pi_file = [float(v) for v in reg.base_parameters_of(m.p)]

    def upper(j: int, k: int) -> ca.SX:  # P is symmetric: its upper triangle is read only
        return P[min(j, k), max(j, k)]

    PYt = [[_sum([upper(j, k) * Yf[i, k] for k in range(9)]) for i in range(2)] for j in range(9)]
    # S = lambda sigma_tau^2 I + Yf P Yf^T is symmetric: its off-diagonal once
    S00, S01, S11 = (
        _sum([Yf[i, j] * PYt[j][k] for j in range(9)], t["noise"] if i == k else 0.0)
        for i, k in ((0, 0), (0, 1), (1, 1))
    )
    S = [[S00, S01], [S01, S11]]
    det = S[0][0] * S[1][1] - S[0][1] * S[1][0]
    # No information (det S <= ADAPT_DET_MIN): a zero gain, no forgetting and a zero rate bound leave P,
    # pi_raw and pi as they are, exactly. The division's floor never divides by det <= 0 in the branch not
    # taken.
    informed = det > t["det_min"]
    safe_det = ca.fmax(det, t["det_min"])
    gain = [
        [
            ca.if_else(informed, (PYt[j][0] * S[1][1] - PYt[j][1] * S[1][0]) / safe_det, 0),
            ca.if_else(informed, (PYt[j][1] * S[0][0] - PYt[j][0] * S[0][1]) / safe_det, 0),
        ]
        for j in range(9)
    ]
    e = []  # term by term, as the C did: e_i = yf_i - Y_i0 pi_0 - Y_i1 pi_1 - ...
    for i in range(2):
        acc = yf[i]
        for j in range(9):
            acc = acc - Yf[i, j] * pi_raw[j]
        e.append(acc)
    raw = []
    for j in range(9):
        lim = t["raw_h"] if moment[j] else t["raw_j"]
        v = pi_raw[j] + (gain[j][0] * e[0] + gain[j][1] * e[1])
        raw.append(_between(v, pi_file[j] - lim, pi_file[j] + lim))
    weight = [t["inv_var_h"] if moment[j] else t["inv_var_j"] for j in range(9)]
    trace = _sum(
        [(P[j, j] - (gain[j][0] * PYt[j][0] + gain[j][1] * PYt[j][1])) * weight[j] for j in range(9)]
    )
    g = ca.if_else(ca.logic_and(informed, trace < 9.0), t["inv_forgetting"], 1.0)
    # The estimate used moves towards the raw one projected (into the [envelope]'s box, or the file's
    # pi_b +- ADAPT_RANGE sigma; principal inertias >= ADAPT_J_MIN) by at most ADAPT_RATE sigma per second,
    # and stays where it can be (a clamp that never binds, a bound for an interval analysis: the hull of the
    # file's pi_b and the targets; with an [envelope], regressor.used_bounds).
    # The fault: the raw estimate beyond ADAPT_FAULT_RANGE sigma.
    box = reg.envelope_bounds(m.p, reg.prior_sigma(m.p), K.ADAPT_ENVELOPE_MARGIN)
    used_lo, used_hi = reg.used_bounds(m.p)
    used, excess = [], ca.SX(-1.0)
    rate = {kind: ca.if_else(informed, t["rate_" + kind], 0) for kind in ("h", "j")}
    for j in range(9):
        kind = "h" if moment[j] else "j"
        dev = raw[j] - pi_file[j]
        lo: ca.SX | float
        hi: ca.SX | float
        if box is None:
            target = pi_file[j] + _between(dev, -t["range_" + kind], t["range_" + kind])
            # the hull of the file's pi_b and every target, widened by one rate step, from the run-time
            # tuning: a firmware build's own ADAPT_SIGMA_*, ADAPT_RANGE or ADAPT_RATE moves it along
            reach = t["range_" + kind] + t["rate_" + kind]
            lo, hi = pi_file[j] - reach, pi_file[j] + reach
            if 3 <= j < 6:
                hi = ca.fmax(hi, t["j_min"] + t["rate_j"])
        else:  # the [envelope]'s box is the declared payloads': no tuning moves it
            target = _between(raw[j], float(box[0][j]), float(box[1][j]))
            lo, hi = float(used_lo[j]), float(used_hi[j])
        if 3 <= j < 6:
            target = ca.fmax(target, t["j_min"])
        step = _between(target - pi_used[j], -rate[kind], rate[kind])  # +-0 without information
        used.append(_between(pi_used[j] + step, lo, hi))
        excess = ca.fmax(excess, ca.fabs(dev) - t["fault_" + kind])
    cov = ca.SX(9, 9)
    for j in range(9):
        for k in range(j, 9):
            v = (P[j, k] - (gain[j][0] * PYt[k][0] + gain[j][1] * PYt[k][1])) * g
            bound = t["p_bound_" + ("h" if moment[j] else "j") + ("h" if moment[k] else "j")]
            cov[j, k] = cov[k, j] = _between(v, -bound, bound)
    spec = make_function(
        NAME,
        [("P", P), ("Yf", Yf_in), ("yf", yf), ("pi_raw", pi_raw), ("pi", pi_used), ("tuning", tuning)],
        [
            ("det", det),
            ("P_next", cov),
            ("pi_raw_next", ca.vertcat(*raw)),
            ("pi_next", ca.vertcat(*used)),
            ("dpi", ca.vertcat(*used) - ca.DM(pi_file)),
            ("beyond", excess),
        ],
        "Beyond the paper: one step of the online adaptation's estimator, unrolled: for the covariance P "
        "(9 x 9, symmetric, its upper triangle read; pi_b's units squared), the low-passed regressor Yf (2 x "
        "9, column-major) and torque yf (N m) of triad_adapt_regression, the raw estimate pi_raw and the "
        "estimate used pi (triad_regressor's order) and the bundle's tuning "
        f"({', '.join(TUNING)}): det S (N^2 m^2), the next covariance and raw estimate by recursive least "
        "squares, the next estimate used, pi - pi_b of the file (C2's dpi), and beyond, > 0 where the raw "
        "estimate is beyond ADAPT_FAULT_RANGE sigma in some base parameter (the fault; the largest excess, "
        "in that parameter's units); where det S <= ADAPT_DET_MIN every state stays as it is. Each entry "
        "of P, pi_raw and pi is read once, before its next value is written: the bundle updates them in "
        "place. derive/functions/adaptation.py.",
    )
    assert in_place(spec.function, IN_PLACE), "triad_adapt_rls cannot update in place"
    return [spec]
