"""Memoizing conversion of SymPy expression trees into CasADi SX."""

from __future__ import annotations

import casadi as ca
import sympy as sp


class SympyToCasadi:
    """Memoizing converter of SymPy expression trees into CasADi SX."""

    def __init__(
        self,
        bindings: dict[sp.Symbol, object],
        sqrt_floor: float | None = None,
        replace: dict[sp.Expr, ca.SX] | None = None,
    ) -> None:
        """``sqrt_floor``: every square root's radicand clamped below at it (casadi fmax), for an expression
        whose radicand a corrupt input can take below its physical range (make prove: no sqrt of a negative,
        no division by a zero root); the same value wherever the radicand is at or above the floor.
        ``replace``: subexpressions converted to given SX instead (the joint angles' sin and cos as
        polynomials, derive/model/trig.py)."""
        self.bindings = dict(bindings)
        self.sqrt_floor = sqrt_floor
        self.memo: dict[sp.Expr, ca.SX] = dict(replace or {})

    def _sqrt(self, b: ca.SX) -> ca.SX:
        return ca.sqrt(b if self.sqrt_floor is None else ca.fmax(b, self.sqrt_floor))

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
                return self._sqrt(b)
            if ex == -sp.Rational(1, 2):
                return 1 / self._sqrt(b)
            if ex.is_Integer:
                n = int(ex)
                p = _int_power(b, abs(n))
                return 1 / p if n < 0 else p
            if ex.is_Rational and ex.q == 2:
                root = self._sqrt(_int_power(b, abs(int(ex.p))))
                return root if ex > 0 else 1 / root
            return b ** self(ex)
        unary = {
            sp.sin: ca.sin,
            sp.cos: ca.cos,
            sp.tan: ca.tan,
            sp.Abs: ca.fabs,
            sp.sign: ca.sign,
            sp.exp: ca.exp,
            sp.log: ca.log,
            sp.atan: ca.atan,
            sp.asin: ca.asin,
            sp.acos: ca.acos,
        }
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
