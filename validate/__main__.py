"""Command line: ``python -m validate run|identify|faults|feedforward|figures|chain|montecarlo|sweep|zoo``.

Runs the paper's experiments in closed loop against the generated controller and writes metrics.json,
figures and index.html into the output folder; every command ends with a summary on stdout. Bad input
gets one line on stderr naming the option or key, the value and what was expected, and exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from derive.__main__ import HelpFormatter
from derive.cli_errors import one_line_errors, refuse
from derive.params import ParamsError, load
from derive.resources import data_path
from derive.staging import OutputError, check_output
from derive.synthesis.resolve import SynthesisError

from . import studies
from .commands import AUTO, run_all, run_design, run_faults, run_feedforward
from .experiments.scenarios import SCENARIOS
from .loop.plant import ENGINES

__all__ = ["main", "run_all"]
DESCRIPTION = "the validation harness: the generated C in closed loop with a plant of the paper's tables"
SCENARIO_CHOICES = (
    f"all, fmin_sweep, one of {', '.join(SCENARIOS)}, or KEY{AUTO} (that scenario's auto-gains row alone)"
)


def _parser(prog: str) -> argparse.ArgumentParser:
    fmt = HelpFormatter
    parser = argparse.ArgumentParser(prog=prog, description=DESCRIPTION, formatter_class=fmt)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, help: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, description=help, formatter_class=fmt)

    def out(x: argparse.ArgumentParser, what: str = "metrics.json, the figures and index.html") -> None:
        x.add_argument("--out", default="report", help=f"the output folder: {what}")

    def cluster(x: argparse.ArgumentParser) -> None:
        x.add_argument(
            "--scheduler",
            default=None,
            help="tcp://host:port of a running Dask scheduler (default: a LocalCluster on this machine)",
        )
        x.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")

    r = command("run", "run scenarios against the generated C and write the report")
    r.add_argument(
        "--params",
        default=None,
        help="a parameter file that replaces params/paper.toml for the "
        "scenarios that use it (default: each scenario's own file)",
    )
    r.add_argument("--scenario", default="all", help=SCENARIO_CHOICES)
    out(r)
    r.add_argument(
        "--plant",
        choices=ENGINES,
        default="compiled",
        help="the plant's multibody engine: the generated model (compiled) or MuJoCo (its MJCF export)",
    )
    r.add_argument(
        "--log", default=None, help="write each run's sensor log as DIR/KEY.csv (validate identify's input)"
    )
    i = command("identify", "identify the strings (K_L, r_s) and the follower from a CSV sensor log")
    i.add_argument("--log", required=True, help="the CSV log (columns: docs/identification.md)")
    i.add_argument("--params", required=True, help="BASE: the parameter file for what is not identified")
    i.add_argument(
        "--mass", type=float, default=None, help="the weighed follower mass, kg (default: identified)"
    )
    i.add_argument(
        "--out", required=True, help="OUT.toml, the identified parameter file (OUT.json beside it)"
    )
    out(command("faults", "inject faults into the both-axes run and report the controller's response"))
    out(
        command("feedforward", "the paper's cascade against the feedforward cascade, with noise and mismatch")
    )
    d = command("figures", "the design figures of Section V (Fig. 3, 5, 21, 23, 24) for a parameter file")
    d.add_argument("--params", default=None, help="the parameter file (default: params/paper.toml)")
    out(d)
    c = command("chain", "the multi-segment arm: segment bundles + primary controller + chain plant")
    c.add_argument("--params", default="params/arm3.toml", help="a chain parameter file ([chain])")
    out(c)
    c.add_argument(
        "--plant",
        choices=ENGINES,
        default="compiled",
        help="the arm's multibody engine: the generated chain model (compiled) or MuJoCo (its MJCF export)",
    )
    mc = command(
        "montecarlo", "sampled plants (strings, payload, friction, drive, noise) per configuration, on Dask"
    )
    mc.add_argument("--params", default="params/paper.toml", help="the parameter file of the nominal joint")
    mc.add_argument(
        "--scenario", default="both", choices=list(SCENARIOS), help="the scenario each sample runs"
    )
    mc.add_argument("--samples", type=int, default=200, help="plants per configuration")
    mc.add_argument("--seed", type=int, default=1, help="the sampler's seed")
    cluster(mc)
    mc.add_argument("--replay", type=int, default=None, help="rerun sample I alone and write its figure")
    out(mc, "montecarlo.json, its figure and the report section")
    sw = command(
        "sweep", "a design sweep over parameter-file keys (KEY=LO:HI:N ...), auto gains per point, on Dask"
    )
    sw.add_argument("--params", default="params/paper.toml", help="the parameter file swept")
    sw.add_argument(
        "axes", nargs="+", metavar="KEY=LO:HI:N", help="a dotted key, its range and number of points"
    )
    cluster(sw)
    out(sw, "sweep.json, its figure and the report section")
    z = command(
        "zoo", "the whole toolchain on designs drawn from the design space (params/space.toml), on Dask"
    )
    z.add_argument("--space", default="params/space.toml", help="the design-space file")
    z.add_argument("--samples", type=int, default=200, help="designs to draw")
    z.add_argument("--seed", type=int, default=1, help="the sampler's seed")
    cluster(z)
    z.add_argument("--no-identify", action="store_true", help="skip the excite log's identification")
    z.add_argument(
        "--arms",
        type=int,
        default=0,
        metavar="N",
        help="instead of joints, N arms of joints from the space (derive/arm_space.py): arms.json",
    )
    z.add_argument("--segments", type=int, default=3, help="segments per arm, with --arms (2 to 5)")
    z.add_argument(
        "--modular",
        action="store_true",
        help="with --arms: each arm one joint design repeated, its segments' followers drawn apart",
    )
    out(z, "zoo.json (arms.json with --arms), the figure and the report section")
    return parser


def _scenario_keys(scenario: str) -> tuple[list[str], bool] | None:
    """(keys, with the f_min sweep) of --scenario, or None when it names nothing."""
    if scenario == "all":
        return list(SCENARIOS), True
    if scenario == "fmin_sweep":
        return [], True
    if scenario in SCENARIOS or (scenario.endswith(AUTO) and scenario[: -len(AUTO)] in SCENARIOS):
        return [scenario], False
    return None


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "zoo":
        return studies.run_zoo(args)
    if args.command == "sweep":
        return studies.run_sweep(args)
    if args.command == "montecarlo":
        return studies.run_montecarlo(args)
    if args.command == "chain":
        from derive.params.chain import load_chain

        check_output(args.out)
        load_chain(args.params)
        studies.run_chain(Path(args.params), Path(args.out), args.plant)
        return 0
    if args.command == "identify":
        from .experiments.identify import identify

        check_output(args.out, kind="file")
        r = identify(Path(args.log), Path(args.params), Path(args.out), args.mass)
        s = r["strings"]
        print(
            f"wrote {args.out} and {Path(args.out).with_suffix('.json')}: K_L = {s['stiffness_N_per_m']:.5g} "
            f"N/m, r_s = {s['radius_m']:.5g} m, regressor condition number {r['condition_number']:.3g}, "
            f"residual {r['residual_rms_Nm']:.3g} N m"
        )
        return 0
    check_output(args.out)
    if args.command == "faults":
        run_faults(Path(args.out))
        return 0
    if args.command == "feedforward":
        run_feedforward(Path(args.out))
        return 0
    if args.params:
        load(args.params)
    if args.command == "figures":
        run_design(args.params, Path(args.out))
        return 0
    chosen = _scenario_keys(args.scenario)
    if chosen is None:
        return refuse(ValueError(f"--scenario = {args.scenario!r}: expected {SCENARIO_CHOICES}"))
    run_all(
        chosen[0],
        args.params,
        Path(args.out),
        chosen[1],
        engine=args.plant,
        log_dir=Path(args.log) if args.log else None,
    )
    return 0


def main(argv: list[str] | None = None, prog: str = "python -m validate") -> int:
    from .experiments.identify import IdentifyError

    args = _parser(prog).parse_args(argv)
    for name in ("params", "space"):  # the toolchain's own files wherever it is installed
        if getattr(args, name, None) is not None:
            setattr(args, name, str(data_path(getattr(args, name))))
    return one_line_errors(lambda: _dispatch(args), ParamsError, SynthesisError, OutputError, IdentifyError)


if __name__ == "__main__":
    sys.exit(main())
