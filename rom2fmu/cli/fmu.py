"""The FMU commands: ``info``, ``demo``, ``heart``, ``rcr``, ``couple``."""
from __future__ import annotations

import argparse

from rom2fmu.cli.build import add_fmu_options
from rom2fmu.cli.options import progress_display
from rom2fmu.errors import InputError


def add_info(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="an FMU's interface (inputs, outputs, parameters, units), or a network's size "
                       "and the solver that runs it")
    p.add_argument("fmu", metavar="FMU|NETWORK.json", help="an .fmu file or an svZeroDSolver network")


def run_info(args: argparse.Namespace) -> int:
    if str(args.fmu).lower().endswith(".json"):
        print(_network_info(args.fmu))
        return 0
    from rom2fmu.fmu.inspect import describe_fmu

    print(describe_fmu(args.fmu))
    return 0


def _network_info(path: str) -> str:
    import rom2fmu
    from rom2fmu.solver.compiled import compiled_unavailable, short_run
    from rom2fmu.solver.simulator import Simulator, planned_steps

    network = rom2fmu.load_network(path)
    sim = Simulator(network)
    if sim.backend == "numba":
        built = sim.integrator.compiled.ahead_of_time
        why = (f"compiled with numba ({'built ahead of time at installation' if built else 'its JIT'}; "
               "nonlinear or time-dependent blocks)")
    elif not sim.assembly.general:
        why = "numpy: a linear network, factorised once"
    else:
        why = "numpy: " + (short_run(sim.assembly, planned_steps(network)) or compiled_unavailable(sim.assembly)
                           or "chosen (--solver or ROM2FMU_SOLVER)")
    return (f"{path}: {len(network.vessels)} vessels, {len(network.junctions)} junctions, "
            f"{len(network.boundary_conditions)} boundary conditions, {sim.assembly.size} unknowns\n"
            f"Newton step: {why} (rom2fmu simulate --solver, or ROM2FMU_SOLVER, chooses another)")


def add_demo(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the FMU of the built-in geometry: an idealized bifurcation with a "
                       "stenosis, through the whole surface pipeline with default boundary conditions")
    p.add_argument("-o", "--output", default="demo.fmu", help="FMU to write (default demo.fmu)")
    p.add_argument("--surface", metavar="VTP", help="also keep the built-in surface here (with its .mdl)")
    add_fmu_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress display")


def run_demo(args: argparse.Namespace) -> int:
    from rom2fmu import pipeline
    from rom2fmu.geometry.idealized import demo_surface, write_model_surface

    surface = demo_surface()
    if args.surface:
        write_model_surface(surface, args.surface)
        print(f"rom2fmu: built-in surface written to {args.surface} (face names in its .mdl)")
    progress = progress_display(args)
    # 5 L/min as before the inflow was sized to the inlet: the demo stands for a whole aorta, which
    # its closed loops with a heart need (the sized 1.4 L/min would put 180 mmHg behind a heart)
    network = pipeline.build_network(surface, default_outlets="RCR", cardiac_output_l_min=5.0, progress=progress)
    pipeline.export_fmu(network, args.output, inlet_pressure=args.inlet_pressure, outlets=args.outlets,
                        input_extrapolation=args.input_extrapolation, source="rom2fmu_builtin_bifurcation",
                        progress=progress)
    return 0


def add_heart(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("heart", help="a heart FMU for closed loops: the left heart (input P_ao, output Q_ao) or "
                       "the whole circulation's heart (--model closed-loop)")
    p.add_argument("-o", "--output", default="heart.fmu", help="FMU to write (default heart.fmu)")
    p.add_argument("--model", choices=("left", "closed-loop"), default="left",
                   help="left (default): a left ventricle between a fixed pulmonary venous pressure and the aortic "
                   "port; closed-loop: svZeroDSolver's ClosedLoopHeartAndPulmonary (four chambers, valves, pulmonary "
                   "circulation) with a venous return port (input Q_ven, output P_ven), into which `rom2fmu couple` "
                   "drains the network's outlets")
    p.add_argument("--period", type=float, default=0.8, help="heart period in s (default 0.8)")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def run_heart(args: argparse.Namespace) -> int:
    from rom2fmu.closed_loop.circulation import CirculationParameters
    from rom2fmu.closed_loop.heart import HeartParameters
    from rom2fmu.fmu.heart import build_heart_fmu

    kind = CirculationParameters if args.model == "closed-loop" else HeartParameters
    params = kind(period=args.period, points_per_cycle=int(round(args.period / 1e-3)) + 1)
    build_heart_fmu(args.output, params, progress=progress_display(args))
    return 0


def add_rcr(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("rcr", help="a three-element Windkessel outlet FMU (input Q_in, output P_in)")
    p.add_argument("-o", "--output", default="rcr.fmu", help="FMU to write (default rcr.fmu)")
    for key, text in (("Rp", "dyn s/cm5"), ("C", "cm5/dyn"), ("Rd", "dyn s/cm5"), ("Pd", "dyn/cm2")):
        p.add_argument(f"--{key}", type=float, help=f"{key} [{text}] (default: a typical systemic load)")
    p.add_argument("--pressure-input", action="store_true", help="input P_in, output Q_in instead")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def run_rcr(args: argparse.Namespace) -> int:
    from rom2fmu.fmu.outlet import SYSTEMIC, build_rcr_fmu

    values = {k: SYSTEMIC[k] if getattr(args, k) is None else getattr(args, k) for k in SYSTEMIC}
    build_rcr_fmu(args.output, **values, pressure_input=args.pressure_input, progress=progress_display(args))
    return 0


def add_couple(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("couple", help="one FMU of a closed loop: a heart FMU, a network FMU and outlet FMUs")
    p.add_argument("heart", help="heart FMU (rom2fmu heart)")
    p.add_argument("network", help="network FMU (input Q_in, output P_in)")
    p.add_argument("-o", "--output", default="loop.fmu", help="FMU to write (default loop.fmu)")
    p.add_argument("--outlet", action="append", default=[], metavar="CAP=FMU",
                   help="outlet FMU for the external outlet CAP (network exported with --outlets external)")
    p.add_argument("--mode", choices=("auto", "monolithic", "implicit", "explicit"), default="auto",
                   help="monolithic: the parts' networks merged into one network FMU, the same equations solved at "
                   "once (every part must be rom2fmu's); implicit: the parts (any FMI 2.0 FMUs) inside one FMU whose "
                   "doStep iterates each coupled step to agreement from their saved states (a part that cannot save "
                   "its state: explicit, with a warning); explicit: fmpy's container, explicit Gauss-Seidel at "
                   "--step, stable only while the network's inlet is not much stiffer than the heart's port; auto "
                   "(default): monolithic where it can be, else implicit")
    p.add_argument("--step", type=float, default=1e-3, help="coupled step in s: the explicit container's fixed step, "
                   "the implicit FMU's longest step (its coupling.max_step; default 0.001)")
    p.add_argument("--tolerance", type=float, default=1e-5, help="implicit: largest relative mismatch between an "
                   "output and the input it feeds at a step's end (coupling.tolerance; default 1e-5)")
    p.add_argument("--max-iterations", type=int, default=30, help="implicit: most passes of the parts per coupled "
                   "step (coupling.max_iterations; default 30)")
    p.add_argument("--relaxation", type=float, default=1.0, help="implicit FMU with a part that cannot save its "
                   "state (coupled explicitly): under-relaxation of the exchanged inputs in (0, 1] "
                   "(coupling.relaxation; default 1: none)")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def run_couple(args: argparse.Namespace) -> int:
    from rom2fmu.fmu.couple import couple

    outlets = {}
    for item in args.outlet:
        cap, sep, path = item.partition("=")
        if not sep or not cap or not path:
            raise InputError(f"--outlet {item}: expected CAP=FMU; e.g. --outlet RCR_1=rcr1.fmu")
        outlets[cap] = path
    path = couple(args.heart, args.network, args.output, outlets=outlets, mode=args.mode, step=args.step,
                  tolerance=args.tolerance, max_iterations=args.max_iterations, relaxation=args.relaxation,
                  progress=progress_display(args))
    print(f"rom2fmu: closed-loop FMU written to {path}; `rom2fmu info {path}` lists its variables")
    return 0
