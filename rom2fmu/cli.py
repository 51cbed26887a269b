"""The ``rom2fmu`` command line: the only module that knows every stage of the pipeline.

Each subcommand is a pair: ``_add_<name>(subparsers)`` declares its options and
``_run_<name>(args) -> int`` runs it; ``COMMANDS`` lists them. A first argument that is not
a subcommand name is a model to build (``rom2fmu model.vtp -o net.fmu``).
Every ``InputError`` becomes one line on stderr and exit status 2.
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Callable

from rom2fmu.errors import InputError


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="simulate an svZeroDSolver JSON network (0D) or an svOneDSolver deck (1D)")
    p.add_argument("input", help="svZeroDSolver JSON network (.json) or svOneDSolver deck (.in)")
    p.add_argument("-o", "--output", required=True,
                   help="for a network: the result CSV (svZeroDSolver's columns and rows); for a deck: a folder "
                   "for svOneDSolver's .dat files and <MODEL>results.csv")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _run_simulate(args: argparse.Namespace) -> int:
    if str(args.input).lower().endswith(".in"):
        return _run_simulate_oned(args)
    from rom2fmu.network.svzerod_json import load_network
    from rom2fmu.solver.simulate import simulate_network
    from rom2fmu.progress import Progress

    from rom2fmu.solver.generalized_alpha import NewtonDivergence

    network = load_network(args.input)
    try:
        table = simulate_network(network, progress=Progress(enabled=False if args.quiet else None))
    except NewtonDivergence as err:
        raise InputError(f"{args.input}: {err}") from None
    table.write_csv(args.output)
    return 0


def _run_simulate_oned(args: argparse.Namespace) -> int:
    """``simulate DECK.in -o OUTDIR``: svOneDSolver-layout .dat files and a tidy CSV in OUTDIR."""
    from rom2fmu.oned import read_deck, solve, write_results
    from rom2fmu.progress import Progress

    model = read_deck(args.input)
    result = solve(model, progress=Progress(enabled=False if args.quiet else None))
    write_results(result, args.output)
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


def _add_build(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "build",
        help="surface (or labelled centerline) -> 0D network, 1D deck or labelled centerline",
        description="Build a reduced-order model from a vascular surface (.vtp/.stl) or a labelled "
        "centerline VTP. The suffix of -o chooses the output: .json svZeroDSolver network, "
        ".in svOneDSolver deck, .vtp labelled centerline. Boundary conditions: "
        "docs/boundary-conditions.md.",
    )
    p.add_argument("input", help="surface .vtp/.stl (or a labelled centerline .vtp with BranchId)")
    p.add_argument("-o", "--output", help="output file: .json (0D), .in (1D), .vtp (centerline) or .fmu "
                   "(FMI 2.0 co-simulation unit; the input may also be an svZeroDSolver .json network)")
    p.add_argument("--plot", metavar="PNG", help="also write the area along each branch with its segments")
    p.add_argument("--fidelity", choices=("0d", "1d"),
                   help="build the model and simulate it: -o is then a folder for the model (network.json or "
                   "model.in) and its results (0d: results.csv; 1d: svOneDSolver's .dat files and the tidy CSV)")
    g = p.add_argument_group("geometry")
    g.add_argument("--units", choices=("cm", "mm"), default="cm", help="length unit of the input (default cm)")
    g.add_argument("--inlet", help="inlet cap: face name or ModelFaceID (default: the largest cap)")
    g.add_argument("--faces", metavar="MDL", help="SimVascular .mdl file naming the faces")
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
    b.add_argument("--target-pressure", type=float, default=90.0, metavar="MMHG",
                   help="mean pressure the default outlets are sized for (default 90 mmHg)")
    b.add_argument("--cardiac-output", type=float, default=5.0, metavar="L_PER_MIN",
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
    _add_fmu_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _build_centerline(args: argparse.Namespace, progress):
    """The labelled centerline of ``args.input``: read if it is one, else computed from the surface."""
    from rom2fmu.geometry.centerline_io import is_labelled_centerline, read_labelled_centerline

    if is_labelled_centerline(args.input):
        cl = read_labelled_centerline(args.input, units=args.units)
        if args.inlet is not None and args.inlet != cl.inlet:
            raise InputError(f"{args.input}: --inlet {args.inlet}: a labelled centerline fixes its inlet "
                             f"({cl.inlet}, the start of branch 0); drop --inlet or build from the surface")
        print(f"rom2fmu: {args.input}: labelled centerline, caps {', '.join(cl.caps)}, inlet {cl.inlet}")
        return cl
    from rom2fmu.geometry.pipeline import centerline_from_surface

    cl, report = centerline_from_surface(args.input, units=args.units, inlet=args.inlet,
                                         faces_mdl=args.faces, progress=progress)
    print(f"rom2fmu: {args.input}: caps {', '.join(report.cap_names)} ({report.caps_found_by}); "
          f"inlet {report.inlet}: {report.inlet_reason}")
    for warning in report.warnings:
        print(f"rom2fmu: warning: {warning}", file=sys.stderr)
    return cl


def _build_zerod_dict(args: argparse.Namespace, progress) -> tuple[dict, object]:
    """Run the geometry and ROM stages for ``build``; return the 0D JSON dict and the tree.

    Also the entry point for other outputs built from a surface (the FMU exporter).
    """
    return _build_model(args, progress, "0d")


def _build_model(args: argparse.Namespace, progress, fidelity: str):
    """Geometry and ROM stages for ``build``: ``fidelity`` "tree" returns (centerline, tree),
    "0d" (JSON dict, tree), "1d" (deck text, tree)."""
    from pathlib import Path

    from rom2fmu.geometry.segments import segment_centerline
    from rom2fmu.network.build import conditions, outlet_defaults
    from rom2fmu.network.build.builders import Blood, Material, oned_deck, zerod_network

    cl = _build_centerline(args, progress)
    progress.stage(f"segments ({f'pwlf, {args.segments} per branch' if args.segments else 'stenosis detection'})")
    tree = segment_centerline(cl, args.segments, reference_pairing=args.reference_pairing, progress=progress)
    progress.done()
    if args.plot:
        from rom2fmu.geometry.area_plot import write_area_plot

        write_area_plot(tree, args.plot, title=f"{args.input}: lumen area and segments ({tree.mode})")
        print(f"rom2fmu: area plot written to {args.plot}")
    if fidelity == "tree":
        return cl, tree
    bcs = conditions.gather_conditions(bc=args.bc, inflow=args.inflow, rcrt=args.rcrt,
                                     resistance=args.resistance, coronary=args.coronary)
    defaults = None
    if args.default_outlets:
        defaults = outlet_defaults.OutletDefaults(kind=args.default_outlets, mean_pressure_mmHg=args.target_pressure,
                                           cardiac_output_l_min=args.cardiac_output)
    outlet_defaults.complete_conditions(bcs, tree.inlet, {c: tree.cap_area_cm2(c) for c in tree.outlets}, defaults)
    for note in bcs.notes:
        print(f"rom2fmu: {note}")
    blood = Blood(args.density, args.viscosity)
    material = Material(args.material, args.k1, args.k2, args.k3, args.ehr)
    name = Path(args.input).stem
    if fidelity == "1d":
        return oned_deck(tree, bcs, blood=blood, material=material, elements_per_cm=args.elements_per_cm,
                         cycles=args.cycles or 5, model_name=name, source=str(args.input)), tree
    return zerod_network(tree, bcs, blood=blood, material=material, cycles=args.cycles or 10,
                         steps_per_cycle=args.steps_per_cycle, model_name=name, source=str(args.input)), tree


def _build_and_simulate(args: argparse.Namespace, progress) -> int:
    """``build SURFACE --fidelity 0d|1d -o DIR``: the model and its simulated results in DIR."""
    from pathlib import Path

    from rom2fmu.atomic import atomic_path

    if not args.output:
        raise InputError("-o: missing; with --fidelity give a folder for the model and its results")
    if args.fidelity == "1d":
        from rom2fmu.oned import read_deck, solve, write_results

        deck, tree = _build_model(args, progress, "1d")
        result = solve(read_deck(deck), progress=progress)
        with atomic_path(args.output) as tmp:
            write_results(result, tmp)
            (Path(tmp) / "model.in").write_text(deck)
        print(f"rom2fmu: 1D model ({len(tree.segments)} segments) and its results written to {args.output}/")
        return 0
    from rom2fmu.network.svzerod_json import network_from_dict, network_to_dict
    from rom2fmu.solver.generalized_alpha import NewtonDivergence
    from rom2fmu.solver.simulate import simulate_network

    data, tree = _build_zerod_dict(args, progress)
    network = network_from_dict(data, source=args.input)
    try:
        table = simulate_network(network, progress=progress)
    except NewtonDivergence as err:
        raise InputError(f"{args.input}: {err}") from None
    with atomic_path(args.output) as tmp:
        tmp.mkdir()
        (tmp / "network.json").write_text(json.dumps(network_to_dict(network), indent=2) + "\n")
        (tmp / "results.csv").write_text(table.to_csv())
    print(f"rom2fmu: 0D network ({len(data['vessels'])} vessels) and its results written to {args.output}/")
    return 0


def _run_build(args: argparse.Namespace) -> int:
    from pathlib import Path

    from rom2fmu.progress import Progress

    progress = Progress(enabled=False if args.quiet else None)
    if args.fidelity:
        return _build_and_simulate(args, progress)
    suffix = Path(args.output).suffix.lower() if args.output else ""
    if not args.output and not args.plot:
        raise InputError("-o: missing; give an output file (.json, .in, .vtp or .fmu) or --plot PNG")
    if args.output and suffix not in (".json", ".in", ".vtp", ".fmu"):
        raise InputError(f"-o {args.output}: unknown output suffix {suffix!r}; use .json (0D network), "
                         ".in (1D deck), .vtp (labelled centerline) or .fmu (co-simulation unit)")
    if suffix == ".fmu":
        return _build_fmu(args, progress)
    if suffix == ".json":
        from rom2fmu.network.svzerod_json import network_from_dict, save_network

        data, tree = _build_zerod_dict(args, progress)
        save_network(network_from_dict(data, source=args.output), args.output)
        print(f"rom2fmu: 0D network with {len(data['vessels'])} vessels, {len(tree.junctions)} junctions, "
              f"caps {', '.join(tree.caps)} written to {args.output}")
    elif suffix == ".in":
        from rom2fmu.atomic import write_text_atomic

        deck, tree = _build_model(args, progress, "1d")
        write_text_atomic(args.output, deck)
        print(f"rom2fmu: 1D deck with {len(tree.segments)} segments written to {args.output}")
    else:
        cl, tree = _build_model(args, progress, "tree")
        if suffix == ".vtp":
            from rom2fmu.geometry.centerline_io import write_labelled_centerline

            write_labelled_centerline(cl, args.output)
            print(f"rom2fmu: labelled centerline ({len(tree.branches)} branches, "
                  f"{len(tree.junctions)} junctions) written to {args.output}")
    return 0


def _add_fmu_options(p: argparse.ArgumentParser) -> None:
    f = p.add_argument_group("FMU (-o net.fmu)")
    f.add_argument("--inlet-pressure", action="store_true",
                   help="the inlet is driven by pressure: input P_in, output Q_in (default: input Q_in)")
    f.add_argument("--outlets", choices=("internal", "external"), default="internal",
                   help="external: every outlet becomes a port (input P_<cap>, output Q_<cap>) without "
                   "its own condition, for coupling external boundary models (default internal)")


def _build_fmu(args: argparse.Namespace, progress) -> int:
    """``build ... -o net.fmu``: from an svZeroDSolver network (.json) or from a surface."""
    from pathlib import Path

    from rom2fmu.fmu.export import build_fmu
    from rom2fmu.network.svzerod_json import load_network, network_from_dict

    if Path(args.input).suffix.lower() == ".json":
        network = load_network(args.input)
    else:
        data, _ = _build_zerod_dict(args, progress)
        network = network_from_dict(data, source=args.input)
    built = build_fmu(network, args.output, source=Path(args.input).name, inlet_pressure=args.inlet_pressure,
                      outlets_external=args.outlets == "external", progress=progress)
    _report_fmu(built)
    return 0


def _report_fmu(built) -> None:
    note = "" if built.loader_compiled else " (no C compiler: Python hosts only, inputs held over a step)"
    print(f"rom2fmu: FMU {built.model_identifier} written to {built.path}{note}; "
          f"`rom2fmu info {built.path}` lists its variables")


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
    import tempfile
    from pathlib import Path

    from rom2fmu.geometry.idealized import demo_surface, write_model_surface

    with tempfile.TemporaryDirectory(prefix="rom2fmu_demo_") as tmp:
        surface = Path(args.surface) if args.surface else Path(tmp) / "rom2fmu_builtin_bifurcation.vtp"
        write_model_surface(demo_surface(), surface)
        argv = ["build", str(surface), "-o", args.output, "--default-outlets", "--outlets", args.outlets]
        argv += ["--inlet-pressure"] * args.inlet_pressure + ["--quiet"] * args.quiet
        return _run_build(build_parser().parse_args(argv))


def _add_heart(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("heart", help="a left-heart FMU for closed loops (input P_ao, output Q_ao)")
    p.add_argument("-o", "--output", default="heart.fmu", help="FMU to write (default heart.fmu)")
    p.add_argument("--period", type=float, default=0.8, help="heart period in s (default 0.8)")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _run_heart(args: argparse.Namespace) -> int:
    from rom2fmu.fmu.heart import HeartParameters, build_heart_fmu
    from rom2fmu.progress import Progress

    params = HeartParameters(period=args.period, points_per_cycle=int(round(args.period / 1e-3)) + 1)
    build_heart_fmu(args.output, params, progress=Progress(enabled=False if args.quiet else None))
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
    from rom2fmu.progress import Progress

    values = {k: SYSTEMIC[k] if getattr(args, k) is None else getattr(args, k) for k in SYSTEMIC}
    build_rcr_fmu(args.output, **values, pressure_input=args.pressure_input, progress=Progress(enabled=False if args.quiet else None))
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
    from rom2fmu.errors import InputError
    from rom2fmu.fmu.couple import couple
    from rom2fmu.progress import Progress

    outlets = {}
    for item in args.outlet:
        cap, sep, path = item.partition("=")
        if not sep or not cap or not path:
            raise InputError(f"--outlet {item}: expected CAP=FMU; e.g. --outlet RCR_1=rcr1.fmu")
        outlets[cap] = path
    couple(args.heart, args.network, args.output, outlets=outlets, step=args.step,
           progress=Progress(enabled=False if args.quiet else None))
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
