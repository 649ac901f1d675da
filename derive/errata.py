"""The paper's printed closed forms, transcribed literally, checked against the derivation.

For each printed form: a numeric comparison at seeded random points decides
quickly; where it finds no difference the symbolic difference is simplified and
must reduce to zero for ``agrees`` to be true. Where they differ, ``detail``
gives a numeric counterexample (and the simplified difference where it is
short) and what the toolchain uses instead. Assumptions are the paper's own:
rho_1 = rho_2 = 0, diagonal inertia, gravity along -z, Table I symbols left
symbolic. The comparison itself is in :mod:`derive.errata_compare`.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import sympy as sp

from .errata_compare import _compare, _short
from .model import allocation, comparison, dynamics, kinematics, tsa
from .model import symbols as S
from .model.control_law import deadband

th1, th2 = S.theta
dth1, dth2 = S.theta_dot
c1, s1, c2, s2 = sp.cos(th1), sp.sin(th1), sp.cos(th2), sp.sin(th2)

# The paper's special case of the general model.
PAPER_CASE = {
    S.rho[0]: 0,
    S.rho[1]: 0,
    S.inertia[0, 1]: 0,
    S.inertia[0, 2]: 0,
    S.inertia[1, 2]: 0,
    S.gravity[0]: 0,
    S.gravity[1]: 0,
    S.gravity[2]: -S.g,
}


@dataclass(frozen=True)
class Verdict:
    equation: str
    quantity: str
    agrees: bool
    detail: str


def _rot_x_printed(a: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[0, 0, 0, 1], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def check_R2() -> Verdict:
    printed, derived = _rot_x_printed(th2), kinematics.rot_x(th2)
    ok, ev = _compare(printed, derived)
    detail = (
        f"{ev}. The printed first row [0 0 0 1] makes R_2 singular (det {sp.simplify(printed.det())}) "
        "and adds a unit x translation; a rotation about x has first row [1 0 0 0], which the toolchain "
        "uses."
    )
    return Verdict("3", "R_2", ok, detail)


def _printed_lambda_squares() -> list[sp.Expr]:
    l1, l2, r = S.l1, S.l2, S.r
    q3 = sp.sqrt(3)
    lam1 = (
        l1**2
        + 2 * l1 * l2 * c1 * c2
        + 2 * l1 * r * s2 * c1
        + l2**2
        + 2 * l2 * r * s2
        - 2 * r**2 * c2
        + 2 * r**2
    )
    a = l1**2 + 2 * l1 * l2 * c1 * c2
    b = q3 * l1 * r * s1 - l1 * r * s2 * c1 + l2**2
    c = q3 * l2 * r * s1 * c2 - l2 * r * s2
    d = q3 * r**2 * s1 * s2 / 2 - 3 * r**2 * c1 / 2 - r**2 * c2 / 2 + 2 * r**2
    return [lam1, a + b + c - d, a - b - c + d]


def check_lambdas() -> list[Verdict]:
    derived = kinematics.string_lengths_squared()
    out = []
    for n, printed in enumerate(_printed_lambda_squares()):
        ok, ev = _compare(printed, derived[n])
        detail = f"radicands compared (both lengths are their positive square roots): {ev}"
        if not ok:
            detail += (
                f"; printed - derived radicand = {_short(sp.expand(printed - derived[n]))}. "
                f"The toolchain uses the norm of the transform chain's position part, whose radicand is "
                f"{_short(sp.expand(derived[n]), 400)}"
            )
        out.append(Verdict("4", f"lambda_{n + 1}", ok, detail))
    return out


def _paper_dynamics() -> tuple:
    fk = dynamics.follower_kinematics()
    D = dynamics.mass_matrix(fk)
    C = dynamics.coriolis_matrix(D)
    G = dynamics.gravity_vector(fk)

    def sub(M: sp.Matrix) -> sp.Matrix:
        return M.subs(PAPER_CASE)

    return fk, sub(fk.J_v), sub(fk.J_omega), sub(D), sub(C), sub(G)


def check_dynamics() -> list[Verdict]:
    fk, Jv, Jw, D, C, G = _paper_dynamics()
    L = S.l2 + S.rho[2]
    I11, I22, I33, m, g = S.inertia[0, 0], S.inertia[1, 1], S.inertia[2, 2], S.m, S.g
    Jv_p = sp.Matrix([[L * c1 * c2, -L * s1 * s2], [0, -L * c2], [-L * s1 * c2, -L * s2 * c1]])
    Jw_p = sp.Matrix([[0, c1], [1, 0], [0, -s1]])
    l2, rho3 = S.l2, S.rho[2]
    D_p = sp.diag(
        I22 * c2**2 - I33 * c2**2 + I33 + l2**2 * m * c2**2 + 2 * l2 * m * rho3 * c2**2 + m * rho3**2 * c2**2,
        I11 + l2**2 * m + 2 * l2 * m * rho3 + m * rho3**2,
    )
    k = -I22 + I33 - l2**2 * m - 2 * l2 * m * rho3 - m * rho3**2
    C_p = sp.Matrix(
        [
            [k * sp.sin(2 * th2) * dth2**2 / 2, k * sp.sin(2 * th2) * dth1**2 / 2],
            [-k * sp.sin(2 * th2) * dth1**2 / 2, 0],
        ]
    )
    G_p = sp.Matrix([-g * m * L * s1 * c2, -g * m * L * s2 * c1])
    out = []
    ok, ev = _compare(Jv_p, Jv)
    out.append(
        Verdict("5", "J_v", ok, f"{ev} (J_v = d/dtheta of the centre of mass R_1 R_2 (l_2 + rho_3) e_z)")
    )
    ok, ev = _compare(Jw_p, Jw)
    out.append(Verdict("5", "J_omega", ok, f"{ev} (omega = thetadot_1 e_y + thetadot_2 R_1 e_x)"))
    ok, ev = _compare(D_p, D)
    out.append(
        Verdict("5", "D", ok, f"{ev}; the toolchain's D also keeps rho_1, rho_2 and the off-diagonal inertia")
    )
    ok, ev = _compare(C_p, C)
    detail = ev
    if not ok:
        christoffel = C.applyfunc(lambda e: sp.trigsimp(sp.expand(e)))  # = trigsimp(e), 9x faster
        detail += (
            f". The derived Christoffel form is C = {_short(christoffel, 300)}: every printed entry "
            "carries a squared rate (thetadot_2^2, thetadot_1^2) where the Christoffel sum is linear in the "
            "rates, so the printed C thetadot would be cubic in the rates. The toolchain uses the derived C."
        )
    out.append(Verdict("5", "C", ok, detail))
    ok, ev = _compare(G_p, G)
    out.append(Verdict("5", "G", ok, f"{ev} (G = dP/dtheta, P = -m g . p, gravity (0, 0, -g))"))
    return out


def check_force_matrix() -> Verdict:
    Jg = sp.Matrix(2, 3, sp.symbols("j_11 j_12 j_13 j_21 j_22 j_23", real=True))
    tau = S.tau
    fmin = S.f_min
    A = Jg.T  # rows are strings: the reading under which gamma(i) is defined
    cols = []
    for i in range(3):
        keep = [n for n in range(3) if n != i]
        A_minus = A.extract(keep, [0, 1])
        gamma = -(A_minus.T).inv() * (A[i, :].T * fmin + tau)
        cols.append(gamma)
    printed = sp.Matrix(
        [[fmin, cols[1][0], cols[2][0]], [cols[0][0], fmin, cols[2][1]], [cols[0][1], cols[1][1], fmin]]
    )
    derived = sp.Matrix(allocation.force_matrix_entries(Jg, tau, fmin))
    ok, ev = _compare(printed, derived, simplifier=sp.simplify)
    # Independent property: each derived column produces tau through tau = -J f.
    resid = (-Jg * derived[:, 0] - tau).applyfunc(sp.simplify)
    detail = (
        f"{ev}, for a generic 2x3 J_Lambda. The printed J_Lambda is 2x3 with rows theta_i, yet gamma(i) "
        f"removes 'row i' for i = 1..3: the rows meant are the strings', i.e. rows of J_Lambda^T; read so, "
        f"with tau = -J_Lambda f, the printed form equals the derivation (residual -J f - tau of column 1 = "
        f"{list(resid)})."
    )
    return Verdict("6", "F", ok, detail)


def check_tsa() -> list[Verdict]:
    theta_lit = sp.Symbol("theta", real=True)  # the printed numerator's bare theta
    lu, rs, ts = S.l_u, S.r_s, S.theta_s
    out = []
    ok, ev = _compare(sp.sqrt(lu**2 - ts**2 * rs**2), tsa.string_length())
    out.append(
        Verdict("1", "l_s", ok, f"{ev} (helix: l_s = N q, l_u = N sqrt(q^2 + (2 pi r_s)^2), N = theta_s/2pi)")
    )

    l_min, theta_max = tsa.stroke_limit()
    printed_lmin = lu / sp.sqrt(sp.pi**2 / 2 + 1)
    derived2 = l_min.subs(S.n_strings, 2)
    ok, ev = _compare(printed_lmin, derived2)
    out.append(
        Verdict(
            "2",
            "l_min",
            ok,
            (
                f"{ev}. From the pitch condition q >= 2 n r_s with q = 2 pi l_s/theta_s and eq. 1: "
                f"l_min = {sp.sstr(l_min)}; for n = 2, l_min/l_u = 1/sqrt(1 + pi^2/4) = "
                f"{float(derived2 / lu):.4f}, while the printed 1/sqrt(pi^2/2 + 1) = "
                f"{float(printed_lmin / lu):.4f} and the text's 'approx. 0.46' matches neither. The "
                f"toolchain uses the derived l_min (motor angle {sp.sstr(theta_max)})."
            ),
        )
    )

    printed_h = theta_lit * rs**2 / sp.sqrt(lu**2 - ts**2 * rs**2)
    ok, ev = _compare(printed_h, tsa.transmission())
    ok_fixed, _ = _compare(printed_h.subs(theta_lit, ts), tsa.transmission())
    out.append(
        Verdict(
            "7",
            "h",
            ok,
            (
                f"{ev}. The numerator's bare theta (the joint angle's symbol) must be theta_s: with "
                f"theta -> theta_s the printed h {'equals' if ok_fixed else 'still differs from'} "
                f"-d l_s/d theta_s, which the toolchain uses."
            ),
        )
    )

    lam = sp.Symbol("lambda_n", positive=True)
    ok, ev = _compare(lam - sp.sqrt(lu**2 - ts**2 * rs**2), tsa.elongation(ts, lam))
    out.append(
        Verdict(
            "7",
            "k",
            ok,
            (
                f"{ev}. But eq. 7 feeds this unsaturated k into the motor's load torque K_L h k, so a slack "
                f"string (k < 0) would push the motor; the plant uses the saturated tension K_L max(0, k) in "
                f"both the load torque and the output."
            ),
        )
    )
    return out


def _deadband_printed(w: float, h: float) -> float:
    if 10 <= w < h:
        return 10.0
    if -h < w <= -10:
        return -10.0
    if h <= w <= -h:
        return 0.0
    return w


def check_deadband() -> Verdict:
    b = 10.0
    mismatches = []
    for h in (0.0, 2.5, 5.0, 10.0):
        for k in range(-150, 151):
            w = k / 10
            if _deadband_printed(w, h) != deadband(w, b, h):
                mismatches.append((h, w, _deadband_printed(w, h), deadband(w, b, h)))
    ok = not mismatches
    ex = mismatches[len(mismatches) // 2] if mismatches else None
    detail = (
        "printed cases compared with the intended compensator on a grid of omega in [-15, 15], "
        "h in {0, 2.5, 5, 10}: "
        + (
            f"{len(mismatches)} mismatches, e.g. h = {ex[0]}, omega = {ex[1]}: printed {ex[2]}, "
            f"intended {ex[3]}. "
            if ex
            else "no mismatch. "
        )
        + "For h in [0, 10] the printed case '10 <= omega < h' is empty and 'h <= omega <= -h' holds only at "
        "h = omega = 0, so as printed the compensator never acts. The toolchain uses, with dead zone b and "
        "threshold h: b if h <= c < b, -b if -b < c <= -h, 0 if -h < c < h, c otherwise."
    )
    return Verdict("12", "deadband", ok, detail)


def check_performance() -> list[Verdict]:
    lu, rs, p = S.l_u, S.r_s, S.contraction
    tmax, wmax = tsa.tau_max, tsa.omega_max
    out = []
    printed_f = sp.sqrt((lu - p) ** 2) / (rs * sp.sqrt(p * (2 * lu - p))) * tmax
    ok, ev = _compare(printed_f, tsa.max_force(p))
    out.append(
        Verdict(
            "13", "f_max_tsa", ok, f"{ev} (+ branch; f(p) = 1/h(k^-1(p)), k^-1(p) = sqrt(p(2 l_u - p))/r_s)"
        )
    )
    printed_pd = wmax * rs * sp.sqrt(p * (2 * lu - p)) / sp.sqrt((lu - p) ** 2)
    ok, ev = _compare(printed_pd, tsa.max_stroke_velocity(p))
    out.append(Verdict("14", "p_dot_tsa", ok, f"{ev} (+ branch; p_dot = h(k^-1(p)) thetadot)"))
    dm, lead, mu = comparison.d_m, comparison.lead, comparison.mu
    printed_ls = 2 * tmax * (sp.pi * dm - lead * mu) / (dm * (lead + sp.pi * dm * mu))
    ok, ev = _compare(printed_ls, comparison.leadscrew_max_force())
    out.append(
        Verdict(
            "15",
            "f_max_leadscrew",
            ok,
            f"{ev} (force balance on the thread, lead angle tan a = lead/(pi d_m))",
        )
    )
    ok, ev = _compare(lead * wmax / (2 * sp.pi), comparison.leadscrew_max_velocity())
    out.append(Verdict("16", "p_dot_leadscrew", ok, ev))
    ok, ev = _compare(tmax / sp.sqrt(S.l2**2 + S.r**2), comparison.direct_drive_max_force())
    out.append(
        Verdict(
            "17", "f_max_direct", ok, f"{ev} (lever arm = pivot to follower anchor from the transform chain)"
        )
    )
    ok, ev = _compare(wmax * sp.sqrt(S.l2**2 + S.r**2), comparison.direct_drive_max_velocity())
    out.append(Verdict("18", "p_dot_direct", ok, ev))
    return out


def all_verdicts() -> list[Verdict]:
    return [
        check_R2(),
        *check_lambdas(),
        *check_dynamics(),
        check_force_matrix(),
        *check_tsa(),
        check_deadband(),
        *check_performance(),
    ]


def to_markdown(verdicts: list[Verdict]) -> str:
    lines = [
        "<!-- Generated by `python -m derive errata`: do not edit. -->",
        "# Errata: the paper's printed closed forms checked against the derivation",
        "",
        "Each printed form was transcribed literally and compared with the toolchain's derivation under the "
        "paper's own assumptions (rho_1 = rho_2 = 0, diagonal inertia, gravity along -z, Table I symbols "
        "symbolic): numerically at seeded random points, then symbolically (the difference must simplify "
        "to 0).",
        "",
        f"{sum(v.agrees for v in verdicts)} of {len(verdicts)} agree.",
        "",
        "| eq. | quantity | agrees | detail |",
        "|---|---|---|---|",
    ]
    for v in verdicts:
        lines.append(
            f"| {v.equation} | `{v.quantity}` | {'yes' if v.agrees else '**no**'} "
            f"| {v.detail.replace('|', '/')} |"
        )
    return "\n".join(lines) + "\n"


def write(out: Path) -> tuple[Path, Path]:
    out.mkdir(parents=True, exist_ok=True)
    verdicts = all_verdicts()
    json_path, md_path = out / "errata.json", out / "errata.md"
    json_path.write_text(json.dumps([asdict(v) for v in verdicts], indent=2) + "\n")
    md_path.write_text(to_markdown(verdicts))
    return json_path, md_path
