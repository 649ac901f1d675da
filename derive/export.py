"""SymPy -> CasADi SX: the generated functions, their names, inputs and outputs.

Parameters are substituted as numeric constants while converting (CasADi folds
them), every output is densified, and each function is built with ``cse``.
The names and shapes below are a contract with the controller templates, the
validation harness and other tools.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import sympy as sp

from . import allocation, feedforward, tsa
from . import symbols as S
from .model import SymbolicModel, build
from .params import Params


class SympyToCasadi:
    """Memoizing converter of SymPy expression trees into CasADi SX."""

    def __init__(self, bindings: dict[sp.Symbol, object]) -> None:
        self.bindings = dict(bindings)
        self.memo: dict[sp.Expr, ca.SX] = {}

    def __call__(self, expr: sp.Expr) -> ca.SX:
        expr = sp.sympify(expr)
        hit = self.memo.get(expr)
        if hit is None:
            hit = self.memo[expr] = self._convert(expr)
        return hit

    def matrix(self, mat: sp.Matrix) -> ca.SX:
        rows, cols = mat.shape
        out = ca.SX(rows, cols)
        for i in range(rows):
            for j in range(cols):
                out[i, j] = self(mat[i, j])
        return ca.densify(out)

    def _convert(self, e: sp.Expr) -> ca.SX:
        if e.is_Symbol:
            if e not in self.bindings:
                raise KeyError(f"unbound symbol {e} in the model")
            return ca.SX(self.bindings[e])
        if e.is_Number or e.is_NumberSymbol:
            return ca.SX(float(e))
        if e.is_Add:
            terms = [self(a) for a in e.args]
            acc = terms[0]
            for t in terms[1:]:
                acc = acc + t
            return acc
        if e.is_Mul:
            factors = [self(a) for a in e.args]
            acc = factors[0]
            for f in factors[1:]:
                acc = acc * f
            return acc
        if e.is_Pow:
            base, ex = e.args
            b = self(base)
            if ex == sp.Rational(1, 2):
                return ca.sqrt(b)
            if ex == -sp.Rational(1, 2):
                return 1 / ca.sqrt(b)
            if ex.is_Integer:
                n = int(ex)
                p = _int_power(b, abs(n))
                return 1 / p if n < 0 else p
            if ex.is_Rational and ex.q == 2:
                return ca.sqrt(_int_power(b, abs(int(ex.p)))) if ex > 0 else 1 / ca.sqrt(_int_power(b, abs(int(ex.p))))
            return b ** self(ex)
        unary = {sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.Abs: ca.fabs, sp.sign: ca.sign,
                 sp.exp: ca.exp, sp.log: ca.log, sp.atan: ca.atan, sp.asin: ca.asin, sp.acos: ca.acos}
        if e.func in unary:
            return unary[e.func](self(e.args[0]))
        if isinstance(e, (sp.Max, sp.Min)):
            op = ca.fmax if isinstance(e, sp.Max) else ca.fmin
            args = [self(a) for a in e.args]
            acc = args[0]
            for a in args[1:]:
                acc = op(acc, a)
            return acc
        raise NotImplementedError(f"no CasADi translation for {e.func}")


def _int_power(b: ca.SX, n: int) -> ca.SX:
    if n == 0:
        return ca.SX(1.0)
    if n == 1:
        return b
    half = _int_power(b, n // 2)
    sq = half * half
    return sq * b if n % 2 else sq


@dataclass(frozen=True)
class FunctionSpec:
    """One generated function: name, what it computes (with the paper's equation), and the CasADi function."""

    name: str
    doc: str
    function: ca.Function


def _function(name: str, inputs: list[tuple[str, ca.SX]], outputs: list[tuple[str, ca.SX]], doc: str) -> FunctionSpec:
    fn = ca.Function(name, [x for _, x in inputs], [ca.densify(y) for _, y in outputs],
                     [n for n, _ in inputs], [n for n, _ in outputs], {"cse": True})
    for i in range(fn.n_out()):
        assert fn.sparsity_out(i).is_dense(), (name, i)
    return FunctionSpec(name, doc, fn)


# Numerical guard for the 2x2 determinants of the allocation (units m^2): below
# this magnitude the column is reported singular and its tensions are zeroed.
DET_EPS = 1e-12


def guarded_reciprocal(det: ca.SX) -> ca.SX:
    return ca.if_else(ca.fabs(det) > DET_EPS, 1 / det, 0)


def build_functions(p: Params, model: SymbolicModel | None = None) -> list[FunctionSpec]:
    """All generated functions for one parameter file, in a fixed order."""
    model = model or build()
    theta = ca.SX.sym("theta", 2)
    theta_dot = ca.SX.sym("theta_dot", 2)
    u = ca.SX.sym("u", 2)
    tau = ca.SX.sym("tau", 2)
    force = ca.SX.sym("force", 3)
    theta_s = ca.SX.sym("theta_s")

    bind = {k: v for k, v in S.values(p).items()}
    bind.update({S.theta[i]: theta[i] for i in range(2)})
    bind.update({S.theta_dot[i]: theta_dot[i] for i in range(2)})
    bind.update({S.u[i]: u[i] for i in range(2)})
    bind.update({S.theta_s: theta_s})
    conv = SympyToCasadi(bind)

    # Substitute the numbers in SymPy first: its Add merges the numeric coefficients of
    # equal monomials (I_33 c s - I_22 c s -> (I_33 - I_22) c s), which CasADi would not.
    numbers = {k: sp.Float(v) for k, v in S.values(p).items()}

    def numeric(mat: sp.Matrix) -> ca.SX:
        return conv.matrix(mat.xreplace(numbers))

    lam = numeric(model.string_lengths)
    J = numeric(model.jacobian)
    D = numeric(model.mass)
    C = numeric(model.coriolis)
    G = numeric(model.gravity)
    tau_id = numeric(model.inverse_dynamics)

    def force_matrix(tau_in: ca.SX) -> tuple[ca.SX, ca.SX]:
        cols = allocation.force_columns(J, tau_in, p.string.f_min)
        F = allocation.force_matrix_entries(J, tau_in, p.string.f_min, guarded_reciprocal, cols)
        return (ca.vertcat(*[ca.horzcat(*row) for row in F]), ca.vertcat(*[det for _, det in cols]))

    F_tau, det_tau = force_matrix(tau)
    F_id, det_id = force_matrix(tau_id)

    # Forward dynamics of the joint under string tensions: D theta_ddot = -J f - C theta_dot - G.
    rhs = -J @ force - C @ theta_dot - G
    det_D = D[0, 0] * D[1, 1] - D[0, 1] * D[1, 0]
    theta_ddot = ca.vertcat(D[1, 1] * rhs[0] - D[0, 1] * rhs[1], -D[1, 0] * rhs[0] + D[0, 0] * rhs[1]) / det_D

    l_s = conv(model.string_length)
    h = conv(model.transmission)

    # Plant, fused: tensions of eq. 7 with the saturation in both places (errata k),
    # f_n = intact_n K_L max(0, lambda_n - l_s(theta_s,n)), and the joint's response to them.
    theta_s3 = ca.SX.sym("theta_s", 3)
    intact = ca.SX.sym("intact", 3)
    ls3 = ca.vertcat(*[ca.substitute(l_s, theta_s, theta_s3[n]) for n in range(3)])
    h3 = ca.vertcat(*[ca.substitute(h, theta_s, theta_s3[n]) for n in range(3)])
    tension = intact * p.string.stiffness * ca.fmax(0, lam - ls3)
    theta_ddot_plant = ca.substitute(theta_ddot, force, tension)

    # Everything one controller step needs, in one CSE'd function: C2, C3 and the model
    # tensions K_L (lambda - l_s) of the load-cell and broken-string checks.
    motor_angle = ca.SX.sym("motor_angle", 3)
    ls_meas = ca.vertcat(*[ca.substitute(l_s, theta_s, motor_angle[n]) for n in range(3)])
    model_tension = p.string.stiffness * (lam - ls_meas)

    # Beyond the paper (derive/feedforward.py): the model along the setpoint, with sin/cos as
    # polynomials; one function per column of F, so that a step evaluates only the selected one.
    q, qd, qdd = ca.SX.sym("q", 2), ca.SX.sym("qd", 2), ca.SX.sym("qdd", 2)
    trig, sin_sym, cos_sym = feedforward.trig_symbols()
    reach = feedforward.trig_range(p)
    sp_bind = {**S.values(p), **{S.theta_dot[i]: qd[i] for i in range(2)}, **{S.u[i]: qdd[i] for i in range(2)}}
    for i in range(2):
        sp_bind[sin_sym[i]], sp_bind[cos_sym[i]] = feedforward.taylor_sin_cos(q[i], feedforward.taylor_degree(reach))
    sp_conv = SympyToCasadi(sp_bind)

    def at_setpoint(mat: sp.Matrix) -> ca.SX:
        return sp_conv.matrix(mat.xreplace(numbers).xreplace(trig))

    J_sp, lam_sp = at_setpoint(model.jacobian), at_setpoint(model.string_lengths)
    cols_sp = allocation.force_columns(J_sp, at_setpoint(model.inverse_dynamics), p.string.f_min)
    F_sp = allocation.force_matrix_entries(J_sp, None, p.string.f_min, guarded_reciprocal, cols_sp)
    h_at_length = tsa.transmission_at_length(S.l_s).xreplace(numbers)
    targets = []
    for col in range(3):
        tensions = [F_sp[n][col] for n in range(3)]
        length, h_l = feedforward.string_targets(p, lam_sp, tensions, lambda l: SympyToCasadi({S.l_s: l})(h_at_length))
        targets.append((length, h_l, ca.vertcat(*tensions)))

    # Section V-A performance curves (eq. 13-18), tau_max = stall torque, thetadot_max = max velocity.
    from . import comparison
    p_c = ca.SX.sym("p")
    d_m, lead, mu = ca.SX.sym("d_m"), ca.SX.sym("lead"), ca.SX.sym("mu")
    perf = SympyToCasadi({**bind, tsa.tau_max: p.motor.stall_torque, tsa.omega_max: p.motor.max_velocity,
                          S.contraction: p_c, comparison.d_m: d_m, comparison.lead: lead, comparison.mu: mu})
    tsa_perf = [perf(tsa.max_force()), perf(tsa.max_stroke_velocity())]
    screw = [perf(comparison.leadscrew_max_force()), perf(comparison.leadscrew_max_velocity())]
    direct = [perf(comparison.direct_drive_max_force()), perf(comparison.direct_drive_max_velocity())]

    return [
        _function("triad_lambda", [("theta", theta)], [("lambda", lam)],
                  "Lambda(theta): string lengths top, left, right in m (eq. 3-4)."),
        _function("triad_jacobian", [("theta", theta)], [("J", J)],
                  "J_Lambda(theta): 2x3, (i, n) = d lambda_n / d theta_i, column-major, m/rad (eq. 6)."),
        _function("triad_mass", [("theta", theta)], [("D", D)],
                  "D(theta): 2x2 joint mass matrix, kg m^2 (eq. 5)."),
        _function("triad_coriolis", [("theta", theta), ("theta_dot", theta_dot)], [("C", C)],
                  "C(theta, theta_dot): 2x2 Coriolis matrix from Christoffel symbols, kg m^2/s (eq. 5)."),
        _function("triad_gravity", [("theta", theta)], [("G", G)],
                  "G(theta): gravity torque, N m (eq. 5)."),
        _function("triad_inverse_dynamics", [("theta", theta), ("theta_dot", theta_dot), ("u", u)], [("tau", tau_id)],
                  "C2: tau = D u + C theta_dot + G, N m (eq. 5)."),
        _function("triad_force_matrix", [("theta", theta), ("tau", tau)], [("F", F_tau), ("det", det_tau)],
                  "C3: force matrix F(tau, theta), 3x3 column-major, N; det of each column's 2x2 system, m^2 (eq. 6)."),
        _function("triad_controller_model", [("theta", theta), ("theta_dot", theta_dot), ("u", u)],
                  [("tau", tau_id), ("F", F_id), ("det", det_id)],
                  "C2 and C3 fused into one CSE'd function: tau (N m), F (N), det (m^2)."),
        _function("triad_cascade", [("theta", theta), ("theta_dot", theta_dot), ("u", u), ("motor_angle", motor_angle)],
                  [("tau", tau_id), ("F", F_id), ("det", det_id), ("tension_model", model_tension)],
                  "One controller step's model, fused: tau (N m), F (N), det (m^2) as triad_controller_model, and the "
                  "model tensions K_L (lambda - l_s(motor_angle)) (N) of the fault checks."),
        *[_function(f"triad_feedforward_col{col + 1}", [("q", q), ("qd", qd), ("qdd", qdd)],
                    [("length", targets[col][0]), ("h", targets[col][1]), ("force", targets[col][2])],
                    f"Beyond the paper, along the setpoint with column {col + 1} of F (string {col + 1} at f_min): "
                    "target string lengths lambda(q) - f/K_L (m), the transmission h at them (m/rad, 0 where no "
                    "twist gives the length), and the tensions f (N) of C2 + C3 at (q, qd, qdd); sin and cos of q are polynomials "
                    "that hold for |q_i| <= TSA_FF_REACH, where the caller clamps q. derive/feedforward.py.")
          for col in range(3)],
        _function("triad_forward_dynamics", [("theta", theta), ("theta_dot", theta_dot), ("force", force)],
                  [("theta_ddot", theta_ddot)],
                  "Plant: theta_ddot = D^-1 (-J_Lambda f - C theta_dot - G), rad/s^2."),
        _function("triad_plant", [("theta", theta), ("theta_dot", theta_dot), ("theta_s", theta_s3), ("intact", intact)],
                  [("theta_ddot", theta_ddot_plant), ("force", tension), ("h", h3), ("lambda", lam)],
                  "Plant, fused: tensions K_L max(0, lambda - l_s) (N, 0 where intact = 0), joint theta_ddot (rad/s^2), "
                  "transmissions h (m), lambda (m)."),
        _function("tsa_performance", [("p", p_c)], [("f_max", tsa_perf[0]), ("p_dot_max", tsa_perf[1])],
                  "TSA at contraction p (m): f_max = tau_s / h (N), p_dot_max = h omega_s (m/s) (eq. 13-14)."),
        _function("tsa_compare_leadscrew", [("d_m", d_m), ("lead", lead), ("mu", mu)],
                  [("f_max", screw[0]), ("p_dot_max", screw[1])],
                  "Leadscrew of pitch diameter d_m and lead (m), friction mu, on the same motor: f_max (N), "
                  "p_dot_max (m/s) (eq. 15-16)."),
        _function("tsa_compare_direct", [], [("f_max", direct[0]), ("p_dot_max", direct[1])],
                  "Direct drive on the same motor: f_max (N), p_dot_max (m/s) at the follower anchor (eq. 17-18)."),
        _function("tsa_string_length", [("theta_s", theta_s)], [("l_s", l_s)],
                  "l_s(theta_s) = sqrt(l_u^2 - theta_s^2 r_s^2), m (eq. 1)."),
        _function("tsa_transmission", [("theta_s", theta_s)], [("h", h)],
                  "h(theta_s) = theta_s r_s^2 / l_s(theta_s), m (eq. 7)."),
    ]
