"""CasADi functions -> one C source and header pair, strict-flag clean, in the run's precision."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

import casadi as ca

from .c_literals import postprocess_c


def casadi_c(
    functions: Iterable[ca.Function],
    basename: str,
    precision: str,
    real: str = "tsa_real",
    types_header: str = "tsa_types.h",
) -> tuple[str, str]:
    """(C source, header) of ``basename.c``/``.h`` holding ``functions`` with ``casadi_real`` = ``real``."""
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
    h_code = h_code.replace(
        "#ifdef __cplusplus\nextern", f'#include "{types_header}"\n\n#ifdef __cplusplus\nextern', 1
    )
    return postprocess_c(c_code, precision, types_header), postprocess_c(h_code, precision, types_header)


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
