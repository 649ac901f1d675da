"""Command line: ``python -m derive generate|chain|tune|errata|fmu|footprint|mjcf|urdf|check-generated``.

Bad input gets one line on stderr naming the key, the value and what was
expected, exit code 2 and nothing written.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .params import ParamsError, load
from .synthesis.resolve import SynthesisError


def _cmd_generate(args: argparse.Namespace) -> int:
    from .codegen.config import CodegenConfig
    from .generate import generate
    from .synthesis.certificate import verdict

    p = load(args.params)
    if p.control.gains == "auto":
        print(f"synthesizing gains for {args.params} (control.gains = \"auto\") ...", file=sys.stderr)
    generate(p, Path(args.out), CodegenConfig(precision=args.precision))
    cert = json.loads((Path(args.out) / "stability.json").read_text())
    print(f"generated {args.out}/c and {args.out}/python from {args.params} ({args.precision})")
    print(verdict(cert))
    if not cert["holds"]:
        print(f"warning: {args.params}: the gains do not hold the loop in the linearised model "
              f"(spectral radius {cert['spectral_radius_max']}); see {args.out}/stability.json, "
              "or set control.gains = \"auto\"", file=sys.stderr)
    return 0


def _cmd_chain(args: argparse.Namespace) -> int:
    from .params.chain import load_chain
    from .targets.chain import generate_chain

    chain = load_chain(args.params)
    print(f"generating the {chain.n}-segment arm {chain.name} (segment gains synthesized) ...", file=sys.stderr)
    info = generate_chain(chain, Path(args.out), args.precision,
                          progress=lambda what: print(f"  {what}", file=sys.stderr))
    print(f"generated {args.out}/c/chain_model.c, {args.out}/primary and {chain.n} segment bundles from {args.params} "
          f"(chain model in {info['model_generation_s']:.2f} s)")
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from .synthesis.pin import pinned_text

    text = pinned_text(load(args.params))
    out = Path(args.out)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(out)
    print(f"wrote {out}: {args.params} with the synthesized gains pinned")
    return 0


def _cmd_errata(args: argparse.Namespace) -> int:
    from .errata import write

    json_path, md_path = write(Path(args.out))
    print(f"wrote {json_path} and {md_path}")
    return 0


def _cmd_fmu(args: argparse.Namespace) -> int:
    from .synthesis.resolve import resolve
    from .targets.fmu import build_controller_fmu, build_plant_fmu

    p = resolve(load(args.params))          # control.gains = "auto": the same gains as generate's
    for path in (build_controller_fmu(p, Path(args.out)), build_plant_fmu(p, Path(args.out))):
        print(f"wrote {path} (FMI 2.0 co-simulation, linux64)")
    return 0


def _cmd_footprint(args: argparse.Namespace) -> int:
    from .targets.bundle.footprint import measure, write

    bundle = Path(args.bundle)
    if not (bundle / "tsa_controller.c").is_file():
        print(f"error: --bundle = {str(bundle)!r}: expected a generated bundle folder (with tsa_controller.c)",
              file=sys.stderr)
        return 2
    fp = measure(bundle)
    json_path, md_path = write(fp, bundle, Path(args.out))
    print(f"wrote {json_path} and {md_path}" + ("" if fp.available else f" (not measured: {fp.reason})"))
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from .params.chain import is_chain_file, load_chain
    from .targets.engines import write_chain_mjcf, write_chain_urdf, write_mjcf, write_urdf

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
        print(f"\n{args.golden}/ is stale ({len(problems)} file(s)): run `{UPDATE_COMMAND}` and commit it",
              file=sys.stderr)
        return 1
    print(f"check-generated: {args.golden}/ matches a fresh generation of {args.params}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m derive", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    g = sub.add_parser("generate", help="generate model C, Python functions and the controller bundle")
    g.add_argument("--params", default="params/paper.toml")
    g.add_argument("--out", default="generated")
    g.add_argument("--precision", choices=("double", "float"), default="double")
    g.set_defaults(func=_cmd_generate)
    ch = sub.add_parser("chain", help="a multi-segment arm: chain model C, one bundle per segment, the primary controller")
    ch.add_argument("--params", default="params/arm3.toml")
    ch.add_argument("--out", default="build/arm3")
    ch.add_argument("--precision", choices=("double", "float"), default="double")
    ch.set_defaults(func=_cmd_chain)
    t = sub.add_parser("tune", help='a copy of a parameter file with the gains of control.gains = "auto" pinned')
    t.add_argument("--params", required=True)
    t.add_argument("--out", required=True)
    t.set_defaults(func=_cmd_tune)
    e = sub.add_parser("errata", help="check the paper's printed closed forms against the derivation")
    e.add_argument("--out", default="generated")
    e.set_defaults(func=_cmd_errata)
    f = sub.add_parser("fmu", help="FMI 2.0 co-simulation FMUs of the controller and the plant (linux64)")
    f.add_argument("--params", default="params/paper.toml")
    f.add_argument("--out", default="build/fmu")
    f.set_defaults(func=_cmd_fmu)
    fp = sub.add_parser("footprint", help="measure a bundle's Cortex-M4F code, data and stack (arm-none-eabi-gcc)")
    fp.add_argument("--bundle", default="generated/c")
    fp.add_argument("--out", default="build/footprint")
    fp.set_defaults(func=_cmd_footprint)
    for fmt, what in (("mjcf", "MuJoCo MJCF (hinges, inertial, string tendons and actuators)"),
                      ("urdf", "URDF (ROS, Pinocchio): the rigid joint with the anchors as fixed frames")):
        x = sub.add_parser(fmt, help=f"{what}: DIR/<name>.{'xml' if fmt == 'mjcf' else 'urdf'}")
        x.add_argument("--params", default="params/paper.toml")
        x.add_argument("--out", default="build/export")
        x.set_defaults(func=_cmd_export)
    cg = sub.add_parser("check-generated", help="regenerate into a scratch folder and compare with the committed output")
    cg.add_argument("--params", default="params/paper_auto.toml")
    cg.add_argument("--golden", default="generated")
    cg.add_argument("--scratch", default="build/check-generated")
    cg.set_defaults(func=_cmd_check_generated)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ParamsError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except SynthesisError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
