"""``rom2fmu build`` (the default command): a surface or network to a 0D network, 1D deck,
labelled centerline or FMU, or built and simulated with ``--fidelity``."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rom2fmu.cli.options import BUILD_FLAGS, progress_display
from rom2fmu.errors import InputError


class _AppendPair(argparse.Action):
    """``--flag INT:NUMBER`` (repeated) as the tuple of (int, float) pairs a ``BuildOptions``
    field takes (``probes``, ``branch_ehr``)."""

    def __call__(self, parser, namespace, value, option_string=None) -> None:
        first, sep, second = str(value).partition(":")
        try:
            pair = (int(first), float(second))
        except ValueError:
            pair = None
        if not sep or pair is None:
            parser.error(f"argument {option_string}: {value!r} is not {self.metavar}")
        setattr(namespace, self.dest, (*getattr(namespace, self.dest, ()), pair))


def _add_build_options(p: argparse.ArgumentParser) -> None:
    """The flags of ``rom2fmu.BuildOptions``; each flag's dest is the option's keyword."""
    g = p.add_argument_group("geometry")
    g.add_argument("--units", choices=("m", "cm", "mm", "um"), default=None,
                   help="length unit of the input (default: inferred from the cap sizes, and said); SimVascular's "
                   "BC files are read in the same unit system")
    g.add_argument("--inlet", help="inlet cap: face name or ModelFaceID (default: the largest cap)")
    g.add_argument("--faces", metavar="FILE", help="face names: SimVascular .mdl, legacy .facenames, or a CSV with "
                   "the columns ModelFaceID,name,type (default: one found beside the surface)")
    g.add_argument("--segments", type=int, metavar="N",
                   help="N segments per branch from a piecewise-linear area fit (default: automatic stenosis detection)")
    g.add_argument("--reference-pairing", action="store_true",
                   help="pair area minima with maxima exactly as SimVascular's reference does "
                   "(it misses an isolated narrowing; default: healthy area from both sides of each throat)")
    g.add_argument("--probe", dest="probes", action=_AppendPair, default=(), metavar="BRANCH:CM",
                   help="an output point: cut branch BRANCH (its BranchId) at CM cm from its start, so that the "
                   "models have values there (repeat for more)")
    g.add_argument("--point-junctions", dest="extend_into_junctions", action="store_false",
                   help="end each branch where its junction region starts, a point junction as in the paper (default: "
                   "carry each branch on to the junction's centre, so that the vessels keep the region's length, "
                   "volume and compliance)")
    g.add_argument("--timeout", dest="timeout_s", type=float, metavar="SECONDS",
                   help="give up on VMTK's centerline step after SECONDS (it then runs in a child process, "
                   "about 1 s more; default: no limit)")
    b = p.add_argument_group("boundary conditions")
    b.add_argument("--bc", metavar="FILE", help="rom2fmu boundary conditions (.json/.yaml)")
    b.add_argument("--inflow", metavar="FILE", help="inflow 't Q' file (sign convention detected)")
    b.add_argument("--rcrt", metavar="FILE", help="SimVascular rcrt.dat (ROM variant, with face names)")
    b.add_argument("--resistance", metavar="FILE", help="SimVascular resistance.dat")
    b.add_argument("--coronary", metavar="FILE", help="SimVascular cort.dat (ROM variant, with face names)")
    b.add_argument("--flow-units", dest="flow_unit", choices=("mL/s", "mm3/s", "m3/s", "L/min"),
                   help="unit of the --inflow file (default: the model's length unit cubed per second, "
                   "SimVascular's convention)")
    b.add_argument("--default-outlets", nargs="?", const="RCR", choices=("RCR", "RESISTANCE"),
                   help="fill caps without a condition (and a missing inflow) with documented defaults")
    b.add_argument("--target-pressure", dest="target_pressure_mmHg", type=float, default=90.0, metavar="MMHG",
                   help="mean pressure the default outlets are sized for (default 90 mmHg)")
    b.add_argument("--cardiac-output", dest="cardiac_output_l_min", type=float, default=None, metavar="L_PER_MIN",
                   help="mean of the default inflow when none is given (default: sized from the inlet's area, "
                   "20 cm/s mean velocity)")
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
    m.add_argument("--branch-ehr", dest="branch_ehr", action=_AppendPair, default=(), metavar="BRANCH:EHR",
                   help="constant Eh/r [dyn/cm^2] of branch BRANCH (its BranchId), with --material linear or "
                   "small_displacement; the other branches take --ehr (repeat for more)")
    m.add_argument("--velocity-profile", type=float, default=2.0, metavar="ZETA",
                   help="1D velocity-profile exponent (2 Poiseuille, default; 9 a flatter profile): momentum "
                   "correction 1 + 1/(1+ZETA), friction 2 pi nu (ZETA+2); the 0D keeps Poiseuille's resistance")
    m.add_argument("--cycles", type=int, default=None,
                   help="cardiac cycles to simulate (default 10 for 0D, 5 for 1D)")
    m.add_argument("--steps-per-cycle", type=int, default=1000, help="0D time points per cycle (default 1000)")
    m.add_argument("--elements-per-cm", type=float, default=10.0, help="1D elements per cm (default 10, at least 5 per segment)")


def add(sub: argparse._SubParsersAction) -> None:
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
    p.add_argument("--force", action="store_true",
                   help="with --fidelity: run a simulation estimated at over an hour (or, 1D, 4 GB of saved states) anyway")
    _add_build_options(p)
    add_fmu_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _build_options(args: argparse.Namespace):
    from rom2fmu.pipeline import BuildOptions

    return BuildOptions(**{name: getattr(args, name) for name in BUILD_FLAGS})


_OUTPUTS = {".json": "0D network", ".in": "1D deck", ".vtp": "labelled centerline", ".fmu": "co-simulation unit"}


def run(args: argparse.Namespace) -> int:
    from rom2fmu import pipeline

    if not args.output and not args.plot:
        raise InputError("-o: missing; give an output file (.json, .in, .vtp or .fmu) or --plot PNG")
    suffix = Path(args.output).suffix.lower() if args.output else ""
    if args.output and not args.fidelity and suffix not in _OUTPUTS:
        raise InputError(f"-o {args.output}: unknown output suffix {suffix!r}; use "
                         + ", ".join(f"{s} ({what})" for s, what in _OUTPUTS.items()))
    if args.fidelity and not args.output:
        raise InputError("-o: missing; with --fidelity give a folder for the model and its results")
    if args.fidelity:
        _refuse_replacing_other_files(Path(args.output))
    options, progress = _build_options(args), progress_display(args)
    if suffix == ".fmu" and Path(args.input).suffix.lower() == ".json" and not args.fidelity:
        pipeline.export_fmu(args.input, args.output, inlet_pressure=args.inlet_pressure, outlets=args.outlets,
                            input_extrapolation=args.input_extrapolation, progress=progress)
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
                                input_extrapolation=args.input_extrapolation, source=Path(args.input).name,
                                progress=progress)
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
        result = solve(model, progress=progress, force=args.force)
        with atomic_path(args.output) as tmp:
            write_results(result, tmp)
            (Path(tmp) / "model.in").write_text(write_deck(model))
        print(f"rom2fmu: 1D model ({len(tree.segments)} segments) and its results written to {args.output}/")
        return 0
    network = pipeline.build_network(tree, options=options, progress=progress)
    table = pipeline.simulate(network, progress=progress, force=args.force)
    with atomic_path(args.output) as tmp:
        tmp.mkdir()
        network.to_json(tmp / "network.json")
        table.write_csv(tmp / "results.csv")
    print(f"rom2fmu: 0D network ({len(network.vessels)} vessels) and its results written to {args.output}/")
    return 0


def _refuse_replacing_other_files(folder: Path) -> None:
    """``--fidelity`` replaces its output folder as a whole: only when it holds nothing but what a
    build writes there (the model, its results), never a user's other files."""
    if not folder.exists():
        return
    if not folder.is_dir():
        raise InputError(f"-o {folder}: is a file; with --fidelity give a folder for the model and its results")
    from rom2fmu.oned.output import is_result_file

    other = [p.name for p in folder.iterdir() if not (is_result_file(p) or p.name == "network.json")]
    if other:
        raise InputError(f"-o {folder}: holds {len(other)} file(s) a build does not write (e.g. {other[0]!r}), which "
                         "replacing the folder would delete; give a new or empty folder")


def add_fmu_options(p: argparse.ArgumentParser) -> None:
    f = p.add_argument_group("FMU (-o net.fmu)")
    f.add_argument("--inlet-pressure", action="store_true",
                   help="the inlet is driven by pressure: input P_in, output Q_in (default: input Q_in)")
    f.add_argument("--outlets", choices=("internal", "external"), default="internal",
                   help="external: every outlet becomes a port (input P_<cap>, output Q_<cap>) without "
                   "its own condition, for coupling external boundary models (default internal)")
    f.add_argument("--hold-inputs", dest="input_extrapolation", action="store_false",
                   help="hold an input a master sets without derivatives constant over a step (start value of "
                   "the FMU's input_extrapolation: 0); default: extrapolate it from its last two communication "
                   "points, which keeps masters such as `fmpy simulate --input-file` within 1 %% of the solver")
