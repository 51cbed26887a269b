"""The ``rom2fmu`` command line: a shell over the library (``rom2fmu.pipeline`` and friends).

Each subcommand is a pair in its module (``build``, ``simulate``, ``compare``, ``fmu``, ``calibrate``,
``ensemble``, ``sensitivity``, ``convert_bc``):
``add(subparsers)`` declares its options and ``run(args) -> int`` makes one library call plus
the file output and messages; ``COMMANDS`` lists them. A first argument that is not a subcommand name is a model to build
(``rom2fmu model.vtp -o net.fmu``). Every ``InputError`` becomes one line on stderr and exit
status 2, with the library's option keywords replaced by their flags. Only argparse and the
standard library are imported up front, so ``--help`` answers at once.
"""
from __future__ import annotations

import argparse
import logging
import sys
from typing import Callable

from rom2fmu.cli import build, calibrate, compare, convert_bc, ensemble, fmu, sensitivity, simulate
from rom2fmu.cli.options import with_flags
from rom2fmu.errors import InputError

COMMANDS: dict[str, tuple[Callable, Callable]] = {
    "simulate": (simulate.add, simulate.run),
    "compare": (compare.add, compare.run),
    "build": (build.add, build.run),
    "info": (fmu.add_info, fmu.run_info),
    "demo": (fmu.add_demo, fmu.run_demo),
    "heart": (fmu.add_heart, fmu.run_heart),
    "rcr": (fmu.add_rcr, fmu.run_rcr),
    "couple": (fmu.add_couple, fmu.run_couple),
    "calibrate": (calibrate.add, calibrate.run),
    "ensemble": (ensemble.add, ensemble.run),
    "sensitivity": (sensitivity.add, sensitivity.run),
    "convert-bc": (convert_bc.add, convert_bc.run),
}


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: the problem and where the help is (not the 13-line usage)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}; see `{self.prog} --help`\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="rom2fmu",
        description="3D vascular surface -> 0D/1D reduced-order model -> FMI co-simulation unit",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (add, run) in COMMANDS.items():
        add(sub)
        sub.choices[name].add_argument("--verbose", action="store_true",
                                       help="when the command fails, also show the warnings before the error")
        sub.choices[name].add_argument("--strict", action="store_true",
                                       help="treat every warning (implausible unit or result, ...) as an error: "
                                       "exit 2, nothing written")
        sub.choices[name].set_defaults(func=run)
    return parser


class _Messages(logging.Handler):
    """The library's log lines as the CLI's: ``rom2fmu: ...`` on stdout at once; warnings are
    kept and shown once on stderr, after the work (before the error line only with --verbose)."""

    def __init__(self) -> None:
        super().__init__()
        self.warnings: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.levelno >= logging.WARNING:
            self.warnings.append(f"rom2fmu: warning: {with_flags(record.getMessage())}")
        else:
            print(f"rom2fmu: {record.getMessage()}")

    def show_warnings(self) -> None:
        for line in dict.fromkeys(self.warnings):
            print(line, file=sys.stderr)
        self.warnings.clear()


def _refuse_warnings(record: logging.LogRecord) -> bool:
    """--strict: a warning stops the work where it is raised, before any output is written."""
    if record.levelno >= logging.WARNING:
        raise InputError(f"{record.getMessage()} (--strict: warnings are errors)")
    return True


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] not in COMMANDS and not argv[0].startswith("-"):
        argv.insert(0, "build")
    args = build_parser().parse_args(argv)
    log = logging.getLogger("rom2fmu")
    handler = _Messages()
    if args.strict:
        handler.addFilter(_refuse_warnings)
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.propagate = False
    try:
        status = args.func(args)
        handler.show_warnings()
        return status
    except InputError as err:
        if args.verbose:
            handler.show_warnings()
        print(f"rom2fmu: error: {with_flags(str(err))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rom2fmu: interrupted", file=sys.stderr)
        return 130
    finally:
        log.removeHandler(handler)
        log.propagate = True

