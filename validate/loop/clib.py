"""Build a generated C bundle into a shared library and call it through ctypes.

The harness and the tests use the very C sources that go into firmware; this
module only compiles them (cached by content hash under build/) and wraps the
CasADi calling convention ``f(const real **arg, real **res, int *iw, real *w, int mem)``.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from derive.codegen.objects import BUILD as BUILD
from derive.codegen.objects import cached as _cached
from derive.codegen.objects import compile_object as compile_object
from derive.codegen.objects import digest as _digest
from derive.codegen.objects import included_headers as included_headers


def build_shared(
    c_dir: Path,
    extra_sources: list[Path] = (),
    flags: list[str] = (),
    name: str = "bundle",
    sources: list[Path] | None = None,
    flags_for: dict[str, list[str]] | None = None,
    include_dirs: list[Path] = (),
    link: list[str] = (),
) -> Path:
    """Compile every .c in c_dir (or the given sources) plus extra_sources, with c_dir on the
    include path, into one shared library. Objects and the library are cached by content and
    flags; flags_for adds flags to the named sources only (e.g. gain overrides)."""
    c_dir = Path(c_dir)
    sources = (sorted(c_dir.glob("*.c")) if sources is None else [Path(s) for s in sources]) + [
        Path(s) for s in extra_sources
    ]
    dirs = [c_dir, *map(Path, include_dirs)]
    objs = [compile_object(src, dirs, [*flags, *(flags_for or {}).get(src.name, [])]) for src in sources]
    tag = _digest(objs, name + " ".join(link))
    return _cached(
        BUILD / f"lib{name}-{tag}.so", ["gcc", "-shared", "-Wl,-Bsymbolic", *map(str, objs), *link, "-lm"]
    )


class CasadiCFunction:
    """A generated CasADi C function called with NumPy arrays (column-major, dense)."""

    def __init__(self, lib: ctypes.CDLL, name: str, real: type = ctypes.c_double) -> None:
        self.name = name
        self.real = real
        self.np_real = np.float64 if real is ctypes.c_double else np.float32
        self._f = getattr(lib, name)
        self._f.restype = ctypes.c_int
        n_in = getattr(lib, name + "_n_in")
        n_out = getattr(lib, name + "_n_out")
        n_in.restype = n_out.restype = ctypes.c_int
        self.n_in, self.n_out = n_in(), n_out()
        sp_in = getattr(lib, name + "_sparsity_in")
        sp_out = getattr(lib, name + "_sparsity_out")
        sp_in.restype = sp_out.restype = ctypes.POINTER(ctypes.c_int)
        self.shape_in = [(sp_in(i)[0], sp_in(i)[1]) for i in range(self.n_in)]
        self.shape_out = [(sp_out(i)[0], sp_out(i)[1]) for i in range(self.n_out)]
        work = getattr(lib, name + "_work")
        sizes = [ctypes.c_int() for _ in range(4)]
        work(*[ctypes.byref(s) for s in sizes])
        self.sz_arg, self.sz_res, self.sz_iw, self.sz_w = (s.value for s in sizes)

    def __call__(self, *inputs) -> list[np.ndarray]:
        arrays = [
            np.asfortranarray(np.asarray(x, dtype=self.np_real).reshape(shape, order="F"))
            for x, shape in zip(inputs, self.shape_in, strict=True)
        ]
        outs = [np.zeros(shape, dtype=self.np_real, order="F") for shape in self.shape_out]
        RP = ctypes.POINTER(self.real)
        arg = (RP * max(1, self.sz_arg))(*[a.ctypes.data_as(RP) for a in arrays])
        res = (RP * max(1, self.sz_res))(*[o.ctypes.data_as(RP) for o in outs])
        iw = (ctypes.c_int * max(1, self.sz_iw))()
        w = (self.real * max(1, self.sz_w))()
        rc = self._f(arg, res, iw, w, 0)
        if rc != 0:
            raise RuntimeError(f"{self.name} returned {rc}")
        return outs


def load_model(c_dir: Path, precision: str = "double") -> dict[str, CasadiCFunction]:
    """All model functions of a generated folder, by name: the firmware's ``c/triad_model.c`` and,
    beside it, the host's ``plant/triad_host_model.c`` (the plant and the design curves)."""
    c_dir = Path(c_dir)
    host = c_dir.parent / "plant" / "triad_host_model.c"
    sources = [c_dir / "triad_model.c", *([host] if host.exists() else [])]
    lib = ctypes.CDLL(str(build_shared(c_dir, name="model", sources=sources, include_dirs=[host.parent])))
    real = ctypes.c_double if precision == "double" else ctypes.c_float
    names = [
        line.split("(")[0].split()[-1]
        for src in sources
        for line in src.with_suffix(".h").read_text().splitlines()
        if line.startswith("int ") and line.rstrip().endswith("int mem);")
    ]
    return {n: CasadiCFunction(lib, n, real) for n in names}
