"""``OUT/rust/``: the firmware bundle as a Rust crate (``tsa-triad-bundle``, ``#![no_std]``).

Consumes: the resolved :class:`~derive.params.Params` (constants with their units, the compile-time
switches its structs depend on, the fault names of ``derive/constants.py``) and the bundle the crate
wraps, ``OUT/c/`` beside it (written first by the bundle target: its config and model headers give the
CasADi work sizes the controller's state holds). Produces: ``Cargo.toml`` (the ``cc`` crate pinned),
``build.rs`` (compiles ``../c`` with it), ``src/lib.rs`` (``#[repr(C)]`` declarations, a safe
``Controller``, ``Faults`` as a bitflags-style type), ``src/layout.c`` (the C compiler's sizes and
offsets, for the layout test), ``tests/bundle.rs``, ``.gitignore`` and ``README.md``, every file from
templates/rust/. The context holds numbers; :func:`rust_literal` prints them as Rust literals.
"""

from __future__ import annotations

import re
from pathlib import Path

from .. import __version__
from ..codegen.c_literals import c_literal
from ..codegen.jinja_env import TemplateFile
from ..codegen.naming import Naming
from ..codegen.render import render
from ..constants import FAULTS
from ..params import Params
from .bundle import TARGET as BUNDLE
from .bundle import constants
from .target import Inputs, Target

CC_VERSION = "1.14.0"  # the cc crate, pinned exactly (Cargo.toml)
VECTORS_ENV = (
    "RUST_VECTORS"  # PU_RUST_VECTORS: the vectors file tests/bundle.rs steps through (tests/test_rust.py)
)

FILES: tuple[TemplateFile, ...] = (
    TemplateFile("rust/Cargo.toml.jinja", "Cargo.toml"),
    TemplateFile("rust/build.rs.jinja", "build.rs"),
    TemplateFile("rust/lib.rs.jinja", "src/lib.rs"),
    TemplateFile("rust/layout.c.jinja", "src/layout.c"),
    TemplateFile("rust/tests/bundle.rs.jinja", "tests/bundle.rs"),
    TemplateFile("rust/gitignore.jinja", ".gitignore"),
    TemplateFile("rust/README.md.jinja", "README.md"),
)
RUST_REAL = {"double": ("f64", "u64"), "float": ("f32", "u32")}
# The C structs the crate mirrors: C name -> the Rust type.
RUST_STRUCT = {"setpoint": "Setpoint", "measurement": "Measurement", "output": "Output"}
PUBLIC_FIELDS = {
    "setpoint": ("q", "qd", "qdd"),
    "measurement": ("theta", "theta_dot", "force", "motor_angle"),
    "output": (
        "motor_command",
        "torque",
        "force_setpoint",
        "faults",
        "tracking",
        "contact",
        "external_torque",
    ),
}


def _define(header: str, name: str) -> str:
    """The integer value of ``#define name N`` in a header; ValueError when it has none."""
    found = re.search(rf"^#define {name} (\d+)$", header, re.M)
    if found is None:
        raise ValueError(f"no #define {name} N")
    return found.group(1)


def rust_literal(value: float, precision: str) -> str:
    """A Rust literal of the bundle's real type: the same decimal digits as the C literal of
    ``derive.codegen.c_literals`` (so that both round to the same number), with the type's suffix."""
    return c_literal(value, precision).removesuffix("f") + ("_f64" if precision == "double" else "_f32")


def controller_fields(p: Params) -> list[tuple[str, str]]:
    """``struct PREFIX_controller``'s fields in order, as (name, Rust type), for the bundle's default
    switches (templates/c/tsa_controller.h.jinja is the layout's one source; tests/bundle.rs checks)."""
    r, j, s = "Real", "N_JOINTS", "N_STRINGS"
    arr = lambda t, n: f"[{t}; {n}]"  # noqa: E731
    c = p.control
    fields = [
        ("integral", arr(r, j)),
        ("prev_error", arr(r, j)),
        ("faults", "u32"),
        ("slack_count", arr("u16", s)),
        ("stuck_count", arr("u16", s)),
        ("stuck_force", arr(r, s)),
        ("stuck_model", arr(r, s)),
        ("prev_motor_angle", arr(r, s)),
        ("tracking", arr("u8", j)),
        ("started", "u8"),
        ("have_prev", "u8"),
        ("tensioned", arr("u8", s)),
        ("pretensioned", "u8"),
        ("f_min", r),
        ("f_min_target", r),
        ("f_min_from", r),
        ("f_min_steps", "u32"),
        ("torque_offset", arr(r, j)),
        ("c1_steps", "u32"),
    ]
    if c.adapt:
        fields += [
            ("adapt_pi", arr(r, 9)),
            ("adapt_pi_raw", arr(r, 9)),
            ("adapt_P", arr(r, 81)),
            ("adapt_Yf", arr(r, 18)),
            ("adapt_yf", arr(r, 2)),
            ("adapt_prev_rate", arr(r, 2)),
            ("adapt_dpi", arr(r, 9)),
            ("adapt_primed", "u8"),
            ("adapt_count", "u8"),
        ]
    if c.feedforward:
        fields += [("ff_length", arr(r, s))]
        if c.output != "velocity":
            fields += [("ff_rate", arr(r, s)), ("ff_motor_angle", arr(r, s)), ("ff_force", arr(r, s))]
        fields += [("ff_primed", "u8")]
    if c.observer:
        fields += [
            ("obs_p0", arr(r, j)),
            ("obs_integral", arr(r, j)),
            ("obs_rhs", arr(r, j)),
            ("obs_r", arr(r, j)),
        ]
        if c.reject:
            fields += [("obs_reject", arr(r, j))]
        fields += [("contact_hold", arr(r, j)), ("comply_fade", r), ("obs_primed", "u8"), ("contact", "u8")]
    return fields + [("iw", arr("c_int", "SZ_IW")), ("w", arr(r, "SZ_W"))]


def work_sizes(bundle: Path, naming: Naming) -> tuple[int, int]:
    """``PU_SZ_IW`` and ``PU_SZ_W`` of the bundle in ``bundle``: the largest work of the functions its
    config header takes the maximum over (their sizes from the model header), at least 1."""
    config = (bundle / naming.file("tsa_config.h")).read_text()
    model = (bundle / naming.file("triad_model.h")).read_text()
    sizes = []
    for kind in ("IW", "W"):
        expr = re.search(rf"^#define {naming.upper}_SZ_{kind}_ (.*)$", config, re.M)
        if expr is None:
            raise ValueError(f"{bundle}: no {naming.upper}_SZ_{kind}_ in {naming.file('tsa_config.h')}")
        names = re.findall(rf"\b(\w+)_SZ_{kind}\b", expr.group(1))
        values = [int(_define(model, f"{n}_SZ_{kind}")) for n in names]
        sizes.append(max(1, max(values, default=0)))
    return sizes[0], sizes[1]


def layout(fields: list[tuple[str, str]]) -> list[tuple[str, str | None]]:
    """(C struct, field or None for its size) of every size and offset the layout test compares."""
    rows: list[tuple[str, str | None]] = []
    for struct, names in (*PUBLIC_FIELDS.items(), ("controller", tuple(n for n, _ in fields))):
        rows += [(struct, None), *((struct, n) for n in names)]
    return rows


def context(i: Inputs, bundle: Path) -> dict:
    p, prec = i.params, i.precision
    naming = Naming(p.control.prefix)
    fields = controller_fields(p)
    sz_iw, sz_w = work_sizes(bundle, naming)
    real, bits = RUST_REAL[prec]
    return {
        **naming.template_names(),
        "crate": f"{naming.prefix.replace('_', '-')}-triad-bundle",
        "lib_name": f"{naming.prefix}_triad_bundle",
        "version": __version__,
        "cc_version": CC_VERSION,
        "params_name": p.name,
        "params_sha256": p.sha256,
        "precision": prec,
        "real": real,
        "bits": bits,
        "c_dir": f"../{BUNDLE.subfolder}",
        "sources": [naming.file(f) for f in ("triad_model.c", "tsa_controller.c")],
        "headers": [
            naming.file(f) for f in ("tsa_types.h", "triad_model.h", "tsa_config.h", "tsa_controller.h")
        ],
        "controller_header": naming.file("tsa_controller.h"),
        "config_header": naming.file("tsa_config.h"),
        "constants": [
            {
                "name": c["name"].removeprefix("TSA_"),
                "macro": naming.macro(c["name"]),
                "literal": rust_literal(c["value"], prec),
                "unit": c["unit"],
                "doc": c["doc"],
                "overridable": c["overridable"],
            }
            for c in constants(p)
        ],
        "faults": [
            {"const": name.upper(), "name": name, "bit": k, "doc": doc}
            for k, (name, doc) in enumerate(FAULTS)
        ],
        "rate": f"{p.control.rate:g}",
        "rate_hz": max(1, int(p.control.rate + 0.5)),
        "dt": f"{p.control.dt:g}",
        "output_mode": p.control.output,
        "command_unit": "rad/s" if p.control.output == "velocity" else "A",
        "feedforward": p.control.feedforward,
        "adapt": p.control.adapt,
        "observer": p.control.observer,
        "controller_fields": fields,
        "sz_iw": sz_iw,
        "sz_w": sz_w,
        "layout": layout(fields),
        "rust_struct": {**RUST_STRUCT, "controller": f"ffi::{naming.prefix}_controller"},
        "vectors_env": f"{naming.upper}_{VECTORS_ENV}",
    }


def write_crate(i: Inputs, folder: Path) -> list[str]:
    """Write the crate into ``folder``; the bundle it wraps is its sibling ``../c`` (already written)."""
    bundle = folder.parent / BUNDLE.subfolder
    if not (bundle / Naming(i.params.control.prefix).file("tsa_config.h")).is_file():
        raise ValueError(
            f"{folder}: the rust target wraps the bundle beside it, {bundle}, which is not there (generate "
            "the bundle target first)"
        )
    return render(FILES, context(i, bundle), folder, i.params, i.precision)


TARGET = Target(
    "rust",
    "rust",
    "the bundle as a #![no_std] Rust crate: FFI declarations, a safe Controller, build.rs compiling ../c "
    "with the cc crate",
    write_crate,
    build_products=("target", "Cargo.lock"),
)
