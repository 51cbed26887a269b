"""The ``rom2fmu`` command line: the only module that knows every stage of the pipeline.

Each subcommand is a pair: ``_add_<name>(subparsers)`` declares its options and
``_run_<name>(args) -> int`` runs it; ``COMMANDS`` lists them. A first argument that is not
a subcommand name is a model to build (``rom2fmu model.vtp -o net.fmu``).
Every ``InputError`` becomes one line on stderr and exit status 2.
"""
from __future__ import annotations

import argparse
import sys
from typing import Callable

from rom2fmu.errors import InputError


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="simulate an svZeroDSolver JSON network (or a 1D deck)")
    p.add_argument("input", help="svZeroDSolver JSON network (.json)")
    p.add_argument("-o", "--output", required=True, help="result CSV (svZeroDSolver's columns)")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _run_simulate(args: argparse.Namespace) -> int:
    from rom2fmu.network.svzerod_json import load_network
    from rom2fmu.solver.simulate import simulate_network
    from rom2fmu.progress import Progress

    network = load_network(args.input)
    table = simulate_network(network, progress=Progress(enabled=False if args.quiet else None))
    table.write_csv(args.output)
    return 0


def _add_compare(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare",
        help="cap errors of a ROM result against 3D cap results (or another ROM), with plots",
        description="The paper's cap metrics (average, maximum, systolic, diastolic errors of "
        "pressure and flow, in percent) of RESULTS against the reference; writes "
        "REPORT_DIR/metrics.json, metrics.md and PNG plots.",
    )
    p.add_argument("results", help="result CSV: 'rom2fmu simulate' / svzerodsolver output, or an FMU run's output")
    p.add_argument("--reference", required=True,
                   help="CAPS.json with reference cap waveforms, or another ROM's result CSV")
    p.add_argument("--network", help="the svZeroDSolver JSON network of RESULTS (which vessel end is which cap)")
    p.add_argument("--reference-network", help="the network of a ROM given as --reference")
    p.add_argument("--mapping", help="JSON/YAML object model cap -> reference cap (default: equal names, "
                   "inlet to inlet, equal RCR values from the reference's rcr_by_cap)")
    p.add_argument("--period", type=float, help="cardiac period [s] when the model's inflow is constant")
    p.add_argument("-o", "--output", required=True, help="report directory (replaced as a whole)")
    p.add_argument("--quiet", action="store_true", help="do not print the table")


def _run_compare(args: argparse.Namespace) -> int:
    from rom2fmu.compare import compare_files
    from rom2fmu.compare.report import format_table, write_report

    comparison = compare_files(
        args.results, args.reference, network=args.network, mapping=args.mapping,
        reference_network=args.reference_network, period_s=args.period,
    )
    write_report(comparison, args.output)
    if not args.quiet:
        print(format_table(comparison))
        for note in comparison.notes:
            print(f"note: {note}")
        print(f"report written to {args.output}")
    return 0


COMMANDS: dict[str, tuple[Callable, Callable]] = {
    "simulate": (_add_simulate, _run_simulate),
    "compare": (_add_compare, _run_compare),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rom2fmu",
        description="3D vascular surface -> 0D/1D reduced-order model -> FMI co-simulation unit",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for add, run in COMMANDS.values():
        add(sub)
    for name, (_, run) in COMMANDS.items():
        sub.choices[name].set_defaults(func=run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] not in COMMANDS and not argv[0].startswith("-") and "build" in COMMANDS:
        argv.insert(0, "build")
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as err:
        print(f"rom2fmu: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rom2fmu: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
