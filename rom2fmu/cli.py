"""The ``rom2fmu`` command line: a shell over the library (``rom2fmu.pipeline`` and friends).

Each subcommand is a pair: ``_add_<name>(subparsers)`` declares its options and
``_run_<name>(args) -> int`` makes one library call plus the file output and messages;
``COMMANDS`` lists them. A first argument that is not a subcommand name is a model to build
(``rom2fmu model.vtp -o net.fmu``). Every ``InputError`` becomes one line on stderr and exit
status 2, with the library's option keywords replaced by their flags. Only argparse and the
standard library are imported up front, so ``--help`` answers at once.
"""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any, Callable

from rom2fmu.errors import InputError

#: BuildOptions field -> command-line flag (the argparse ``dest`` of each flag is the field)
BUILD_FLAGS = {
    "units": "--units", "inlet": "--inlet", "faces": "--faces", "segments": "--segments",
    "reference_pairing": "--reference-pairing", "bc": "--bc", "inflow": "--inflow", "rcrt": "--rcrt",
    "resistance": "--resistance", "coronary": "--coronary", "default_outlets": "--default-outlets",
    "target_pressure_mmHg": "--target-pressure", "cardiac_output_l_min": "--cardiac-output",
    "density": "--density", "viscosity": "--viscosity", "material": "--material", "k1": "--k1", "k2": "--k2",
    "k3": "--k3", "ehr": "--ehr", "cycles": "--cycles", "steps_per_cycle": "--steps-per-cycle",
    "elements_per_cm": "--elements-per-cm",
}
#: keywords of the other library calls the CLI makes -> their flags
OTHER_FLAGS = {"outlets": "--outlets", "inlet_pressure": "--inlet-pressure", "output": "-o"}


def _progress(args: argparse.Namespace):
    from rom2fmu.progress import Progress

    return Progress(enabled=False if getattr(args, "quiet", False) else None)


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="simulate an svZeroDSolver JSON network (0D) or an svOneDSolver deck (1D)")
    p.add_argument("input", help="svZeroDSolver JSON network (.json) or svOneDSolver deck (.in)")
    p.add_argument("-o", "--output", required=True,
                   help="for a network: the result CSV (svZeroDSolver's columns and rows); for a deck: a folder "
                   "for svOneDSolver's .dat files and <MODEL>results.csv")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _run_simulate(args: argparse.Namespace) -> int:
    if str(args.input).lower().endswith(".in"):
        from rom2fmu.oned import read_deck, solve, write_results

        write_results(solve(read_deck(args.input), progress=_progress(args)), args.output)
        return 0
    import rom2fmu

    rom2fmu.simulate(args.input, progress=_progress(args)).write_csv(args.output)
    return 0


def _add_compare(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare",
        help="cap errors of a ROM result against 3D cap results (or another ROM), with plots",
        description="The paper's cap metrics (average, maximum, systolic, diastolic errors of "
        "pressure and flow, in percent) of RESULTS against the reference; writes "
        "REPORT_DIR/metrics.json, metrics.md and PNG plots.",
    )
    p.add_argument("results", help="result CSV: 'rom2fmu simulate' / svzerodsolver output, an FMU run's output, "
                   "or the 1D solver's CSV (or its output folder)")
    p.add_argument("--reference", required=True,
                   help="CAPS.json with reference cap waveforms, or another ROM's result (as RESULTS)")
    p.add_argument("--network", help="the network of RESULTS: svZeroDSolver JSON or 1D deck .in "
                   "(which vessel end is which cap)")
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


def _add_build_options(p: argparse.ArgumentParser) -> None:
    """The flags of ``rom2fmu.BuildOptions``; each flag's dest is the option's keyword."""
    g = p.add_argument_group("geometry")
    g.add_argument("--units", choices=("cm", "mm"), default="cm", help="length unit of the input (default cm)")
    g.add_argument("--inlet", help="inlet cap: face name or ModelFaceID (default: the largest cap)")
    g.add_argument("--faces", metavar="MDL", help="SimVascular .mdl file (or ModelFaceID,name,type CSV) naming the faces")
    g.add_argument("--segments", type=int, metavar="N",
                   help="N segments per branch from a piecewise-linear area fit (default: automatic stenosis detection)")
    g.add_argument("--reference-pairing", action="store_true",
                   help="pair area minima with maxima exactly as SimVascular's reference does "
                   "(it misses an isolated narrowing; default: healthy area from both sides of each throat)")
    b = p.add_argument_group("boundary conditions")
    b.add_argument("--bc", metavar="FILE", help="rom2fmu boundary conditions (.json/.yaml)")
    b.add_argument("--inflow", metavar="FILE", help="inflow 't Q' file (sign convention detected)")
    b.add_argument("--rcrt", metavar="FILE", help="SimVascular rcrt.dat (ROM variant, with face names)")
    b.add_argument("--resistance", metavar="FILE", help="SimVascular resistance.dat")
    b.add_argument("--coronary", metavar="FILE", help="SimVascular cort.dat (ROM variant, with face names)")
    b.add_argument("--default-outlets", nargs="?", const="RCR", choices=("RCR", "RESISTANCE"),
                   help="fill caps without a condition (and a missing inflow) with documented defaults")
    b.add_argument("--target-pressure", dest="target_pressure_mmHg", type=float, default=90.0, metavar="MMHG",
                   help="mean pressure the default outlets are sized for (default 90 mmHg)")
    b.add_argument("--cardiac-output", dest="cardiac_output_l_min", type=float, default=5.0, metavar="L_PER_MIN",
                   help="mean of the default inflow when none is given (default 5 L/min)")
    m = p.add_argument_group("blood, wall and time")
    m.add_argument("--density", type=float, default=1.06, help="blood density [g/cm^3] (default 1.06)")
    m.add_argument("--viscosity", type=float, default=0.04, help="blood viscosity [P] (default 0.04)")
    # the builders' MATERIAL_KINDS, written out: importing the builders costs --help a second
    m.add_argument("--material", choices=("olufsen", "linear", "small_displacement"), default="olufsen",
                   help="wall law: Eh/r = k1 exp(k2 r) + k3, or the constant --ehr (small_displacement: "
                        "that wall with the fluid on the reference section in 1D, as a coupled-momentum 3D FSI)")
    m.add_argument("--k1", type=float, default=1.0e7, help="Olufsen k1 [dyn/cm^2] (default 1e7)")
    m.add_argument("--k2", type=float, default=-20.0, help="Olufsen k2 [1/cm] (default -20)")
    m.add_argument("--k3", type=float, default=1.0e7, help="Olufsen k3 [dyn/cm^2] (default 1e7)")
    m.add_argument("--ehr", type=float, default=1.0e6, help="linear Eh/r [dyn/cm^2] (default 1e6)")
    m.add_argument("--cycles", type=int, default=None,
                   help="cardiac cycles to simulate (default 10 for 0D, 5 for 1D)")
    m.add_argument("--steps-per-cycle", type=int, default=1000, help="0D time points per cycle (default 1000)")
    m.add_argument("--elements-per-cm", type=float, default=10.0, help="1D elements per cm (default 10, at least 5 per segment)")


def _add_build(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "build",
        help="surface (or labelled centerline) -> 0D network, 1D deck or labelled centerline",
        description="Build a reduced-order model from a vascular surface (.vtp/.stl) or a labelled "
        "centerline VTP. The suffix of -o chooses the output: .json svZeroDSolver network, "
        ".in svOneDSolver deck, .vtp labelled centerline, .fmu co-simulation unit. Boundary "
        "conditions: docs/boundary-conditions.md.",
    )
    p.add_argument("input", help="surface .vtp/.stl (or a labelled centerline .vtp with BranchId)")
    p.add_argument("-o", "--output", help="output file: .json (0D), .in (1D), .vtp (centerline) or .fmu "
                   "(FMI 2.0 co-simulation unit; the input may also be an svZeroDSolver .json network)")
    p.add_argument("--plot", metavar="PNG", help="also write the area along each branch with its segments")
    p.add_argument("--fidelity", choices=("0d", "1d"),
                   help="build the model and simulate it: -o is then a folder for the model (network.json or "
                   "model.in) and its results (0d: results.csv; 1d: svOneDSolver's .dat files and the tidy CSV)")
    _add_build_options(p)
    _add_fmu_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _build_options(args: argparse.Namespace):
    from rom2fmu.pipeline import BuildOptions

    return BuildOptions(**{name: getattr(args, name) for name in BUILD_FLAGS})


_OUTPUTS = {".json": "0D network", ".in": "1D deck", ".vtp": "labelled centerline", ".fmu": "co-simulation unit"}


def _run_build(args: argparse.Namespace) -> int:
    from rom2fmu import pipeline

    if not args.output and not args.plot:
        raise InputError("-o: missing; give an output file (.json, .in, .vtp or .fmu) or --plot PNG")
    suffix = Path(args.output).suffix.lower() if args.output else ""
    if args.output and not args.fidelity and suffix not in _OUTPUTS:
        raise InputError(f"-o {args.output}: unknown output suffix {suffix!r}; use "
                         + ", ".join(f"{s} ({what})" for s, what in _OUTPUTS.items()))
    if args.fidelity and not args.output:
        raise InputError("-o: missing; with --fidelity give a folder for the model and its results")
    options, progress = _build_options(args), _progress(args)
    if suffix == ".fmu" and Path(args.input).suffix.lower() == ".json" and not args.fidelity:
        pipeline.export_fmu(args.input, args.output, inlet_pressure=args.inlet_pressure, outlets=args.outlets,
                            progress=progress)
        return 0
    if suffix == ".vtp" and not args.fidelity:
        from rom2fmu.geometry.centerline_io import write_labelled_centerline

        cl = pipeline.build_centerline(args.input, options=options, progress=progress)
        write_labelled_centerline(cl, args.output)
        print(f"rom2fmu: labelled centerline written to {args.output}")
        if not args.plot:
            return 0
        source: Any = cl
    else:
        source = args.input
    tree = pipeline.build_tree(source, options=options, progress=progress)
    if args.plot:
        from rom2fmu.geometry.area_plot import write_area_plot

        write_area_plot(tree, args.plot, title=f"{args.input}: lumen area and segments ({tree.mode})")
        print(f"rom2fmu: area plot written to {args.plot}")
    if args.fidelity:
        return _build_and_simulate(args, tree, options, progress)
    if suffix in (".json", ".fmu"):
        network = pipeline.build_network(tree, options=options, progress=progress)
        if suffix == ".fmu":
            pipeline.export_fmu(network, args.output, inlet_pressure=args.inlet_pressure, outlets=args.outlets,
                                source=Path(args.input).name, progress=progress)
        else:
            network.to_json(args.output)
            print(f"rom2fmu: 0D network with {len(network.vessels)} vessels, {len(tree.junctions)} junctions, "
                  f"caps {', '.join(tree.caps)} written to {args.output}")
    elif suffix == ".in":
        from rom2fmu.atomic import write_text_atomic
        from rom2fmu.oned import write_deck

        write_text_atomic(args.output, write_deck(pipeline.build_oned(tree, options=options, progress=progress)))
        print(f"rom2fmu: 1D deck with {len(tree.segments)} segments written to {args.output}")
    return 0


def _build_and_simulate(args: argparse.Namespace, tree, options, progress) -> int:
    """``build SURFACE --fidelity 0d|1d -o DIR``: the model and its simulated results in DIR."""
    from rom2fmu import pipeline
    from rom2fmu.atomic import atomic_path

    if args.fidelity == "1d":
        from rom2fmu.oned import solve, write_deck, write_results

        model = pipeline.build_oned(tree, options=options, progress=progress)
        result = solve(model, progress=progress)
        with atomic_path(args.output) as tmp:
            write_results(result, tmp)
            (Path(tmp) / "model.in").write_text(write_deck(model))
        print(f"rom2fmu: 1D model ({len(tree.segments)} segments) and its results written to {args.output}/")
        return 0
    network = pipeline.build_network(tree, options=options, progress=progress)
    table = pipeline.simulate(network, progress=progress)
    with atomic_path(args.output) as tmp:
        tmp.mkdir()
        network.to_json(tmp / "network.json")
        table.write_csv(tmp / "results.csv")
    print(f"rom2fmu: 0D network ({len(network.vessels)} vessels) and its results written to {args.output}/")
    return 0


def _add_fmu_options(p: argparse.ArgumentParser) -> None:
    f = p.add_argument_group("FMU (-o net.fmu)")
    f.add_argument("--inlet-pressure", action="store_true",
                   help="the inlet is driven by pressure: input P_in, output Q_in (default: input Q_in)")
    f.add_argument("--outlets", choices=("internal", "external"), default="internal",
                   help="external: every outlet becomes a port (input P_<cap>, output Q_<cap>) without "
                   "its own condition, for coupling external boundary models (default internal)")


def _add_info(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="print the interface of an FMU (inputs, outputs, parameters, units)")
    p.add_argument("fmu", help="an .fmu file")


def _run_info(args: argparse.Namespace) -> int:
    from rom2fmu.fmu.inspect import describe_fmu

    print(describe_fmu(args.fmu))
    return 0


def _add_demo(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the FMU of the built-in geometry: an idealized bifurcation with a "
                       "stenosis, through the whole surface pipeline with default boundary conditions")
    p.add_argument("-o", "--output", default="demo.fmu", help="FMU to write (default demo.fmu)")
    p.add_argument("--surface", metavar="VTP", help="also keep the built-in surface here (with its .mdl)")
    _add_fmu_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _run_demo(args: argparse.Namespace) -> int:
    from rom2fmu import pipeline
    from rom2fmu.geometry.idealized import demo_surface, write_model_surface

    surface = demo_surface()
    if args.surface:
        write_model_surface(surface, args.surface)
        print(f"rom2fmu: built-in surface written to {args.surface} (face names in its .mdl)")
    progress = _progress(args)
    network = pipeline.build_network(surface, default_outlets="RCR", progress=progress)
    pipeline.export_fmu(network, args.output, inlet_pressure=args.inlet_pressure, outlets=args.outlets,
                        source="rom2fmu_builtin_bifurcation", progress=progress)
    return 0


def _add_heart(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("heart", help="a left-heart FMU for closed loops (input P_ao, output Q_ao)")
    p.add_argument("-o", "--output", default="heart.fmu", help="FMU to write (default heart.fmu)")
    p.add_argument("--period", type=float, default=0.8, help="heart period in s (default 0.8)")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _run_heart(args: argparse.Namespace) -> int:
    from rom2fmu.fmu.heart import HeartParameters, build_heart_fmu

    params = HeartParameters(period=args.period, points_per_cycle=int(round(args.period / 1e-3)) + 1)
    build_heart_fmu(args.output, params, progress=_progress(args))
    return 0


def _add_rcr(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("rcr", help="a three-element Windkessel outlet FMU (input Q_in, output P_in)")
    p.add_argument("-o", "--output", default="rcr.fmu", help="FMU to write (default rcr.fmu)")
    for key, text in (("Rp", "dyn s/cm5"), ("C", "cm5/dyn"), ("Rd", "dyn s/cm5"), ("Pd", "dyn/cm2")):
        p.add_argument(f"--{key}", type=float, help=f"{key} [{text}] (default: a typical systemic load)")
    p.add_argument("--pressure-input", action="store_true", help="input P_in, output Q_in instead")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _run_rcr(args: argparse.Namespace) -> int:
    from rom2fmu.fmu.outlet import SYSTEMIC, build_rcr_fmu

    values = {k: SYSTEMIC[k] if getattr(args, k) is None else getattr(args, k) for k in SYSTEMIC}
    build_rcr_fmu(args.output, **values, pressure_input=args.pressure_input, progress=_progress(args))
    return 0


def _add_couple(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("couple", help="one container FMU of a heart FMU and a network FMU (fmpy container)")
    p.add_argument("heart", help="heart FMU (rom2fmu heart)")
    p.add_argument("network", help="network FMU (input Q_in, output P_in)")
    p.add_argument("-o", "--output", default="loop.fmu", help="FMU to write (default loop.fmu)")
    p.add_argument("--outlet", action="append", default=[], metavar="CAP=FMU",
                   help="outlet FMU for the external outlet CAP (network exported with --outlets external)")
    p.add_argument("--step", type=float, default=1e-3, help="communication step in s (default 0.001)")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _run_couple(args: argparse.Namespace) -> int:
    from rom2fmu.fmu.couple import couple

    outlets = {}
    for item in args.outlet:
        cap, sep, path = item.partition("=")
        if not sep or not cap or not path:
            raise InputError(f"--outlet {item}: expected CAP=FMU; e.g. --outlet RCR_1=rcr1.fmu")
        outlets[cap] = path
    couple(args.heart, args.network, args.output, outlets=outlets, step=args.step, progress=_progress(args))
    return 0


COMMANDS: dict[str, tuple[Callable, Callable]] = {
    "simulate": (_add_simulate, _run_simulate),
    "compare": (_add_compare, _run_compare),
    "build": (_add_build, _run_build),
    "info": (_add_info, _run_info),
    "demo": (_add_demo, _run_demo),
    "heart": (_add_heart, _run_heart),
    "rcr": (_add_rcr, _run_rcr),
    "couple": (_add_couple, _run_couple),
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
        sub.choices[name].set_defaults(func=run)
    return parser


def with_flags(message: str) -> str:
    """An error message with the library's option keywords (``option `x```) given as the CLI's flags."""
    for flags in (BUILD_FLAGS, OTHER_FLAGS):
        for keyword, flag in flags.items():
            message = message.replace(f"option `{keyword}`", flag)
    return message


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


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] not in COMMANDS and not argv[0].startswith("-"):
        argv.insert(0, "build")
    args = build_parser().parse_args(argv)
    log = logging.getLogger("rom2fmu")
    handler = _Messages()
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


if __name__ == "__main__":
    sys.exit(main())
