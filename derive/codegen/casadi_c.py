"""CasADi functions -> one C source and header pair, strict-flag clean, in the run's precision."""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Collection, Iterable
from pathlib import Path

import casadi as ca

from .c_literals import postprocess_c


def casadi_c(
    functions: Iterable[ca.Function],
    basename: str,
    precision: str,
    real: str = "tsa_real",
    types_header: str = "tsa_types.h",
    every_pointer_set: Collection[str] = (),
) -> tuple[str, str]:
    """(C source, header) of ``basename.c``/``.h`` holding ``functions`` with ``casadi_real`` = ``real``.

    ``every_pointer_set``: the names of functions whose caller sets every argument and result pointer (the
    controller step's kernels); their bodies read and write without CasADi's per-entry NULL checks
    (:func:`without_null_checks`)."""
    opts: dict = {"with_header": True, "casadi_real": real, "casadi_int": "int", "verbose": False}
    cg = ca.CodeGenerator(basename + ".c", opts)
    for fn in functions:
        cg.add(fn)
    with tempfile.TemporaryDirectory(prefix="casadi-c-") as tmp:
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            cg.generate()
        finally:
            os.chdir(cwd)
        c_code = (Path(tmp) / (basename + ".c")).read_text()
        h_code = (Path(tmp) / (basename + ".h")).read_text()
    for name in every_pointer_set:
        c_code = without_null_checks(c_code, name)
    h_code = h_code.replace(
        "#ifdef __cplusplus\nextern", f'#include "{types_header}"\n\n#ifdef __cplusplus\nextern', 1
    )
    return postprocess_c(c_code, precision, types_header), postprocess_c(h_code, precision, types_header)


_NULL_CHECKED_READ = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_NULL_CHECKED_WRITE = re.compile(r"if \(res\[(\d+)\]!=0\) ")


def body_span(c_code: str, name: str) -> tuple[int, int]:
    """(start, end) in CasADi's C of the body of function ``name``: the static casadi_fN its wrapper calls."""
    wrapper = re.search(
        rf"int {re.escape(name)}\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
        r"casadi_real\* w, int mem\)\{\n  return (casadi_f\d+)\(",
        c_code,
    )
    if wrapper is None:
        raise ValueError(f"{name}: no such function in the generated C")
    start = c_code.index(f"static int {wrapper.group(1)}(")
    return start, c_code.index("\n}\n", start)


def without_null_checks(c_code: str, name: str) -> str:
    """CasADi's C of function ``name`` reading ``arg[i][j]`` and writing ``res[i][j]`` directly.

    CasADi's convention reads a NULL argument as zeros and skips a NULL result, at a compare and a branch
    for every entry (about 24 instructions of the controller step's ~1,000, 60 of the feedforward's). The
    step's kernels are called with every pointer set, so they drop it; the change is the body's alone (its
    arithmetic is the same text), and the function's comment says so. A body that calls another CasADi
    function is refused: that call could pass a NULL on."""
    start, end = body_span(c_code, name)
    body = c_code[start:end]
    if re.search(r"\bcasadi_f\d+\(", body[body.index("(") :]):
        raise ValueError(f"{name}: its body calls another CasADi function; NULL checks kept")
    body = _NULL_CHECKED_WRITE.sub("", _NULL_CHECKED_READ.sub(r"arg[\1][\2]", body))
    note = (
        f"/* {name}: every argument and result pointer must be set (no NULL checks; the step's kernel) */\n"
    )
    return c_code[:start] + note + body + c_code[end:]


def function_table(functions: Iterable[tuple[str, str, ca.Function]]) -> list[dict]:
    """Plain data describing each generated function (name, doc, shapes, work sizes) for templates."""
    rows = []
    for name, doc, f in functions:
        ins = [(f.name_in(i), f.size1_in(i), f.size2_in(i)) for i in range(f.n_in())]
        outs = [(f.name_out(i), f.size1_out(i), f.size2_out(i)) for i in range(f.n_out())]
        rows.append(
            {
                "name": name,
                "doc": doc,
                "inputs": ins,
                "outputs": outs,
                "sz_arg": int(f.sz_arg()),
                "sz_res": int(f.sz_res()),
                "sz_iw": int(f.sz_iw()),
                "sz_w": int(f.sz_w()),
            }
        )
    return rows
