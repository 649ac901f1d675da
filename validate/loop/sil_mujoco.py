"""The SIL loop's MuJoCo engine (``PlantConfig.engine == "mujoco"``): the build of csrc/sil_loop.c with
SIL_ENGINE_MUJOCO, where MuJoCo integrates the joint and the generated model functions l_s (eq. 1) and
h (eq. 7) give the strings, and the MJCF model of the plant's parameter file opened in that library.
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from types import ModuleType

from derive.cache_key import cache_key

from . import clib

SIL_W = 64  # csrc/sil_loop.c: real work of l_s and h in the MuJoCo build


def mujoco_build(plant_dir: Path, py: ModuleType) -> tuple[list[str], list[Path], list[str], list[Path]]:
    """Compile flags, include folders, link arguments and extra sources of the SIL loop with MuJoCo as
    its joint: l_s and h (eq. 1, 7) come from the plant folder's model functions, under its prefix.
    py: the plant folder's generated Python loader module (sil.load_python_model), whose work sizes
    are checked against the loop's work array."""
    import mujoco

    from derive.codegen.naming import Naming

    from .binding import detect_prefix

    naming = Naming(detect_prefix(Path(plant_dir) / "c"))
    for fn in ("tsa_string_length", "tsa_transmission"):
        if py.load(fn).sz_w() > SIL_W:
            raise RuntimeError(f"{fn} needs {py.load(fn).sz_w()} work reals, csrc/sil_loop.c has {SIL_W}")
    pkg = Path(mujoco.__file__).resolve().parent
    (lib,) = sorted(pkg.glob("libmujoco.so.*"))
    # -isystem: MuJoCo's headers are not clean under the strict flags; the loop's own code still is.
    flags = [
        "-DSIL_ENGINE_MUJOCO",
        "-isystem",
        str(pkg / "include"),
        f"-DSIL_TSA_STRING_LENGTH={naming.function('tsa_string_length')}",
        f"-DSIL_TSA_TRANSMISSION={naming.function('tsa_transmission')}",
    ]
    return flags, [], [str(lib), f"-Wl,-rpath,{pkg}"], [Path(plant_dir) / "c" / naming.file("triad_model.c")]


class MujocoJoint:
    """The plant parameter file's MJCF export (derive.targets.engines), opened in the loop's library."""

    def __init__(self, lib: ctypes.CDLL, p) -> None:
        from derive.targets.engines import write_mjcf

        out = clib.BUILD / "mujoco" / cache_key(p.sha256, length=16)
        xml = out / f"{p.name}.xml"
        if not xml.exists():
            write_mjcf(p, out)
        lib.sil_mujoco_open.restype = ctypes.c_void_p
        lib.sil_mujoco_open.argtypes = [ctypes.c_char_p, ctypes.c_double, ctypes.c_char_p, ctypes.c_int]
        lib.sil_mujoco_close.argtypes = [ctypes.c_void_p]
        err = ctypes.create_string_buffer(1000)
        self.handle = lib.sil_mujoco_open(str(xml).encode(), p.string.stiffness, err, len(err))
        if not self.handle:
            raise RuntimeError(f"MuJoCo could not load {xml}: {err.value.decode()}")
        self._close = lib.sil_mujoco_close

    def __del__(self) -> None:
        if getattr(self, "handle", None):
            self._close(self.handle)
            self.handle = None
