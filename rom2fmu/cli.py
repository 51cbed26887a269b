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


COMMANDS: dict[str, tuple[Callable, Callable]] = {
    "simulate": (_add_simulate, _run_simulate),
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
