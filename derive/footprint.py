"""Firmware footprint of a generated bundle on a Cortex-M4F: code and data size
(linked with --gc-sections from the controller's entry points) and the worst-case
stack of ``tsa_controller_step`` from GCC's call-graph and stack-usage output.

Runs only where ``arm-none-eabi-gcc`` is installed; otherwise it says so.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

ARM_CC = "arm-none-eabi-gcc"
ARM_FLAGS = ["-std=c99", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-O2",
             "-ffunction-sections", "-fdata-sections"]
ENTRY = ["-Wl,--gc-sections", "-Wl,--entry=tsa_controller_step", "-Wl,-u,tsa_controller_init",
         "-Wl,-u,tsa_controller_size"]
SOURCES = ("triad_model.c", "tsa_controller.c")


@dataclass
class Footprint:
    available: bool
    compiler: str = ""
    text: int = 0               # bytes, bundle code alone
    data: int = 0
    bss: int = 0
    text_with_libm: int = 0     # bytes, linked with newlib-nano's libm and libgcc
    data_with_libm: int = 0
    bss_with_libm: int = 0
    state_bytes: int = 0        # sizeof(tsa_controller) on the target
    stack: int = 0              # bytes, worst path from tsa_controller_step within the bundle
    stack_path: list[str] = field(default_factory=list)
    external_calls: list[str] = field(default_factory=list)
    heap_symbols: list[str] = field(default_factory=list)
    reason: str = ""


def _size(elf: Path) -> tuple[int, int, int]:
    out = subprocess.run(["arm-none-eabi-size", str(elf)], capture_output=True, text=True, check=True).stdout
    text, data, bss = out.splitlines()[1].split()[:3]
    return int(text), int(data), int(bss)


_NODE = re.compile(r'node: \{ title: "([^"]+)" label: "[^"]*?\\n[^"]*?\\n(\d+) bytes \((\w+)\)')
_EXT_NODE = re.compile(r'node: \{ title: "([^"]+)" label: "[^"]*" shape : ellipse')
_EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')


def worst_stack(ci_texts: list[str], root: str = "tsa_controller_step") -> tuple[int, list[str], list[str]]:
    """Longest stack path from ``root`` through the call graph (no recursion in the bundle)."""
    frames: dict[str, int] = {}
    external: set[str] = set()
    edges: dict[str, set[str]] = {}
    for text in ci_texts:
        for name, size, _kind in _NODE.findall(text):
            frames[name] = int(size)
        external.update(_EXT_NODE.findall(text))
        for a, b in _EDGE.findall(text):
            edges.setdefault(a, set()).add(b)
    memo: dict[str, tuple[int, list[str]]] = {}
    reached_external: set[str] = set()

    def walk(fn: str, depth: int = 0) -> tuple[int, list[str]]:
        if fn in memo:
            return memo[fn]
        if depth > 64:
            raise RuntimeError("recursion in the call graph")
        best = (0, [])
        for callee in sorted(edges.get(fn, ())):
            if callee in frames:
                best = max(best, walk(callee, depth + 1), key=lambda t: t[0])
            else:
                reached_external.add(callee)
        result = (frames.get(fn, 0) + best[0], [fn] + best[1])
        memo[fn] = result
        return result

    total, path = walk(root)
    ext = sorted(e for e in reached_external if not e.startswith("__builtin"))
    return total, path, ext


def measure(c_dir: Path) -> Footprint:
    if shutil.which(ARM_CC) is None:
        return Footprint(False, reason=f"{ARM_CC} not found (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)")
    version = subprocess.run([ARM_CC, "-dumpversion"], capture_output=True, text=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        objs = []
        for src in SOURCES:
            obj = tmp / (Path(src).stem + ".o")
            subprocess.run([ARM_CC, *ARM_FLAGS, "-fstack-usage", "-fcallgraph-info=su", "-dumpdir", str(tmp) + "/",
                            "-I", str(c_dir), "-c", str(c_dir / src), "-o", str(obj)],
                           check=True, capture_output=True, text=True)
            objs.append(str(obj))
        alone = tmp / "alone.elf"
        subprocess.run([ARM_CC, *ARM_FLAGS, "-nostdlib", *ENTRY, "-Wl,--unresolved-symbols=ignore-all", *objs,
                        "-o", str(alone)], check=True, capture_output=True, text=True)
        full = tmp / "libm.elf"
        subprocess.run([ARM_CC, *ARM_FLAGS, "-nostartfiles", "--specs=nano.specs", *ENTRY, *objs, "-lm",
                        "-o", str(full)], check=True, capture_output=True, text=True)
        nm = subprocess.run(["arm-none-eabi-nm", str(full)], capture_output=True, text=True, check=True).stdout
        heap = sorted({ln.split()[-1] for ln in nm.splitlines()
                       if re.search(r"\b(_?malloc|_?free|_sbrk\w*|calloc|realloc)\b", ln.split()[-1])})
        cis = [p.read_text() for p in sorted(tmp.glob("*.ci"))]
        stack, path, ext = worst_stack(cis)
        probe = tmp / "probe.c"
        probe.write_text('#include "tsa_controller.h"\ntsa_controller tsa_footprint_probe;\n')
        subprocess.run([ARM_CC, *ARM_FLAGS, "-fno-common", "-I", str(c_dir), "-c", str(probe), "-o", str(tmp / "probe.o")],
                       check=True, capture_output=True, text=True)
        sym = subprocess.run(["arm-none-eabi-nm", "-S", str(tmp / "probe.o")], capture_output=True, text=True,
                             check=True).stdout.split()
        state = int(sym[1], 16)
        fp = Footprint(True, version, *_size(alone), *_size(full), state, stack, path, ext, heap)
    return fp
