"""Surface to labelled centerline: the surface stages of the pipeline, one call.

read -> caps -> length unit (given or inferred, ``units``) and conversion to cm -> inlet ->
VMTK centerlines merged and smoothed -> sections (slicing) with the junction criteria ->
branch/junction labelling -> ``LabelledCenterline``.

The surface is converted to cm and moved to the origin before VMTK runs and the centerline is
moved back after: VMTK's tolerances are absolute (tuned for models of a few cm), and a
surface far from the origin (the demo shifted by 1e8 cm) makes its Delaunay step spin for
minutes.
"""
from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rom2fmu.errors import InputError
from rom2fmu.geometry.branches import chain_of_points, colour_surface, edge_chain, junction_mask, label_tree
from rom2fmu.geometry.caps import CappedSurface, cap_sizes, find_caps
from rom2fmu.geometry.centerline_data import LabelledCenterline
from rom2fmu.geometry.centerlines import CenterlineTree, compute_centerline_tree
from rom2fmu.geometry.sections import merged_with_neighbour, slice_sections
from rom2fmu.geometry.surface import TriSurface, read_surface, surface_in_memory
from rom2fmu.geometry.units import LengthUnit, given_length_unit, infer_length_unit
from rom2fmu.progress import Progress

if TYPE_CHECKING:
    import vtk

# Cap points are moved this fraction of the cap radius into the vessel before slicing,
# so that the plane does not coincide with the flat cap.
CAP_INSET_RADII = 0.02


@dataclass
class PipelineReport:
    """What the surface stages did: wall and CPU (this process) seconds per stage, the inlet
    and why, warnings, caps, the length unit and where the face names came from.

    ``units_line`` is the one line to show the user about the unit (``units: mm, inferred
    from the geometry (...)``); ``faces_from`` says which face-name file was used, if any.
    """

    timings_s: dict[str, float] = field(default_factory=dict)
    cpu_s: dict[str, float] = field(default_factory=dict)
    inlet: str = ""
    inlet_reason: str = ""
    warnings: list[str] = field(default_factory=list)
    cap_names: list[str] = field(default_factory=list)
    caps_found_by: str = ""
    units: str = ""
    units_line: str = ""
    faces_from: str = ""

    @property
    def total_s(self) -> float:
        return float(sum(self.timings_s.values()))


class _Stages:
    """Times the stages and shows them on the progress display."""

    def __init__(self, report: PipelineReport, progress: Progress) -> None:
        self.report, self.progress, self._name, self._t0, self._c0 = report, progress, "", 0.0, 0.0

    def start(self, name: str, label: str) -> None:
        self.stop()
        self._name, self._t0, self._c0 = name, time.perf_counter(), time.process_time()
        self.progress.stage(label)

    def stop(self) -> None:
        if self._name:
            self.report.timings_s[self._name] = time.perf_counter() - self._t0
            self.report.cpu_s[self._name] = time.process_time() - self._c0
            self._name = ""
        self.progress.done()


def choose_inlet(capped: CappedSurface, inlet: str | int | None) -> tuple[str, str]:
    """The inlet cap's name and why it was chosen (by name, by face id, or the largest cap)."""
    names = [c.name for c in capped.caps]
    if inlet is None:
        big = max(capped.caps, key=lambda c: c.area_cm2)
        return big.name, f"largest cap ({big.area_cm2:.3g} cm^2); give inlet= to choose another"
    text = str(inlet)
    if text in names:
        return text, "named by inlet="
    if text.isdigit():
        by_id = [c for c in capped.caps if c.face_id == int(text)]
        if by_id:
            return by_id[0].name, f"face id {text} given by inlet="
    raise InputError(f"{capped.surface.source}: inlet={text!r} is not a cap; caps are {', '.join(names)}")


def labelled_centerline_from_tree(tree: CenterlineTree, capped: CappedSurface, stages: _Stages,
                                  progress: Progress) -> LabelledCenterline:
    """Sections, junction criteria and labels for a smoothed centerline tree."""
    surface = capped.surface
    chain, _ = chain_of_points(tree)
    colour = colour_surface(surface.points_cm, tree, chain)
    centres = tree.points_cm.copy()
    caps = {c.name: c for c in capped.caps}
    for name, idx in tree.caps.items():
        centres[idx] = tree.points_cm[idx] - caps[name].normal * CAP_INSET_RADII * caps[name].radius_cm
    sections = slice_sections(
        surface, centres, tree.tangent, tree.misr_cm, point_colour=colour,
        centerline_edges=tree.edges, centerline_chain=edge_chain(tree, chain), progress=progress,
    )
    stages.start("labelling", "labelling branches and junctions")
    labels = label_tree(tree, junction_mask(tree, sections.n_colours, sections.n_chains))
    merged = merged_with_neighbour(sections.area_cm2, tree.misr_cm, labels.branch_id >= 0)
    area = np.where(merged, np.pi * tree.misr_cm**2, sections.area_cm2)
    return LabelledCenterline(
        points_cm=tree.points_cm,
        edges=tree.edges,
        branch_id=labels.branch_id,
        bifurcation_id=labels.bifurcation_id,
        path_cm=labels.path_cm,
        global_node_id=np.arange(tree.n_points),
        centerline_id=tree.centerline_id,
        area_cm2=area,
        misr_cm=tree.misr_cm,
        area_from_misr=sections.from_misr | merged,
        caps=dict(tree.caps),
        inlet=tree.inlet,
    )


def centerline_from_capped(capped: CappedSurface, *, inlet: str | int | None = None,
                           progress: Progress | None = None, report: PipelineReport | None = None,
                           timeout_s: float | None = None) -> tuple[LabelledCenterline, PipelineReport]:
    """The stages after the caps (``capped`` in cm): inlet, centerlines, sections, labelling.

    The work is done on a copy moved to the origin (its bounding-box centre at 0); the
    centerline is moved back. ``timeout_s``: VMTK runs in a child process given up on after
    that many seconds (``InputError``); None: in this process, unbounded.
    """
    progress = progress or Progress.silent()
    report = report or PipelineReport()
    stages = _Stages(report, progress)
    report.inlet, report.inlet_reason = choose_inlet(capped, inlet)
    report.cap_names = [c.name for c in capped.caps]
    report.caps_found_by = capped.how
    pts = capped.surface.points_cm
    origin = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    centred = capped.moved(origin, 1.0)
    stages.start("centerlines", "centerlines (VMTK)")
    tree = compute_centerline_tree(centred, report.inlet, progress, timeout_s)
    stages.start("sections", "cross-sections")
    cl = labelled_centerline_from_tree(tree, centred, stages, progress)
    cl = dataclasses.replace(cl, points_cm=cl.points_cm + origin)
    stages.stop()
    n_flagged = int(cl.area_from_misr.sum())
    if n_flagged:
        report.warnings.append(
            f"{capped.surface.source}: slicing failed at {n_flagged} of {cl.n_points} centerline points "
            "(no closed contour, or one that also cut a neighbouring lumen); their area is pi * MISR^2 "
            "(flagged in CenterlineSectionFromMISR)"
        )
    return cl, report


def centerline_from_surface(
    path: str | os.PathLike[str],
    *,
    units: str | None = None,
    inlet: str | int | None = None,
    faces_mdl: str | os.PathLike[str] | None = None,
    progress: Progress | None = None,
    timeout_s: float | None = None,
) -> tuple[LabelledCenterline, PipelineReport]:
    """Labelled centerline (cm) of a vascular surface, and a report of what was done.

    Args:
        path: .vtp (with or without ``ModelFaceID``), .stl or legacy .vtk surface.
        units: unit of the surface coordinates (m, cm, mm, um), converted to cm once; None
            infers it from the sizes of the caps (``units.infer_length_unit``: the report's
            ``units_line`` says what was inferred; ambiguous sizes raise InputError).
        inlet: inlet cap name or face id; default the largest cap (the report says so).
        faces_mdl: SimVascular .mdl, legacy .facenames or ``ModelFaceID,name,type`` CSV with
            face names; default: one found beside the surface (the report's ``faces_from``).
        progress: progress display for the long stages.
        timeout_s: give up on VMTK after this many seconds (``centerline_from_capped``).
    """
    progress = progress or Progress.silent()
    report = PipelineReport()
    stages = _Stages(report, progress)
    stages.start("read", f"reading {Path(path).name}")
    surface: TriSurface = read_surface(path, units=None, faces=faces_mdl)
    stages.stop()
    return centerline_from_trisurface(surface, inlet=inlet, units=units, progress=progress, report=report,
                                      timeout_s=timeout_s)


def capped_in_cm(surface: TriSurface, units: str | None) -> tuple[CappedSurface, LengthUnit, list[str]]:
    """Caps of ``surface`` (coordinates in ``units``; None: to be inferred), then everything in
    cm: the capped surface, the unit decision and warnings about the unit."""
    surface = dataclasses.replace(surface, unit=units or "file units")
    capped = find_caps(surface)
    sizes = cap_sizes(capped)
    if units is None:
        unit, warnings = infer_length_unit(sizes, surface.source), []
    else:
        unit, warnings = given_length_unit(units, sizes, surface.source)
    return capped.moved(np.zeros(3), unit.to_cm), unit, warnings


def centerline_from_trisurface(
    surface: TriSurface,
    *,
    inlet: str | int | None = None,
    units: str | None = "cm",
    progress: Progress | None = None,
    report: PipelineReport | None = None,
    timeout_s: float | None = None,
) -> tuple[LabelledCenterline, PipelineReport]:
    """Labelled centerline of a surface already in memory (e.g. ``idealized.demo_surface()``,
    in cm) whose coordinates are in ``units`` (None: inferred, as ``centerline_from_surface``)."""
    progress = progress or Progress.silent()
    report = report or PipelineReport()
    report.warnings.extend(surface.warnings)
    report.faces_from = surface.faces_from
    stages = _Stages(report, progress)
    stages.start("caps", "finding caps")
    capped, unit, warnings = capped_in_cm(surface, units)
    report.units, report.units_line = unit.name, unit.line
    report.warnings.extend(warnings)
    stages.stop()
    try:
        return centerline_from_capped(capped, inlet=inlet, progress=progress, report=report, timeout_s=timeout_s)
    except InputError as err:
        if not warnings:
            raise
        # a later failure (VMTK finding no centerline, ...) is most likely the unit's fault: say so
        raise InputError(f"{err}; but first check the unit: {warnings[0]}") from None


def centerline_from_polydata(
    poly: vtk.vtkPolyData,
    *,
    units: str | None = None,
    inlet: str | int | None = None,
    faces_mdl: str | os.PathLike[str] | None = None,
    progress: Progress | None = None,
    timeout_s: float | None = None,
) -> tuple[LabelledCenterline, PipelineReport]:
    """Labelled centerline (cm) of a surface given as a ``vtkPolyData`` whose coordinates are in
    ``units`` (None: inferred); otherwise as ``centerline_from_surface``."""
    surface = surface_in_memory(poly, units=None, faces=faces_mdl)
    return centerline_from_trisurface(surface, inlet=inlet, units=units, progress=progress, timeout_s=timeout_s)


def cap_centroids(
    path: str | os.PathLike[str],
    *,
    units: str | None = "cm",
    faces_mdl: str | os.PathLike[str] | None = None,
) -> dict[str, np.ndarray]:
    """Cap name -> centroid [cm] of a surface's caps: names the end points of a centerline read
    from SimVascular's file (``read_labelled_centerline(..., cap_centroids=...)``); ``units``
    as in ``centerline_from_surface``."""
    capped, _, _ = capped_in_cm(read_surface(path, units=None, faces=faces_mdl), units)
    return {c.name: c.centroid_cm for c in capped.caps}
