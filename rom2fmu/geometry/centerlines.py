"""Centerlines: VMTK's per-outlet centerlines, merged into one tree and smoothed.

Seeds and settings follow SimVascular's ROM pipeline (see ../shared/docs/rom-pipeline.md
section 2): the seed of a cap is the surface point nearest the cap centroid, the source is
the inlet, the targets are the outlets; ``vtkvmtkPolyDataCenterlines`` with the radius
array ``MaximumInscribedSphereRadius``, cost 1/R, end points appended, no Voronoi
simplification and no resampling.

VMTK's centerlines towards different outlets share identical points up to where they part
(they are backtraced through the same Voronoi diagram), so the merge is a walk along each
centerline while it stays on the tree, then a new branch from there. Backtracing makes the
centerlines a shortest-path tree, so vessel loops never show up here: the surface check
(``surface.check_topology``, genus) rejects them before.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import vtk
from scipy.spatial import cKDTree
from vtk.util.numpy_support import vtk_to_numpy

from rom2fmu.errors import InputError
from rom2fmu.geometry.caps import CappedSurface
from rom2fmu.geometry.centerline_io import silence_vtk_messages
from rom2fmu.geometry.surface import to_polydata
from rom2fmu.progress import Progress

RADIUS_ARRAY = "MaximumInscribedSphereRadius"
# Two centerline points closer than this fraction of the local MISR are the same point.
SAME_POINT_FRACTION = 1e-3
# Centerline points closer than this fraction of the MISR to the previous kept point are
# dropped: VMTK's backtracing on smooth (e.g. idealized) surfaces gives points 1/100 of a
# radius apart, which only slows slicing down.
MIN_SPACING_MISR = 0.05
# Smoothing: passes of the (1/4, 1/2, 1/4) moving average in the interior of each chain.
SMOOTHING_PASSES = 4
# Within this many cap radii of a cap the centerline is pulled onto the cap's normal line.
CAP_STRAIGHTENING_RADII = 2.0


@dataclass
class CenterlineTree:
    """The merged centerline tree [cm], points in topological order (parent before child).

    Attributes:
        points_cm: (n, 3) coordinates [cm].
        parent: (n,) index of the upstream neighbour; -1 at the inlet (point 0).
        misr_cm: (n,) maximum inscribed sphere radius [cm].
        centerline_id: (n, k) 1 where the centerline to outlet ``outlets[j]`` passes.
        outlets: the outlet cap names, one per source centerline.
        caps: cap name -> point index (the inlet is point 0).
        inlet: the inlet cap name.
        tangent: (n, 3) unit tangents pointing downstream.
    """

    points_cm: np.ndarray
    parent: np.ndarray
    misr_cm: np.ndarray
    centerline_id: np.ndarray
    outlets: list[str]
    caps: dict[str, int]
    inlet: str
    tangent: np.ndarray | None = None

    @property
    def n_points(self) -> int:
        return int(len(self.points_cm))

    @property
    def edges(self) -> np.ndarray:
        child = np.flatnonzero(self.parent >= 0)
        return np.column_stack([self.parent[child], child])

    def n_children(self) -> np.ndarray:
        return np.bincount(self.parent[self.parent >= 0], minlength=self.n_points)

    def arc_length_cm(self) -> np.ndarray:
        """Distance from the inlet along the tree [cm]."""
        s = np.zeros(self.n_points)
        step = np.zeros(self.n_points)
        child = np.flatnonzero(self.parent >= 0)
        step[child] = np.linalg.norm(self.points_cm[child] - self.points_cm[self.parent[child]], axis=1)
        for i in child:  # topological order: parent already done
            s[i] = s[self.parent[i]] + step[i]
        return s

    def chains(self) -> list[np.ndarray]:
        """Maximal unbranched runs: each starts at the inlet or a bifurcation point (included)
        and ends at a cap or the next bifurcation point (included)."""
        kids = [[] for _ in range(self.n_points)]
        for i in np.flatnonzero(self.parent >= 0):
            kids[self.parent[i]].append(int(i))
        out = []
        starts = [(0, k) for k in kids[0]]
        while starts:
            start, nxt = starts.pop()
            run = [start, nxt]
            while len(kids[run[-1]]) == 1:
                run.append(kids[run[-1]][0])
            out.append(np.array(run))
            starts.extend((run[-1], k) for k in kids[run[-1]])
        return out


def seed_ids(capped: CappedSurface) -> dict[str, int]:
    """Cap name -> id of the surface point nearest the cap centroid (the VMTK seed)."""
    tree = cKDTree(capped.surface.points_cm)
    return {c.name: int(tree.query(c.centroid_cm)[1]) for c in capped.caps}


def vmtk_centerlines(capped: CappedSurface, inlet: str, timeout_s: float | None = None) -> vtk.vtkPolyData:
    """Run ``vtkvmtkPolyDataCenterlines`` from the inlet seed to every outlet seed.

    ``timeout_s``: run it in a child process (``vmtk_child``) and give up after that many
    seconds with an ``InputError`` naming the surface; None runs it in this process, unbounded.
    """
    seeds = seed_ids(capped)
    targets = [seeds[c.name] for c in capped.caps if c.name != inlet]
    if timeout_s is not None:
        from rom2fmu.geometry.vmtk_child import centerlines_in_child  # noqa: PLC0415 - only with a time limit

        return centerlines_in_child(capped.surface, seeds[inlet], targets, timeout_s)
    return run_centerline_filter(to_polydata(capped.surface), seeds[inlet], targets)


def run_centerline_filter(surface: vtk.vtkPolyData, source_id: int, target_ids: list[int]) -> vtk.vtkPolyData:
    """``vtkvmtkPolyDataCenterlines`` on ``surface`` (cm) from point ``source_id`` to each of
    ``target_ids``, with SimVascular's settings (module docstring)."""
    from vmtk import vtkvmtkComputationalGeometryPython as vmtkcg

    silence_vtk_messages()
    source, targets = vtk.vtkIdList(), vtk.vtkIdList()
    source.InsertNextId(int(source_id))
    for t in target_ids:
        targets.InsertNextId(int(t))
    filt = vmtkcg.vtkvmtkPolyDataCenterlines()
    filt.SetInputData(surface)
    filt.SetSourceSeedIds(source)
    filt.SetTargetSeedIds(targets)
    filt.SetRadiusArrayName(RADIUS_ARRAY)
    filt.SetCostFunction("1/R")
    filt.SetFlipNormals(0)
    filt.SetAppendEndPointsToCenterlines(1)
    filt.SetSimplifyVoronoi(0)
    filt.SetCenterlineResampling(0)
    filt.Update()
    return filt.GetOutput()


def _polylines(poly: vtk.vtkPolyData) -> list[np.ndarray]:
    lines = poly.GetLines()
    offsets = vtk_to_numpy(lines.GetOffsetsArray()).astype(np.int64)
    conn = vtk_to_numpy(lines.GetConnectivityArray()).astype(np.int64)
    return [conn[a:b] for a, b in zip(offsets[:-1], offsets[1:])]


def merge_centerlines(poly: vtk.vtkPolyData, capped: CappedSurface, inlet: str) -> CenterlineTree:
    """Merge VMTK's per-outlet polylines into one tree, naming each end after its cap."""
    outlets = [c.name for c in capped.caps if c.name != inlet]
    lines = _polylines(poly)
    if len(lines) != len(outlets):
        raise InputError(
            f"{capped.surface.source}: VMTK found {len(lines)} centerlines for {len(outlets)} outlets; "
            "a cap is probably not connected to the inlet through the lumen: check the caps and the surface"
        )
    pts_all = vtk_to_numpy(poly.GetPoints().GetData()).astype(float)
    r_all = vtk_to_numpy(poly.GetPointData().GetArray(RADIUS_ARRAY)).astype(float)
    # which outlet does each polyline reach? the nearest cap to its last point
    cap_of = {c.name: c for c in capped.caps}
    ends = np.array([pts_all[line[-1]] for line in lines])
    cents = np.array([cap_of[o].centroid_cm for o in outlets])
    assign = np.argmin(np.linalg.norm(ends[:, None] - cents[None], axis=2), axis=0)
    if len(set(assign.tolist())) != len(outlets):
        raise InputError(f"{capped.surface.source}: centerline ends do not match the outlet caps one to one; "
                         "check that caps do not touch each other")
    for j, name in enumerate(outlets):
        gap = np.linalg.norm(ends[assign[j]] - cap_of[name].centroid_cm)
        if gap > 1.5 * cap_of[name].radius_cm:
            where = ", ".join(f"{x:.3g}" for x in ends[assign[j]])
            raise InputError(
                f"{capped.surface.source}: VMTK's centerline towards {name} stopped {gap:.3g} cm short of the cap, "
                f"at ({where}) cm; the surface is probably too coarse or degenerate there: remesh it and try again"
            )
    points: list[np.ndarray] = []
    radii: list[float] = []
    parent: list[int] = []
    members: list[list[int]] = []
    caps: dict[str, int] = {}
    tree: cKDTree | None = None
    for j, name in enumerate(outlets):
        line = lines[assign[j]]
        p, r = pts_all[line], r_all[line]
        start = 0
        attach = -1
        if points:
            arr = np.array(points)
            tree = cKDTree(arr)
            dist, near = tree.query(p)
            on_tree = dist <= SAME_POINT_FRACTION * np.maximum(r, 1e-12)
            start = int(np.argmin(on_tree)) if not on_tree.all() else len(p)
            if start == 0:
                raise InputError(f"{capped.surface.source}: the centerline to {name} does not start at the inlet; "
                                 "check the surface")
            attach = int(near[start - 1])
            k = attach
            while k >= 0:  # every point upstream of the attachment carries this centerline
                members[k].append(j)
                k = parent[k]
        for i in range(start, len(p)):
            points.append(p[i])
            radii.append(float(r[i]))
            parent.append(attach if i == start else len(points) - 2)
            members.append([j])
        caps[name] = len(points) - 1
    n = len(points)
    cid = np.zeros((n, len(outlets)), dtype=np.int64)
    for i, m in enumerate(members):
        cid[i, m] = 1
    caps = {inlet: 0, **caps}
    return CenterlineTree(np.array(points), np.array(parent), np.array(radii), cid, outlets, caps, inlet)


def thin_tree(tree: CenterlineTree) -> CenterlineTree:
    """Drop points closer than ``MIN_SPACING_MISR`` radii to the last kept one along each chain;
    chain ends (inlet, caps, bifurcation points) are always kept."""
    keep = np.zeros(tree.n_points, dtype=bool)
    pts = tree.points_cm
    for chain in tree.chains():
        keep[chain[0]] = keep[chain[-1]] = True
        last = pts[chain[0]]
        for i in chain[1:-1]:
            if np.linalg.norm(pts[i] - last) >= MIN_SPACING_MISR * tree.misr_cm[i]:
                keep[i] = True
                last = pts[i]
    kept_ancestor = np.arange(tree.n_points)
    for i in range(1, tree.n_points):  # topological order
        if not keep[i]:
            kept_ancestor[i] = kept_ancestor[tree.parent[i]]
    new_index = np.cumsum(keep) - 1
    old = np.flatnonzero(keep)
    parent = np.where(tree.parent[old] >= 0, new_index[kept_ancestor[np.maximum(tree.parent[old], 0)]], -1)
    caps = {name: int(new_index[i]) for name, i in tree.caps.items()}
    return CenterlineTree(pts[old], parent, tree.misr_cm[old], tree.centerline_id[old], tree.outlets, caps,
                          tree.inlet)


def smooth_tree(tree: CenterlineTree, capped: CappedSurface) -> CenterlineTree:
    """Smooth each chain (ends fixed) and straighten the ends onto their cap normals.

    Interior: a few passes of the (1/4, 1/2, 1/4) moving average, which removes the Voronoi
    diagram's jitter without shortening the chain noticeably. Within ``CAP_STRAIGHTENING_RADII``
    cap radii of a cap, the part of each point's offset from the cap centroid across the cap
    normal is removed (weighted from 1 at the cap to 0), so slices there are parallel to the cap.
    Also sets the downstream unit tangents.
    """
    pts = tree.points_cm.copy()
    for chain in tree.chains():
        if len(chain) < 3:
            continue
        c = pts[chain]
        for _ in range(SMOOTHING_PASSES):
            c[1:-1] = 0.25 * c[:-2] + 0.5 * c[1:-1] + 0.25 * c[2:]
        pts[chain] = c
    s = tree.arc_length_cm()
    caps = {c.name: c for c in capped.caps}
    children = [[] for _ in range(tree.n_points)]
    for i in np.flatnonzero(tree.parent >= 0):
        children[tree.parent[i]].append(int(i))
    for name, idx in tree.caps.items():
        cap = caps[name]
        reach = CAP_STRAIGHTENING_RADII * cap.radius_cm
        run, k = [], idx
        while k >= 0 and abs(s[k] - s[idx]) <= reach and (k == idx or len(children[k]) <= 1):
            run.append(k)
            k = tree.parent[k] if name != tree.inlet else (children[k][0] if len(children[k]) == 1 else -1)
        run = np.array(run)
        w = 1.0 - np.abs(s[run] - s[idx]) / reach
        off = pts[run] - cap.centroid_cm
        across = off - np.outer(off @ cap.normal, cap.normal)
        pts[run] -= w[:, None] * across
    out = CenterlineTree(pts, tree.parent, tree.misr_cm, tree.centerline_id, tree.outlets, tree.caps, tree.inlet)
    out.tangent = tangents(out, capped)
    return out


def tangents(tree: CenterlineTree, capped: CappedSurface) -> np.ndarray:
    """Downstream unit tangents: the sum of the unit directions of the adjacent edges, and the
    cap normal (inward at the inlet, outward at outlets) at caps."""
    pts = tree.points_cm
    t = np.zeros_like(pts)
    child = np.flatnonzero(tree.parent >= 0)
    d = pts[child] - pts[tree.parent[child]]
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    np.add.at(t, child, d)
    np.add.at(t, tree.parent[child], d)
    caps = {c.name: c for c in capped.caps}
    for name, idx in tree.caps.items():
        t[idx] = -caps[name].normal if name == tree.inlet else caps[name].normal
    return t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)


def compute_centerline_tree(capped: CappedSurface, inlet: str, progress: Progress | None = None,
                            timeout_s: float | None = None) -> CenterlineTree:
    """VMTK centerlines from ``inlet`` to every other cap, merged into one smoothed tree;
    ``timeout_s`` bounds VMTK's run (``vmtk_centerlines``)."""
    progress = progress or Progress.silent()
    raw = vmtk_centerlines(capped, inlet, timeout_s)
    if raw.GetNumberOfPoints() == 0:
        raise InputError(f"{capped.surface.source}: VMTK found no centerline; check that the surface is closed "
                         "and the caps are at vessel ends")
    return smooth_tree(thin_tree(merge_centerlines(raw, capped, inlet)), capped)
