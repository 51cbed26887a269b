"""Read and write labelled centerlines as VTP files with SimVascular's ROM arrays.

The file layout is the one SimVascular's ROM pipeline writes (and ParaView opens): one
``vtkPolyData`` of two-point line cells with the point arrays ``BranchId``,
``BifurcationId``, ``Path``, ``GlobalNodeId``, ``CenterlineId`` (one 0/1 component per
source centerline), ``CenterlineSectionArea`` and ``MaximumInscribedSphereRadius``.
rom2fmu adds the point array ``CenterlineSectionFromMISR`` (1 where slicing failed and the
area is pi * MISR^2) and field data naming the caps (``CapNames``, ``CapPointIds``,
``InletName``), so a file written here reads back with the same cap names. SimVascular's
own files carry no cap names: their end points are named ``cap_<k>`` in the order of their
point ids, or by the nearest cap of the surface when one is given.
"""
from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path
from typing import Iterator

import numpy as np
import vtk
from vtk.util.numpy_support import numpy_to_vtk, vtk_to_numpy

from rom2fmu.atomic import atomic_path
from rom2fmu.errors import InputError
from rom2fmu.geometry.centerline_data import LabelledCenterline
from rom2fmu.geometry.units import CapSizes, LengthUnit, given_length_unit, infer_length_unit, unit_scale_to_cm

MISR_FLAG_ARRAY = "CenterlineSectionFromMISR"
REQUIRED_ARRAYS = ("BranchId", "BifurcationId", "Path", "CenterlineId")


def _line_edges(poly: vtk.vtkPolyData, path: Path) -> np.ndarray:
    """All line cells split into (m, 2) point-index pairs (polylines become chains)."""
    lines = poly.GetLines()
    offsets = vtk_to_numpy(lines.GetOffsetsArray()).astype(np.int64)
    conn = vtk_to_numpy(lines.GetConnectivityArray()).astype(np.int64)
    if conn.size == 0:
        raise InputError(f"{path}: no line cells; give a centerline VTP (lines with BranchId etc.)")
    # consecutive connectivity entries inside one cell are edges; drop pairs across cells
    starts = np.arange(conn.size - 1)
    inside = np.ones(conn.size - 1, dtype=bool)
    inside[offsets[1:-1] - 1] = False
    pairs = np.column_stack([conn[starts[inside]], conn[starts[inside] + 1]])
    return pairs[pairs[:, 0] != pairs[:, 1]]


def orient_edges_downstream(edges: np.ndarray, n_points: int, root: int) -> np.ndarray:
    """Orient each edge away from ``root`` (breadth-first over the undirected tree).

    Edges not reachable from ``root`` keep their order; callers check connectivity.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order

    graph = coo_matrix(
        (np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n_points, n_points)
    ).tocsr()
    order, _ = breadth_first_order(graph, root, directed=False, return_predecessors=True)
    rank = np.full(n_points, n_points, dtype=np.int64)
    rank[order] = np.arange(order.size)
    swap = rank[edges[:, 0]] > rank[edges[:, 1]]
    out = edges.copy()
    out[swap] = out[swap][:, ::-1]
    return out


def _point_array(poly: vtk.vtkPolyData, name: str) -> np.ndarray | None:
    arr = poly.GetPointData().GetArray(name)
    return None if arr is None else vtk_to_numpy(arr)


def _field_caps(poly: vtk.vtkPolyData) -> tuple[dict[str, int], str] | None:
    fd = poly.GetFieldData()
    names = fd.GetAbstractArray("CapNames")
    ids = fd.GetArray("CapPointIds")
    inlet = fd.GetAbstractArray("InletName")
    if names is None or ids is None or inlet is None:
        return None
    caps = {names.GetValue(i): int(ids.GetTuple1(i)) for i in range(names.GetNumberOfValues())}
    return caps, inlet.GetValue(0)


def silence_vtk_messages() -> None:
    """Keep VTK's and VMTK's own warnings off the terminal: our errors say what is wrong."""
    out = vtk.vtkFileOutputWindow()
    out.SetFileName(os.devnull)
    vtk.vtkOutputWindow.SetInstance(out)
    vtk.vtkLogger.SetStderrVerbosity(vtk.vtkLogger.VERBOSITY_OFF)  # VTK >= 9 logs warnings here too


@contextlib.contextmanager
def _stderr_to_devnull() -> Iterator[None]:
    """Send the process's C-level stderr to /dev/null for the duration."""
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(devnull)
        os.close(saved)


def is_labelled_centerline(path: str | os.PathLike[str]) -> bool:
    """True for a .vtp whose point arrays include BranchId (read from its header only)."""
    path = Path(path)
    if path.suffix.lower() != ".vtp" or not path.is_file():
        return False
    reader = vtk.vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    silence_vtk_messages()
    with _stderr_to_devnull():
        reader.UpdateInformation()
    return any(reader.GetPointArrayName(i) == "BranchId" for i in range(reader.GetNumberOfPointArrays()))


def read_polydata(path: str | os.PathLike[str]) -> vtk.vtkPolyData:
    """Read a .vtp, .vtk (legacy polydata) or .stl file, with a clear error if unreadable."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found; check the path")
    suffix = path.suffix.lower()
    readers = {".vtp": vtk.vtkXMLPolyDataReader, ".stl": vtk.vtkSTLReader, ".vtk": vtk.vtkPolyDataReader}
    if suffix not in readers:
        raise InputError(f"{path}: unknown surface format {suffix!r}; give a .vtp, .stl or .vtk file")
    reader = readers[suffix]()
    reader.SetFileName(str(path))
    silence_vtk_messages()
    with _stderr_to_devnull():  # a malformed file's parser errors bypass VTK's output window
        reader.Update()
    poly = reader.GetOutput()
    if reader.GetErrorCode() != 0 or poly is None or poly.GetNumberOfPoints() == 0:
        raise InputError(f"{path}: unreadable or empty {suffix} file; check that it is a valid, non-empty "
                         f"{suffix[1:].upper()} file")
    return poly


def read_labelled_centerline(
    path: str | os.PathLike[str],
    *,
    units: str = "cm",
    cap_centroids: dict[str, np.ndarray] | None = None,
) -> LabelledCenterline:
    """Read a labelled centerline VTP (SimVascular's or ours) into a ``LabelledCenterline``.

    Args:
        path: the .vtp file.
        units: length unit of the file's coordinates, ``Path`` and areas (m, cm, mm or um).
        cap_centroids: optional cap name -> cap centroid [cm]; end points are then named after
            the nearest cap (as when the surface and its face names are known).
    The inlet is the end point of branch 0 (SimVascular's convention) unless the file names it.
    """
    path = Path(path)
    poly = read_polydata(path)
    scale = unit_scale_to_cm(units, str(path))
    missing = [a for a in REQUIRED_ARRAYS if poly.GetPointData().GetArray(a) is None]
    if missing:
        raise InputError(
            f"{path}: point arrays {', '.join(missing)} missing; give a labelled centerline "
            "(SimVascular's ROM centerline output or one written by rom2fmu)"
        )
    n = poly.GetNumberOfPoints()
    points = vtk_to_numpy(poly.GetPoints().GetData()).astype(float) * scale
    edges = _line_edges(poly, path)
    branch_id = _point_array(poly, "BranchId").astype(np.int64)
    bifurcation_id = _point_array(poly, "BifurcationId").astype(np.int64)
    path_cm = _point_array(poly, "Path").astype(float) * scale
    centerline_id = _point_array(poly, "CenterlineId").astype(np.int64).reshape(n, -1)
    gid = _point_array(poly, "GlobalNodeId")
    global_node_id = np.arange(n, dtype=np.int64) if gid is None else gid.astype(np.int64)
    area = _point_array(poly, "CenterlineSectionArea")
    misr = _point_array(poly, "MaximumInscribedSphereRadius")
    misr_cm = np.full(n, np.nan) if misr is None else misr.astype(float) * scale
    if area is None:
        if misr is None:
            raise InputError(f"{path}: neither CenterlineSectionArea nor MaximumInscribedSphereRadius present; "
                             "give a centerline with section areas")
        area_cm2, from_misr = np.pi * misr_cm**2, np.ones(n, dtype=bool)
    else:
        area_cm2 = area.astype(float) * scale**2
        flag = _point_array(poly, MISR_FLAG_ARRAY)
        from_misr = np.zeros(n, dtype=bool) if flag is None else flag.astype(bool)

    degree = np.bincount(edges.ravel(), minlength=n)
    ends = np.flatnonzero(degree == 1)
    named = _field_caps(poly)
    if named is not None:
        caps, inlet = named
    else:
        if cap_centroids:
            names = list(cap_centroids)
            cents = np.array([cap_centroids[k] for k in names])
            nearest = np.argmin(np.linalg.norm(points[ends][:, None] - cents[None], axis=2), axis=1)
            if len(set(nearest)) != len(ends):
                raise InputError(f"{path}: end points do not match the surface caps one to one; "
                                 "check that the centerline belongs to this surface")
            caps = {names[j]: int(e) for e, j in zip(ends, nearest)}
        else:
            caps = {f"cap_{k}": int(e) for k, e in enumerate(ends)}
        root_candidates = [name for name, i in caps.items() if branch_id[i] == 0]
        if not root_candidates:
            raise InputError(f"{path}: no end point lies on branch 0, so the inlet is unknown; "
                             "give a centerline whose inlet branch has BranchId 0")
        inlet = min(root_candidates, key=lambda k: path_cm[caps[k]])
    edges = orient_edges_downstream(edges, n, caps[inlet])
    return LabelledCenterline(
        points_cm=points, edges=edges, branch_id=branch_id, bifurcation_id=bifurcation_id,
        path_cm=path_cm, global_node_id=global_node_id, centerline_id=centerline_id,
        area_cm2=area_cm2, misr_cm=misr_cm, area_from_misr=from_misr, caps=caps, inlet=inlet,
    )


def centerline_length_unit(path: str | os.PathLike[str], units: str | None = None) -> tuple[LengthUnit, list[str]]:
    """The length unit of a labelled centerline file for ``read_labelled_centerline(units=...)``,
    and warnings about it.

    ``units`` given: that unit, with a warning when the radii at the end points and their span
    are implausible for human vessels in it. None: cm for a file written by rom2fmu (it names
    its caps and writes cm), else inferred from those sizes as for surfaces
    (``units.infer_length_unit``, InputError when ambiguous).
    """
    path = Path(path)
    poly = read_polydata(path)
    if units is None and _field_caps(poly) is not None:
        return LengthUnit("cm", 1.0, True, "units: cm (a centerline written by rom2fmu, which writes cm)"), []
    edges = _line_edges(poly, path)
    ends = np.flatnonzero(np.bincount(edges.ravel(), minlength=poly.GetNumberOfPoints()) == 1)
    area, misr = _point_array(poly, "CenterlineSectionArea"), _point_array(poly, "MaximumInscribedSphereRadius")
    if area is None and misr is None:
        raise InputError(f"{path}: neither CenterlineSectionArea nor MaximumInscribedSphereRadius present; "
                         "give a centerline with section areas")
    radii = np.sqrt(area[ends] / np.pi) if area is not None else misr[ends]
    sizes = CapSizes.of(radii, vtk_to_numpy(poly.GetPoints().GetData()).astype(float)[ends])
    if units is None:
        return infer_length_unit(sizes, str(path)), []
    return given_length_unit(units, sizes, str(path))


def _add_array(data: vtk.vtkDataSetAttributes, name: str, values: np.ndarray, vtk_type: int) -> None:
    arr = numpy_to_vtk(np.ascontiguousarray(values), deep=True, array_type=vtk_type)
    arr.SetName(name)
    data.AddArray(arr)


def labelled_centerline_polydata(cl: LabelledCenterline) -> vtk.vtkPolyData:
    """The labelled centerline as ``vtkPolyData`` with SimVascular's arrays (coordinates in cm)."""
    poly = vtk.vtkPolyData()
    pts = vtk.vtkPoints()
    pts.SetData(numpy_to_vtk(np.ascontiguousarray(cl.points_cm, dtype=float), deep=True))
    poly.SetPoints(pts)
    lines = vtk.vtkCellArray()
    edges = np.asarray(cl.edges, dtype=np.int64)
    offsets = np.arange(0, 2 * len(edges) + 1, 2, dtype=np.int64)
    lines.SetData(numpy_to_vtk(offsets, deep=True, array_type=vtk.VTK_ID_TYPE),
                  numpy_to_vtk(edges.ravel(), deep=True, array_type=vtk.VTK_ID_TYPE))
    poly.SetLines(lines)
    pd = poly.GetPointData()
    _add_array(pd, "BranchId", cl.branch_id.astype(np.int32), vtk.VTK_INT)
    _add_array(pd, "BifurcationId", cl.bifurcation_id.astype(np.int32), vtk.VTK_INT)
    _add_array(pd, "Path", cl.path_cm.astype(float), vtk.VTK_DOUBLE)
    _add_array(pd, "GlobalNodeId", cl.global_node_id.astype(np.int32), vtk.VTK_INT)
    _add_array(pd, "CenterlineId", cl.centerline_id.astype(np.int32), vtk.VTK_INT)
    _add_array(pd, "CenterlineSectionArea", cl.area_cm2.astype(float), vtk.VTK_DOUBLE)
    _add_array(pd, "MaximumInscribedSphereRadius", cl.misr_cm.astype(float), vtk.VTK_DOUBLE)
    _add_array(pd, MISR_FLAG_ARRAY, cl.area_from_misr.astype(np.int32), vtk.VTK_INT)
    pd.SetActiveScalars("BranchId")
    fd = poly.GetFieldData()
    names = vtk.vtkStringArray()
    names.SetName("CapNames")
    for name in cl.caps:
        names.InsertNextValue(name)
    fd.AddArray(names)
    _add_array(fd, "CapPointIds", np.array(list(cl.caps.values()), dtype=np.int32), vtk.VTK_INT)
    inlet = vtk.vtkStringArray()
    inlet.SetName("InletName")
    inlet.InsertNextValue(cl.inlet)
    fd.AddArray(inlet)
    return poly


def write_polydata(poly: vtk.vtkPolyData, path: str | os.PathLike[str]) -> None:
    """Write ``poly`` as a binary VTP (atomically: no partial file on failure)."""
    with atomic_path(path) as tmp:
        writer = vtk.vtkXMLPolyDataWriter()
        writer.SetFileName(str(tmp))
        writer.SetInputData(poly)
        writer.SetDataModeToBinary()
        if writer.Write() != 1:
            raise InputError(f"{path}: could not be written; check that the folder is writable")


def write_labelled_centerline(cl: LabelledCenterline, path: str | os.PathLike[str]) -> None:
    """Write ``cl`` as a VTP with SimVascular's arrays plus our cap names (ParaView opens it)."""
    write_polydata(labelled_centerline_polydata(cl), path)
