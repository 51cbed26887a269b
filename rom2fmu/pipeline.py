"""The whole pipeline as library calls: surface -> centerline -> segmented tree -> 0D network or
1D model -> FMU. The command line is a shell over these functions; scripts and notebooks call
them directly.

Each stage accepts anything upstream of it, so a caller can stop, look and go on:

    cl = build_centerline("model.vtp", faces="model.mdl")        # LabelledCenterline (cm)
    tree = build_tree(cl)                                        # SegmentedTree (cm)
    net = build_network(tree, rcrt="rcrt.dat", inflow="inflow.flow")   # Network (CGS)
    export_fmu(net, "net.fmu")

The options are the fields of :class:`BuildOptions`, given by keyword (or as one
``BuildOptions`` through ``options=``). What the stages find and assume (the caps, the inlet and
why, default boundary conditions) is logged on the ``rom2fmu`` logger at INFO, what the user
should check at WARNING; the command line prints both. Bad input raises
:class:`rom2fmu.errors.InputError` naming the option by its keyword.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import numbers
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Union

from rom2fmu import physics
from rom2fmu.errors import InputError
from rom2fmu.progress import Progress

if TYPE_CHECKING:
    import vtk

    from rom2fmu.geometry.centerline_data import LabelledCenterline
    from rom2fmu.geometry.segments import SegmentedTree
    from rom2fmu.geometry.surface import TriSurface
    from rom2fmu.network.model import Network
    from rom2fmu.oned.model import OneDModel
    from rom2fmu.solver.results import ResultTable

log = logging.getLogger("rom2fmu")

PathLike = Union[str, "os.PathLike[str]"]
#: what the geometry stages start from: a surface file, a labelled centerline file, or a surface in memory
SurfaceInput = Union[PathLike, "vtk.vtkPolyData", "TriSurface"]


@dataclass(frozen=True)
class BuildOptions:
    """Everything the pipeline can be told, by keyword; the defaults are the paper's.

    Geometry:
        units: length unit of the input's coordinates, "m", "cm", "mm" or "um" (converted to cm
            once); None infers it from the cap sizes (``geometry.units``: one line says what was
            inferred; ambiguous sizes raise InputError). SimVascular's boundary-condition files
            are read in the same unit system (flows in unit^3/s).
        inlet: inlet cap, face name or ``ModelFaceID``; default the largest cap.
        faces: SimVascular ``.mdl`` (or ``ModelFaceID,name,type`` CSV) naming the faces;
            default one found beside the surface.
        segments: segments per branch from a piecewise-linear area fit; default automatic
            stenosis detection.
        reference_pairing: pair area minima with maxima exactly as SimVascular's reference does.
        probes: output points, each (BranchId, distance from the branch's start [cm]): the branch
            is cut there, so that a segment ends at every probe and the 0D and 1D models have
            values at that place (``SegmentedTree.probe_end`` names the segment end;
            ``SegmentedTree.position_of`` finds the branch and distance of a point).
        extend_into_junctions: carry each branch on to the centre of its junctions (the fork
            of the centerlines), so that the vessels keep the junction region's length,
            volume and compliance (default; ``geometry.segments.extended_into_junctions``).
            False: the paper's point junctions at the region's border, which drop the region's
            compliance (on the Boileau aortic bifurcation 9 % of the vessels', 0.6-0.7 points of
            pressure error against 3D: docs/validation.md).
        timeout_s: give up on VMTK's centerline step after this many seconds [s] (it then runs in
            a child process, about 1 s to start; ``geometry.vmtk_child``) with an InputError
            naming the surface; None runs it in this process, unbounded.
    Boundary conditions (files; docs/boundary-conditions.md):
        bc: rom2fmu's JSON/YAML boundary-condition file.
        inflow, rcrt, resistance, coronary: SimVascular's ``.flow``, ``rcrt.dat``,
            ``resistance.dat``, ``cort.dat``, in the model's unit system (``units``).
        flow_unit: the unit of the ``inflow`` file when it is not the model's length^3/s:
            "mL/s", "mm3/s", "m3/s" or "L/min".
        default_outlets: "RCR" or "RESISTANCE" fills caps without a condition (and a missing
            inflow) with documented defaults; None requires every condition.
        target_pressure_mmHg: mean pressure the default outlets are sized for [mmHg].
        cardiac_output_l_min: mean of the default inflow when none is given [L/min]; None sizes
            it from the inlet's area (``network.build.inflow_sizing``, 20 cm/s mean velocity).
    Blood, wall and time:
        density: blood density [g/cm^3]; viscosity: blood viscosity [P].
        material: wall law, one of ``network.build.builders.MATERIAL_KINDS``; k1 [dyn/cm^2],
            k2 [1/cm], k3 [dyn/cm^2] of Olufsen's law; ehr: constant Eh/r [dyn/cm^2].
        branch_ehr: (BranchId, Eh/r [dyn/cm^2]) pairs: those branches' own constant wall
            (material linear or small_displacement; the others take ehr).
        velocity_profile: the 1D model's velocity-profile exponent zeta (2: Poiseuille; the
            Boileau benchmark's 9): momentum correction 1 + 1/(1 + zeta), friction
            2 pi nu (zeta + 2). The 0D vessels keep Poiseuille's resistance.
        cycles: cardiac cycles to simulate (None: 10 for 0D, 5 for 1D).
        steps_per_cycle: 0D time points per cycle.
        elements_per_cm: 1D finite elements per cm (at least 5 per segment).
    """

    units: str | None = None
    inlet: str | int | None = None
    faces: PathLike | None = None
    segments: int | None = None
    reference_pairing: bool = False
    probes: tuple[tuple[int, float], ...] = ()
    extend_into_junctions: bool = True
    timeout_s: float | None = None
    bc: PathLike | None = None
    inflow: PathLike | None = None
    rcrt: PathLike | None = None
    resistance: PathLike | None = None
    coronary: PathLike | None = None
    flow_unit: str | None = None
    default_outlets: str | None = None
    target_pressure_mmHg: float = 90.0
    cardiac_output_l_min: float | None = None
    density: float = physics.BLOOD_DENSITY
    viscosity: float = physics.BLOOD_VISCOSITY
    material: str = "olufsen"
    k1: float = 1.0e7
    k2: float = -20.0
    k3: float = 1.0e7
    ehr: float = 1.0e6
    branch_ehr: tuple[tuple[int, float], ...] = ()
    velocity_profile: float = 2.0
    cycles: int | None = None
    steps_per_cycle: int = 1000
    elements_per_cm: float = 10.0

    def __post_init__(self) -> None:
        """The options no stage checks later: ``cycles`` (a 0 must not mean the default) and
        ``timeout_s``; the others are checked where they are used, with their context."""
        if self.cycles is not None and (isinstance(self.cycles, bool) or not isinstance(self.cycles, numbers.Integral)
                                        or self.cycles < 1):
            raise InputError(f"cycles={self.cycles!r}: must be a whole number of cardiac cycles, at least 1; "
                             "leave it out for the default (10 for 0D, 5 for 1D)", option="cycles")
        if self.timeout_s is not None:
            try:
                ok = not isinstance(self.timeout_s, bool) and math.isfinite(self.timeout_s) and self.timeout_s > 0
            except TypeError:
                ok = False
            if not ok:
                raise InputError(f"timeout_s={self.timeout_s!r}: must be a positive number of seconds; leave it out "
                                 "for no limit", option="timeout_s")


def build_options(options: BuildOptions | None = None, **overrides: Any) -> BuildOptions:
    """``options`` (default ``BuildOptions()``) with the keyword ``overrides`` replaced.

    Raises ``InputError`` for a keyword that is not an option, naming the nearest one.
    """
    base = options or BuildOptions()
    names = {f.name for f in dataclasses.fields(BuildOptions)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        import difflib  # noqa: PLC0415 - only on this error path

        hints = [difflib.get_close_matches(k, names, n=1) for k in unknown]
        said = ", ".join(f"{k}" + (f" (did you mean {h[0]}?)" if h else "") for k, h in zip(unknown, hints))
        raise InputError(f"unknown build option {said}; the options are the fields of rom2fmu.BuildOptions",
                         option=unknown[0])
    return dataclasses.replace(base, **overrides) if overrides else base


def _source_name(source: object) -> str:
    """How messages and the built model name their input."""
    if isinstance(source, (str, os.PathLike)):
        return str(source)
    return str(getattr(source, "source", "") or f"<{type(source).__name__}>")


def build_centerline(surface: SurfaceInput | LabelledCenterline, *, options: BuildOptions | None = None,
                     progress: Progress | None = None, **overrides: Any) -> LabelledCenterline:
    """The labelled centerline [cm] of a surface: caps, inlet, VMTK centerlines, sections, labels.

    ``surface``: a ``.vtp``/``.stl``/``.vtk`` surface file, a labelled centerline ``.vtp`` (read
    as it is), a ``vtkPolyData`` surface in ``options.units``, a ``TriSurface`` (in cm, e.g.
    ``geometry.idealized.demo_surface()``), or a ``LabelledCenterline`` (returned unchanged).
    """
    return _centerline(surface, build_options(options, **overrides), progress or Progress.silent())


def _centerline(surface: SurfaceInput | LabelledCenterline, opts: BuildOptions,
                progress: Progress) -> LabelledCenterline:
    """The labelled centerline, its ``source_unit`` the unit of the input (given or inferred):
    the unit system of the model's SimVascular boundary-condition files."""
    from rom2fmu.geometry.centerline_data import LabelledCenterline  # noqa: PLC0415 - vtk/vmtk load here
    from rom2fmu.geometry.surface import TriSurface  # noqa: PLC0415

    if isinstance(surface, LabelledCenterline):
        return surface
    if isinstance(surface, TriSurface):
        from rom2fmu.geometry.pipeline import centerline_from_trisurface  # noqa: PLC0415

        cl, report = centerline_from_trisurface(surface, inlet=opts.inlet, units=opts.units or "cm", progress=progress,
                                                timeout_s=opts.timeout_s)
    elif isinstance(surface, (str, os.PathLike)):
        from rom2fmu.geometry import centerline_io  # noqa: PLC0415

        if centerline_io.is_labelled_centerline(surface):
            return _read_centerline(surface, opts)
        from rom2fmu.geometry.pipeline import centerline_from_surface  # noqa: PLC0415

        cl, report = centerline_from_surface(surface, units=opts.units, inlet=opts.inlet,
                                             faces_mdl=opts.faces, progress=progress, timeout_s=opts.timeout_s)
    else:
        from rom2fmu.geometry.pipeline import centerline_from_polydata  # noqa: PLC0415

        cl, report = centerline_from_polydata(surface, units=opts.units, inlet=opts.inlet,
                                              faces_mdl=opts.faces, progress=progress, timeout_s=opts.timeout_s)
    for line in (report.units_line, report.faces_from):
        if line:
            log.info("%s", line)
    log.info("%s: caps %s (%s); inlet %s: %s", _source_name(surface), ", ".join(report.cap_names),
             report.caps_found_by, report.inlet, report.inlet_reason)
    for warning in report.warnings:
        log.warning("%s", warning)
    return dataclasses.replace(cl, source_unit=report.units or opts.units or "cm")


def _read_centerline(path: PathLike, opts: BuildOptions) -> LabelledCenterline:
    """A labelled centerline file, in the unit given or the one its end points imply."""
    from rom2fmu.geometry import centerline_io  # noqa: PLC0415

    unit, warnings = centerline_io.centerline_length_unit(path, opts.units)
    log.info("%s", unit.line)
    for warning in warnings:
        log.warning("%s", warning)
    cl = centerline_io.read_labelled_centerline(path, units=unit.name)
    if opts.inlet is not None and str(opts.inlet) != cl.inlet:
        raise InputError(f"{path}: inlet={opts.inlet}: a labelled centerline fixes its inlet "
                         f"({cl.inlet}, the start of branch 0); drop inlet= or build from the surface", option="inlet")
    log.info("%s: labelled centerline, caps %s, inlet %s", path, ", ".join(cl.caps), cl.inlet)
    return dataclasses.replace(cl, source_unit=unit.name)


def build_tree(source: SurfaceInput | LabelledCenterline | SegmentedTree, *,
               options: BuildOptions | None = None, progress: Progress | None = None,
               **overrides: Any) -> SegmentedTree:
    """Branches cut into segments [cm]: at detected stenoses, or ``segments`` pwlf pieces each,
    and at the ``probes``."""
    from rom2fmu.geometry.segments import SegmentedTree, segment_centerline  # noqa: PLC0415

    if isinstance(source, SegmentedTree):
        return source
    opts = build_options(options, **overrides)
    progress = progress or Progress.silent()
    cl = _centerline(source, opts, progress)
    n = opts.segments
    progress.stage(f"segments ({f'pwlf, {n} per branch' if n else 'stenosis detection'})")
    tree = segment_centerline(cl, n, reference_pairing=opts.reference_pairing, progress=progress,
                              probes=tuple(opts.probes), extend_into_junctions=opts.extend_into_junctions)
    progress.done()
    return tree


def _conditions(tree: SegmentedTree, opts: BuildOptions):
    """The boundary conditions the options name (SimVascular's files in the model's unit system:
    ``units`` when given, else the tree's ``source_unit``), checked against the tree's caps and
    completed with the defaults when ``default_outlets`` is set."""
    from rom2fmu.network.build.conditions import gather_conditions  # noqa: PLC0415
    from rom2fmu.network.build.outlet_defaults import OutletDefaults, complete_conditions  # noqa: PLC0415

    bcs = gather_conditions(bc=opts.bc, inflow=opts.inflow, rcrt=opts.rcrt, resistance=opts.resistance,
                            coronary=opts.coronary, length_unit=opts.units or tree.source_unit,
                            flow_unit=opts.flow_unit)
    defaults = None
    if opts.default_outlets:
        output = opts.cardiac_output_l_min
        if output is None and bcs.inflow is None:
            from rom2fmu.network.build.inflow_sizing import MEAN_INLET_VELOCITY_CM_S, physiological_mean_inflow_ml_s  # noqa: PLC0415

            area = tree.cap_area_cm2(tree.inlet)
            output = physiological_mean_inflow_ml_s(area) / physics.ML_PER_S_PER_L_PER_MIN
            log.info("default inflow sized to the inlet: %.4g mL/s mean (%g cm/s through %.4g cm^2 of %s); "
                     "cardiac_output_l_min= overrides it", output * physics.ML_PER_S_PER_L_PER_MIN,
                     MEAN_INLET_VELOCITY_CM_S, area, tree.inlet)
        defaults = OutletDefaults(kind=opts.default_outlets, mean_pressure_mmHg=opts.target_pressure_mmHg,
                                  cardiac_output_l_min=5.0 if output is None else output)
    complete_conditions(bcs, tree.inlet, {c: tree.cap_area_cm2(c) for c in tree.outlets}, defaults)
    for note in bcs.notes:
        log.info("%s", note)
    return bcs


def _blood_and_wall(opts: BuildOptions):
    from rom2fmu.network.build.builders import Blood, Material  # noqa: PLC0415

    return Blood(opts.density, opts.viscosity), Material(opts.material, opts.k1, opts.k2, opts.k3, opts.ehr,
                                                         tuple((int(b), float(v)) for b, v in opts.branch_ehr))


def _model_name(source: object) -> str:
    return Path(source).stem if isinstance(source, (str, os.PathLike)) else "rom2fmu"


def build_network(source: SurfaceInput | LabelledCenterline | SegmentedTree, *,
                  options: BuildOptions | None = None, progress: Progress | None = None,
                  **overrides: Any) -> Network:
    """The 0D svZeroDSolver network (CGS) of a surface, centerline or segmented tree.

    Vessels ``branch{B}_seg{s}``, junctions ``J{k}``, the inflow ``INFLOW`` and one outlet
    condition per cap, named after the cap (``network/build/builders.py`` states the element formulas).
    """
    from rom2fmu.network.build.builders import zerod_network  # noqa: PLC0415
    from rom2fmu.network.svzerod_json import network_from_dict  # noqa: PLC0415

    opts = build_options(options, **overrides)
    tree = build_tree(source, options=opts, progress=progress)
    bcs = _conditions(tree, opts)
    blood, material = _blood_and_wall(opts)
    data = zerod_network(tree, bcs, blood=blood, material=material, cycles=opts.cycles or 10,
                         steps_per_cycle=opts.steps_per_cycle, model_name=_model_name(source),
                         source=_source_name(source))
    return network_from_dict(data, source=_source_name(source))


def build_oned(source: SurfaceInput | LabelledCenterline | SegmentedTree, *,
               options: BuildOptions | None = None, progress: Progress | None = None,
               **overrides: Any) -> OneDModel:
    """The 1D model (an svOneDSolver deck as data, CGS) of a surface, centerline or segmented tree;
    ``rom2fmu.oned.write_deck`` writes it, ``rom2fmu.oned.solve`` solves it."""
    from rom2fmu.network.build.oned_builder import oned_model  # noqa: PLC0415

    opts = build_options(options, **overrides)
    tree = build_tree(source, options=opts, progress=progress)
    bcs = _conditions(tree, opts)
    blood, material = _blood_and_wall(opts)
    return oned_model(tree, bcs, blood=blood, material=material, elements_per_cm=opts.elements_per_cm,
                      cycles=opts.cycles or 5, zeta=opts.velocity_profile, model_name=_model_name(source),
                      source=_source_name(source))


def load_network(path: PathLike) -> Network:
    """An svZeroDSolver JSON network file, validated (``InputError`` naming the key and the fix)."""
    from rom2fmu.network.svzerod_json import load_network as load  # noqa: PLC0415

    return load(path)


def as_network(network: Network | dict[str, Any] | PathLike) -> Network:
    """A ``Network`` from a ``Network``, an svZeroDSolver dict or a JSON path."""
    from rom2fmu.network.model import Network  # noqa: PLC0415
    from rom2fmu.network.svzerod_json import network_from_dict  # noqa: PLC0415

    if isinstance(network, Network):
        return network
    if isinstance(network, dict):
        return network_from_dict(network)
    return load_network(network)


#: seconds a 0D time step costs, whatever the size (Newton's bookkeeping, the output row): a
#: measured 74 us on the numpy path and 31 us compiled, for a one-vessel tree
SECONDS_PER_STEP = 1e-4
#: seconds per block and time step on top (measured 0.6 us compiled, 1.8 us numpy, on 64 blocks)
SECONDS_PER_BLOCK_STEP = 1e-6
#: estimated run time [s] past which a simulation needs ``force``: an hour
WORK_LIMIT_S = 3600.0


def _check_work(net: Network, where: str) -> None:
    """Refuse a run that would take hours before it starts, with the estimate and the fix."""
    sim = net.simulation_parameters
    if sim.coupled_simulation:
        steps = float(sim.number_of_time_pts or 0)
    else:
        steps = float(sim.number_of_cardiac_cycles or 0) * float(sim.number_of_time_pts_per_cardiac_cycle or 0)
    blocks = (len(net.vessels) + len(net.junctions) + len(net.boundary_conditions) + len(net.chambers)
              + len(net.valves) + 1)
    seconds = steps * (SECONDS_PER_STEP + blocks * SECONDS_PER_BLOCK_STEP)
    if seconds > WORK_LIMIT_S:
        raise InputError(f"{where}: simulation_parameters: {steps:.3g} time steps of {blocks} blocks would take "
                         f"about {seconds / 3600:.2g} h (limit {WORK_LIMIT_S / 3600:g} h); lower "
                         "number_of_cardiac_cycles or number_of_time_pts_per_cardiac_cycle, or give force=True to "
                         "run it anyway", option="force")


def simulate(network: Network | dict[str, Any] | PathLike, progress: Progress | None = None, *,
             force: bool = False, backend: str | None = None) -> ResultTable:
    """Simulate a 0D network as svZeroDSolver does; the table it writes (vessel- or variable-based,
    as the network's output options say). A Newton iteration that does not converge raises
    ``InputError`` naming the network and the block. A result of a network built by rom2fmu that
    is implausible for a human circulation (``rom2fmu.plausibility``: inlet velocity, inlet
    pressures, negative cap pressures, flow split) is logged as a warning naming the likely cause.
    A run estimated at over an hour (``WORK_LIMIT_S``: ``SECONDS_PER_STEP`` plus
    ``SECONDS_PER_BLOCK_STEP`` per block, each time step) is refused unless ``force``.
    ``backend``: the Newton step compiled with numba ("numba") or in numpy ("numpy"); None
    chooses (``rom2fmu.solver.compiled.backend_for``; the ``ROM2FMU_SOLVER`` variable overrides).
    """
    from rom2fmu.solver.generalized_alpha import NewtonDivergence  # noqa: PLC0415
    from rom2fmu.solver.simulate import simulate_network  # noqa: PLC0415

    from rom2fmu.plausibility import check_network_result  # noqa: PLC0415

    net = as_network(network)
    where = network if isinstance(network, (str, os.PathLike)) else "network"
    if not force:
        _check_work(net, str(where))
    try:
        table = simulate_network(net, progress=progress, backend=backend)
    except NewtonDivergence as err:
        raise InputError(f"{where}: {err}") from None
    for finding in check_network_result(net, table):
        log.warning("implausible result: %s", finding.message)
    return table


#: ``outlets`` of :func:`export_fmu`
FMU_OUTLETS = ("internal", "external")


def export_fmu(network: Network | dict[str, Any] | PathLike, path: PathLike, *, inlet_pressure: bool = False,
               outlets: str = "internal", input_extrapolation: bool = True, source: str | None = None,
               progress: Progress | None = None) -> Path:
    """Write the FMI 2.0 co-simulation FMU of a 0D network to ``path`` (``.fmu``, atomically).

    ``inlet_pressure``: the inlet is driven by pressure (input ``P_in``, output ``Q_in``) instead
    of flow. ``outlets`` "external": every outlet becomes a port (input ``P_<cap>``, output
    ``Q_<cap>``) without its own condition. ``input_extrapolation`` (default): inputs a master sets
    without derivatives are extrapolated from their last two communication points (masters such
    as ``fmpy simulate --input-file``); False holds them over a step (the FMU's fixed parameter of
    that name, which a master may also set).
    Returns the written path.
    """
    from rom2fmu.fmu.export import build_fmu  # noqa: PLC0415

    if outlets not in FMU_OUTLETS:
        raise InputError(f"outlets={outlets!r} unknown; use one of {', '.join(FMU_OUTLETS)}", option="outlets")
    net = as_network(network)
    name = source or (Path(network).name if isinstance(network, (str, os.PathLike)) else "network")
    built = build_fmu(net, path, source=name, inlet_pressure=inlet_pressure,
                      outlets_external=outlets == "external", input_extrapolation=input_extrapolation,
                      progress=progress)
    log.info("FMU %s written to %s%s; `rom2fmu info %s` lists its variables", built.model_identifier, built.path,
             "" if built.loader_compiled else " (no C compiler: Python hosts only, no input derivatives)",
             built.path)
    return Path(built.path)
