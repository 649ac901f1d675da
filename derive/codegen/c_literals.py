"""C literals of ``tsa_real`` type and the precision rewrite of CasADi's C."""

from __future__ import annotations

import math
import re

_UNUSED_SIG = re.compile(
    r"(static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
    r"casadi_real\* w, int mem\) \{\n)"
)
_RELEASE_SIG = re.compile(r"(void \w+_release\(int mem\) \{\n)")
_MATH_CALL = re.compile(
    r"\b(sin|cos|tan|asin|acos|atan|atan2|sqrt|fabs|exp|log|pow|fmin|fmax|floor|ceil|fmod|sinh|cosh|tanh)\("
)
# CasADi's casadi_fmax and casadi_fmin call libm's fmax and fmin in C99: calls gcc does not inline, and ones
# Frama-C's EVA has no contract for. Their own pre-C99 bodies, a comparison, are one maxsd (minsd) and an
# interval analysis reduces through them; the same value for every argument but a NaN y (x first: fmax(x, 0)
# of a NaN x is 0 either way).
_FMAX_C99 = re.compile(
    r"(casadi_real casadi_fm(?:ax|in)\(casadi_real x, casadi_real y\) \{\n)/\* Pre-c99 compatibility \*/\n"
    r"#if __STDC_VERSION__ < 199901L\n  return (x[<>]y \? x : y);\n"
    r"#else\n  return fm(?:ax|in)\(x, y\);\n#endif\n"
)
_LITERAL = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")


def c_literal(value: float, precision: str) -> str:
    """A C literal of ``tsa_real`` type: 17 significant digits for double, 9 and an f suffix for float."""
    if not math.isfinite(value):
        raise ValueError(f"non-finite constant {value}")
    text = f"{value:.17g}" if precision == "double" else f"{value:.9g}"
    if not any(ch in text for ch in ".e"):
        text += ".0"  # "3" -> "3.0": every literal is floating-point
    return text if precision == "double" else text + "f"


def _float_literal(match: re.Match) -> str:
    return f"{float(match.group(1)):.9e}f"


def postprocess_c(code: str, precision: str, types_header: str = "tsa_types.h") -> str:
    """Make CasADi's C strict-flag clean and, for float, single precision throughout."""
    code = _UNUSED_SIG.sub(r"\1  (void)arg; (void)res; (void)iw; (void)w; (void)mem;\n", code)
    code = _RELEASE_SIG.sub(r"\1  (void)mem;\n", code)
    code = _FMAX_C99.sub(r"\1  return \2;\n", code)
    code = code.replace("#include <math.h>\n", f'#include <math.h>\n#include "{types_header}"\n', 1)
    if precision == "float":
        out = []
        for line in code.split("\n"):
            if line.lstrip().startswith(("/*", "*", "#")):
                out.append(line)
                continue
            line = _MATH_CALL.sub(lambda m: m.group(1) + "f(", line)
            out.append(_LITERAL.sub(_float_literal, line))
        code = "\n".join(out)
    return code
