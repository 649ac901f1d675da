"""Command line: ``python -m derive generate|chain|tune|errata|fmu|footprint|mjcf|urdf|check-generated``.

Bad input gets one line on stderr naming the key, the value and what was
expected, exit code 2 and nothing written.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path

from .cli_errors import one_line_errors, refuse
from .params import ParamsError, load
from .resources import data_path
from .staging import OutputError, check_output
from .synthesis.resolve import SynthesisError

GOLDEN_PARAMS = "params/paper_auto.toml"  # the file the committed generated/ is a fresh generation of


def _generate_out(args: argparse.Namespace) -> Path:
    """OUT of ``generate``: the committed generated/ for its golden file, build/NAME for any other file
    (printed-gains files never overwrite the golden output); an explicit --out is checked the same way."""
    from .resources import CHECKOUT, DATA

    params = Path(args.params).resolve()
    golden_params = (DATA / GOLDEN_PARAMS).resolve()
    if args.out is None:
        return Path("generated") if params == golden_params or not CHECKOUT else Path("build") / params.stem
    out = Path(args.out)
    if CHECKOUT and out.resolve() == (DATA / "generated").resolve() and params != golden_params:
        raise OutputError(
            f"--out = {args.out!r}: generated/ is the committed output of {GOLDEN_PARAMS} (derive "
            f"check-generated compares it); write {args.params} elsewhere, e.g. --out build/{params.stem}"
        )
    return out


def _cmd_generate(args: argparse.Namespace) -> int:
    from .codegen.config import CodegenConfig
    from .generate import generate
    from .synthesis.certificate import verdict

    out = _generate_out(args)
    check_output(out)
    p = load(args.params)
    if p.control.gains == "auto":
        print(f'synthesizing gains for {args.params} (control.gains = "auto") ...', file=sys.stderr)
    generate(p, out, CodegenConfig(precision=args.precision))
    cert = json.loads((out / "stability.json").read_text())
    print(f"generated {out}/c and {out}/python from {args.params} ({args.precision})")
    print(verdict(cert))
    limit = cert["grid"].get("reach_limit")
    if limit:
        w = cert["grid"]["theta_max_rad"]
        print(
            f"note: {args.params}: the joint rests only within +-{w:g} rad ({math.degrees(w):.2g} deg) along "
            f"an axis: at theta = ({limit['theta'][0]:g}, {limit['theta'][1]:g}) rad {limit['reason']}; "
            "the gains are certified within that range, and setpoints beyond it are not operating points",
            file=sys.stderr,
        )
    if not cert["holds"]:
        print(
            f"warning: {args.params}: the gains do not hold the loop in the linearised model "
            f"(spectral radius {cert['spectral_radius_max']}); see {out}/stability.json, "
            'or set control.gains = "auto"',
            file=sys.stderr,
        )
    return 0


def _cmd_chain(args: argparse.Namespace) -> int:
    from .params.chain import load_chain
    from .targets.chain import generate_chain

    check_output(args.out)
    chain = load_chain(args.params)
    print(
        f"generating the {chain.n}-segment arm {chain.name} (segment gains synthesized) ...", file=sys.stderr
    )
    info = generate_chain(
        chain, Path(args.out), args.precision, progress=lambda what: print(f"  {what}", file=sys.stderr)
    )
    print(
        f"generated {args.out}/c/chain_model.c, {args.out}/primary and {chain.n} segment bundles from "
        f"{args.params} (chain model in {info['model_generation_s']:.2f} s; the coupled arm's slowest mode "
        f"{info['coupled']['slowest_time_constant_s']:.3g} "
        f"s{', gains scaled down' if info['coupled']['searched'] else ''})"
    )
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from .synthesis.pin import pinned_text

    out = Path(args.out)
    check_output(out, kind="file")
    text = pinned_text(load(args.params))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(out)
    print(f"wrote {out}: {args.params} with the synthesized gains pinned")
    for line in text.splitlines():  # the certificate's verdict, robust radius, noise
        if not line.startswith("#"):
            break
        if not line.startswith(f"# {load(args.params).source}"):
            print(line[2:])
    return 0


def _cmd_errata(args: argparse.Namespace) -> int:
    from .errata import write

    check_output(args.out)
    json_path, md_path = write(Path(args.out))
    print(f"wrote {json_path} and {md_path}")
    return 0


def _cmd_fmu(args: argparse.Namespace) -> int:
    from .synthesis.resolve import resolve
    from .targets.fmu import build_controller_fmu, build_plant_fmu

    check_output(args.out)
    p = resolve(load(args.params))  # control.gains = "auto": the same gains as generate's
    for path in (build_controller_fmu(p, Path(args.out)), build_plant_fmu(p, Path(args.out))):
        print(f"wrote {path} (FMI 2.0 co-simulation, linux64)")
    return 0


def _cmd_footprint(args: argparse.Namespace) -> int:
    from .targets.bundle.footprint import measure, write

    bundle = Path(args.bundle)
    if not (bundle / "tsa_controller.c").is_file():
        return refuse(
            ValueError(
                f"--bundle = {str(bundle)!r}: expected a generated bundle folder (with tsa_controller.c)"
            )
        )
    check_output(args.out)
    fp = measure(bundle)
    json_path, md_path = write(fp, bundle, Path(args.out))
    print(f"wrote {json_path} and {md_path}" + ("" if fp.available else f" (not measured: {fp.reason})"))
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from .params.chain import is_chain_file, load_chain
    from .targets.engines import write_chain_mjcf, write_chain_urdf, write_mjcf, write_urdf

    check_output(args.out)
    if is_chain_file(args.params):
        chain = load_chain(args.params)
        path = (write_chain_mjcf if args.command == "mjcf" else write_chain_urdf)(chain, Path(args.out))
    else:
        p = load(args.params)
        path = (write_mjcf if args.command == "mjcf" else write_urdf)(p, Path(args.out))
    print(f"wrote {path}")
    return 0


def _cmd_check_generated(args: argparse.Namespace) -> int:
    from .golden import UPDATE_COMMAND, check

    problems = check(Path(args.params), Path(args.golden), Path(args.scratch))
    if problems:
        print("\n\n".join(problems), file=sys.stderr)
        print(
            f"\n{args.golden}/ is stale ({len(problems)} file(s)): run `{UPDATE_COMMAND}` and commit it",
            file=sys.stderr,
        )
        return 1
    print(f"check-generated: {args.golden}/ matches a fresh generation of {args.params}")
    return 0


def _options(parser: argparse.ArgumentParser, *names: str, **overrides: dict) -> None:
    """The options every subcommand spells the same way: ``--params``, ``--out``, ``--precision``."""
    spec: dict[str, dict] = {
        "params": dict(default=GOLDEN_PARAMS, help="the parameter file (TOML; keys: docs/parameters.md)"),
        "out": dict(
            default="build/out", help="the output folder (created; its previous outputs replaced at once)"
        ),
        "precision": dict(choices=("double", "float"), default="double", help="the C type of every real"),
    }
    for name in names:
        parser.add_argument(f"--{name}", **{**spec[name], **overrides.get(name, {})})


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's help with its default, where it has one."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if (
            action.default in (None, argparse.SUPPRESS)
            or action.required
            or action.option_strings == ["-h", "--help"]
        ):
            return action.help or ""
        return super()._get_help_string(action)


DESCRIPTION = (
    "derive the joint's model from the parameter file and generate its outputs: the model's C and Python "
    "functions, the controller bundle, FMUs, MJCF and URDF"
)


def _parser(prog: str) -> argparse.ArgumentParser:
    fmt = HelpFormatter
    epilog = (
        "`tsa-triad validate ...`: the validation harness's subcommands (`tsa-triad validate --help`)"
        if prog == "tsa-triad"
        else None
    )
    parser = argparse.ArgumentParser(prog=prog, description=DESCRIPTION, formatter_class=fmt, epilog=epilog)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, func: Callable[[argparse.Namespace], int], help: str) -> argparse.ArgumentParser:
        x = sub.add_parser(name, help=help, description=help, formatter_class=fmt)
        x.set_defaults(func=func)
        return x

    g = command(
        "generate",
        _cmd_generate,
        "the model's C and Python functions, the controller bundle and its stability certificate: OUT/c, "
        "OUT/plant, OUT/python, OUT/stability.json",
    )
    _options(
        g,
        "params",
        "out",
        "precision",
        out=dict(
            default=None,
            help=(
                f"the output folder; default generated/ for {GOLDEN_PARAMS} (the committed output), "
                "build/NAME for any other parameter file"
            ),
        ),
    )
    ch = command(
        "chain",
        _cmd_chain,
        "a multi-segment arm: chain model C, one bundle per segment, the primary controller",
    )
    _options(
        ch,
        "params",
        "out",
        "precision",
        params=dict(default="params/arm3.toml", help="the arm's file ([chain])"),
        out=dict(default="build/arm3"),
    )
    t = command(
        "tune",
        _cmd_tune,
        'a copy of a parameter file with the gains of control.gains = "auto" pinned '
        "(prints the certificate's verdict)",
    )
    _options(t, "params", "out", out=dict(required=True, default=None, help="the TOML file to write"))
    e = command(
        "errata",
        _cmd_errata,
        "check the paper's printed closed forms against the derivation: OUT/errata.json, OUT/errata.md",
    )
    _options(e, "out", out=dict(default="generated"))
    f = command(
        "fmu",
        _cmd_fmu,
        "FMI 2.0 co-simulation FMUs of the controller and the plant (linux64): OUT/triad_controller.fmu, "
        "OUT/triad_plant.fmu",
    )
    _options(f, "params", "out", out=dict(default="build/fmu"))
    fp = command(
        "footprint", _cmd_footprint, "measure a bundle's Cortex-M4F code, data and stack (arm-none-eabi-gcc)"
    )
    fp.add_argument("--bundle", default="generated/c", help="a generated bundle folder (OUT/c of generate)")
    _options(fp, "out", out=dict(default="build/footprint"))
    for fmt_name, what in (
        ("mjcf", "MuJoCo MJCF (hinges, inertial, string tendons and actuators)"),
        ("urdf", "URDF (ROS, Pinocchio): the rigid joint with the anchors as fixed frames"),
    ):
        x = command(fmt_name, _cmd_export, f"{what}: OUT/<name>.{'xml' if fmt_name == 'mjcf' else 'urdf'}")
        _options(
            x,
            "params",
            "out",
            params=dict(default=GOLDEN_PARAMS, help="a joint's or an arm's parameter file"),
            out=dict(default="build/export"),
        )
    cg = command(
        "check-generated",
        _cmd_check_generated,
        "regenerate into a scratch folder and compare with the committed output (exit 1 when stale)",
    )
    _options(cg, "params")
    cg.add_argument("--golden", default="generated", help="the committed output folder")
    cg.add_argument(
        "--scratch", default="build/check-generated", help="where the fresh generation is written"
    )
    return parser


def main(argv: list[str] | None = None, prog: str = "python -m derive") -> int:
    args = _parser(prog).parse_args(argv)
    for name in ("params",):  # the toolchain's own files wherever it is installed
        if getattr(args, name, None) is not None:
            setattr(args, name, str(data_path(getattr(args, name))))
    return one_line_errors(lambda: args.func(args), ParamsError, SynthesisError, OutputError)


if __name__ == "__main__":
    sys.exit(main())
