"""Surface input: read a vascular surface, convert it to cm once, and check it is usable.

A ``TriSurface`` is plain data (numpy arrays in cm) so that the later stages (caps,
slicing, colouring) work on arrays; ``to_polydata`` builds the VTK object VMTK needs.
Face names come from a SimVascular ``.mdl``, legacy ``.facenames`` or ``ModelFaceID,name,type``
CSV file (``face_names``), given explicitly or found beside the surface.
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import vtk
from vtk.util.numpy_support import numpy_to_vtk, vtk_to_numpy

from rom2fmu.errors import InputError
from rom2fmu.geometry.centerline_io import read_polydata
from rom2fmu.geometry.face_names import find_face_file, read_face_names
from rom2fmu.geometry.units import unit_scale_to_cm

FACE_ARRAY = "ModelFaceID"


@dataclass
class TriSurface:
    """A triangulated surface in cm (in the file's unit only between ``read_surface(units=None)``
    and the pipeline's unit decision; ``unit`` says which).

    Attributes:
        points_cm: (n, 3) vertex coordinates [cm].
        triangles: (t, 3) vertex indices, consistently oriented (normals point outward once
            ``orient_outward`` ran).
        face_id: (t,) ``ModelFaceID`` per triangle, or None when the file has none.
        face_names: face id -> (name, type) from the .mdl/.csv ("wall" or "cap"); may be empty.
        source: the file the surface came from (for messages).
        warnings: things the user should know (implausible size for the unit, ...).
        unit: the unit of ``points_cm``: "cm", or "file units" before the unit is decided.
        faces_from: where the face names came from (a sentence for the report), or "".
    """

    points_cm: np.ndarray
    triangles: np.ndarray
    face_id: np.ndarray | None
    face_names: dict[int, tuple[str, str]] = field(default_factory=dict)
    source: str = "<surface>"
    warnings: list[str] = field(default_factory=list)
    unit: str = "cm"
    faces_from: str = ""

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])


def triangulate(poly: vtk.vtkPolyData) -> vtk.vtkPolyData:
    """Polygons and strips to triangles, coincident points merged (exact duplicates only)."""
    clean = vtk.vtkCleanPolyData()
    clean.SetInputData(poly)
    clean.PointMergingOn()
    clean.SetTolerance(0.0)
    tri = vtk.vtkTriangleFilter()
    tri.SetInputConnection(clean.GetOutputPort())
    tri.PassLinesOff()
    tri.PassVertsOff()
    tri.Update()
    return tri.GetOutput()


def _without_zero_area_triangles(poly: vtk.vtkPolyData) -> tuple[vtk.vtkPolyData, int]:
    """``poly`` without its zero-area triangles (and their ``ModelFaceID``), and how many there were.

    ``vtkCleanPolyData`` would turn them into lines and leave the cell array longer than the
    triangles (issue 21: 37,268 values for 18,584 triangles). Only surfaces made of triangles
    alone are looked at; others go to VTK's triangulation as they are."""
    polys = poly.GetPolys()
    offsets = vtk_to_numpy(polys.GetOffsetsArray()).astype(np.int64)
    if (poly.GetNumberOfStrips() or poly.GetNumberOfVerts() or poly.GetNumberOfLines()
            or polys.GetNumberOfCells() == 0 or np.any(np.diff(offsets) != 3)):
        return poly, 0
    tris = vtk_to_numpy(polys.GetConnectivityArray()).astype(np.int64).reshape(-1, 3)
    pts = vtk_to_numpy(poly.GetPoints().GetData()).astype(float)
    a, b, c = (pts[tris[:, k]] for k in range(3))
    keep = np.any(np.cross(b - a, c - a), axis=1)
    if keep.all():
        return poly, 0
    out = vtk.vtkPolyData()
    out.SetPoints(poly.GetPoints())
    cells = vtk.vtkCellArray()
    kept = np.ascontiguousarray(tris[keep])
    cells.SetData(numpy_to_vtk(np.arange(0, 3 * len(kept) + 1, 3, dtype=np.int64), deep=True, array_type=vtk.VTK_ID_TYPE),
                  numpy_to_vtk(kept.ravel(), deep=True, array_type=vtk.VTK_ID_TYPE))
    out.SetPolys(cells)
    arr = poly.GetCellData().GetArray(FACE_ARRAY)
    if arr is not None:
        ids = numpy_to_vtk(vtk_to_numpy(arr).astype(np.int32)[keep], deep=True, array_type=vtk.VTK_INT)
        ids.SetName(FACE_ARRAY)
        out.GetCellData().AddArray(ids)
    return out, int((~keep).sum())


def surface_from_polydata(poly: vtk.vtkPolyData, scale_to_cm: float, source: str) -> TriSurface:
    """The triangles of ``poly`` as a ``TriSurface`` (coordinates times ``scale_to_cm``): zero-area
    triangles dropped (with a warning), coincident points merged, unused points removed. A
    coordinate that is NaN or infinite is an ``InputError`` naming the first such point."""
    if poly.GetPoints() is not None and poly.GetNumberOfPoints():
        raw = vtk_to_numpy(poly.GetPoints().GetData())
        bad = np.flatnonzero(~np.isfinite(raw).all(axis=1))
        if bad.size:
            raise InputError(f"{source}: {bad.size} point(s) with a coordinate that is not finite (point {bad[0]}: "
                             f"{', '.join(f'{x:g}' for x in raw[bad[0]])}); repair or re-export the surface")
    poly, dropped = _without_zero_area_triangles(poly)
    poly = triangulate(poly)
    if poly.GetNumberOfPolys() == 0:
        raise InputError(f"{source}: no surface triangles; give a triangulated surface (.vtp or .stl)")
    pts = vtk_to_numpy(poly.GetPoints().GetData()).astype(float) * scale_to_cm
    tris = vtk_to_numpy(poly.GetPolys().GetConnectivityArray()).astype(np.int64).reshape(-1, 3)
    arr = poly.GetCellData().GetArray(FACE_ARRAY)
    face_id = None if arr is None else vtk_to_numpy(arr).astype(np.int64).ravel()
    if face_id is not None and len(face_id) != len(tris):
        raise InputError(
            f"{source}: {FACE_ARRAY} has {len(face_id)} values for {len(tris)} triangles after triangulation "
            "(degenerate polygons or strips); triangulate the surface and remove zero-area cells, then re-save it"
        )
    # drop vertices no triangle uses
    used, inverse = np.unique(tris, return_inverse=True)
    warnings = [f"{source}: dropped {dropped} zero-area triangles"] if dropped else []
    return TriSurface(pts[used], inverse.reshape(-1, 3), face_id, source=source, warnings=warnings)


def read_surface(
    path: str | os.PathLike[str],
    *,
    units: str | None = "cm",
    faces: str | os.PathLike[str] | None = None,
) -> TriSurface:
    """Read a .vtp/.stl/.vtk (legacy) surface, convert to cm, attach face names, check its topology.

    Args:
        path: the surface file.
        units: unit of the file's coordinates (m, cm, mm, um; converted here, once), or None to
            keep the file's coordinates (``unit`` "file units") for the pipeline to decide.
        faces: a .mdl, legacy .facenames or ``ModelFaceID,name,type`` CSV with face names; by
            default one found beside the surface is used when the surface has ``ModelFaceID``.
    """
    path = Path(path)
    scale = 1.0 if units is None else unit_scale_to_cm(units, f"{path}: units=")
    face_file, found = (Path(faces), False) if faces is not None else (find_face_file(path), True)
    return _checked_surface(read_polydata(path), scale, units, str(path), face_file, faces is not None, found)


def surface_in_memory(
    poly: vtk.vtkPolyData,
    *,
    units: str | None = "cm",
    faces: str | os.PathLike[str] | None = None,
) -> TriSurface:
    """A ``vtkPolyData`` surface as a checked ``TriSurface`` (as ``read_surface``; face names only
    from ``faces``, a .mdl, .facenames or ``ModelFaceID,name,type`` CSV)."""
    scale = 1.0 if units is None else unit_scale_to_cm(units, "<vtkPolyData>: units=")
    return _checked_surface(poly, scale, units, "<vtkPolyData>", None if faces is None else Path(faces),
                            faces is not None, False)


def _checked_surface(poly: vtk.vtkPolyData, scale: float, units: str | None, source: str,
                     face_file: Path | None, faces_given: bool, found_beside: bool) -> TriSurface:
    surface = surface_from_polydata(poly, scale, source)
    surface.unit = "file units" if units is None else "cm"
    if surface.face_id is not None:
        if face_file is not None:
            surface.face_names = read_face_names(face_file)
            surface.faces_from = (f"face names from {face_file.name}, found beside the surface" if found_beside
                                  else f"face names from {face_file}")
    elif faces_given:
        raise InputError(f"{source}: faces= given but the surface has no {FACE_ARRAY} cell array; "
                         "drop faces= (caps are then found from open ends or planar regions)", option="faces")
    check_topology(surface)
    return surface


def edge_table(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unique undirected edges (e, 2), the edge index of each triangle side (t, 3), and use counts (e,)."""
    sides = np.stack([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]], axis=1)
    pairs = np.sort(sides.reshape(-1, 2), axis=1).astype(np.int64)
    n = int(pairs.max()) + 1 if len(pairs) else 1
    keys, inverse, counts = np.unique(pairs[:, 0] * n + pairs[:, 1], return_inverse=True, return_counts=True)
    return np.column_stack([keys // n, keys % n]), inverse.reshape(-1, 3), counts


def _where(points: np.ndarray, unit: str = "cm") -> str:
    return "(" + ", ".join(f"{x:.3g}" for x in points.mean(axis=0)) + f") {unit}"


def check_topology(surface: TriSurface) -> None:
    """Raise InputError for non-manifold edges, several disconnected pieces or vessel loops.

    Open boundaries are allowed here (open-ended surfaces get their caps from them); a
    surface that has ``ModelFaceID`` caps must be closed, which ``caps`` checks.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    src = surface.source
    edges, _, counts = edge_table(surface.triangles)
    bad = edges[counts > 2]
    if len(bad):
        raise InputError(
            f"{src}: non-manifold surface: {len(bad)} edges are shared by more than two triangles, "
            f"the first near {_where(surface.points_cm[bad[0]], surface.unit)}; "
            "repair the mesh (e.g. remesh in SimVascular or MeshLab)"
        )
    n = len(surface.points_cm)
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    n_parts, labels = connected_components(graph, directed=False)
    if n_parts > 1:
        sizes = np.bincount(labels)
        small = np.argsort(sizes)[0]
        raise InputError(
            f"{src}: the surface has {n_parts} disconnected pieces (the smallest, {sizes[small]} points, "
            f"near {_where(surface.points_cm[labels == small], surface.unit)}); keep only the vessel lumen"
        )
    boundary = edges[counts == 1]
    if len(boundary):
        per_vertex = np.bincount(boundary.ravel(), minlength=n)
        pinched = np.flatnonzero(per_vertex > 2)
        if len(pinched):
            raise InputError(
                f"{src}: non-manifold surface: {len(pinched)} boundary vertices join more than two open "
                f"edges, the first at {_where(surface.points_cm[pinched[:1]], surface.unit)}; repair the mesh"
            )
    pinched = pinched_vertices(surface.triangles, edges, counts)
    if len(pinched):
        where = _where(surface.points_cm[pinched[:1]], surface.unit)
        if triangle_pieces(surface.triangles) == 1:
            what = (f"vessels touch at a single vertex at {where}, which closes a vessel loop there "
                    "(as in a circle of Willis); 0D/1D networks from this pipeline must be trees")
        else:
            what = f"separate pieces of the surface touch at a single vertex at {where}"
        raise InputError(
            f"{src}: non-manifold surface: {len(pinched)} vertex/vertices join otherwise separate sheets of "
            f"triangles: {what}; separate the touching vessels (or merge them into a proper junction) and try again"
        )
    n_loops = boundary_loop_count(boundary, n)
    euler = n - len(edges) + surface.n_triangles
    genus2 = 2 - n_loops - euler  # = 2g for an orientable surface with n_loops boundary loops
    if genus2 > 0:
        raise InputError(
            f"{src}: the vessels form {genus2 // 2 or 1} closed loop(s) (the surface has genus "
            f"{genus2 / 2:g}); 0D/1D networks from this pipeline must be trees: cut each loop "
            "(for example open one vessel of a circle of Willis into two caps) and try again"
        )


def pinched_vertices(triangles: np.ndarray, edges: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Vertices whose triangles form more than one fan (two sheets meeting at one point)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    t = len(triangles)
    _, tri_edges, _ = edge_table(triangles)
    # corner k of triangle i is node 3 i + k; corners of one vertex in two triangles sharing
    # an edge through that vertex are linked
    flat = tri_edges.ravel()
    order = np.argsort(flat, kind="stable")
    shared = counts[flat[order]] == 2
    first, second = order[shared][0::2], order[shared][1::2]
    links = []
    for end in (0, 1):
        vert = edges[flat[first], end]
        ca = 3 * (first // 3) + np.argmax(triangles[first // 3] == vert[:, None], axis=1)
        cb = 3 * (second // 3) + np.argmax(triangles[second // 3] == vert[:, None], axis=1)
        links.append(np.column_stack([ca, cb]))
    links = np.vstack(links)
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(3 * t, 3 * t))
    _, fan = connected_components(graph, directed=False)
    vertex = triangles.ravel()
    fans = np.unique(vertex.astype(np.int64) * (3 * t) + fan) // (3 * t)  # vertex of each distinct fan
    return np.flatnonzero(np.bincount(fans) > 1)


def triangle_pieces(triangles: np.ndarray) -> int:
    """Number of pieces of the surface when triangles only connect through shared edges."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    _, tri_edges, _ = edge_table(triangles)
    flat = tri_edges.ravel()
    order = np.argsort(flat, kind="stable")
    same = flat[order][1:] == flat[order][:-1]
    a, b = order[:-1][same] // 3, order[1:][same] // 3
    t = len(triangles)
    return int(connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(t, t)), directed=False)[0])


def boundary_loop_count(boundary_edges: np.ndarray, n_points: int) -> int:
    """Number of closed loops formed by the open (single-use) edges."""
    if len(boundary_edges) == 0:
        return 0
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    verts = np.unique(boundary_edges)
    remap = np.full(n_points, -1)
    remap[verts] = np.arange(len(verts))
    e = remap[boundary_edges]
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(len(verts), len(verts)))
    return int(connected_components(graph, directed=False)[0])


def to_polydata(surface: TriSurface) -> vtk.vtkPolyData:
    """The surface as ``vtkPolyData`` (cm) with the ``ModelFaceID`` cell array when known."""
    poly = vtk.vtkPolyData()
    pts = vtk.vtkPoints()
    pts.SetData(numpy_to_vtk(np.ascontiguousarray(surface.points_cm), deep=True))
    poly.SetPoints(pts)
    cells = vtk.vtkCellArray()
    tris = np.ascontiguousarray(surface.triangles, dtype=np.int64)
    cells.SetData(numpy_to_vtk(np.arange(0, 3 * len(tris) + 1, 3, dtype=np.int64), deep=True, array_type=vtk.VTK_ID_TYPE),
                  numpy_to_vtk(tris.ravel(), deep=True, array_type=vtk.VTK_ID_TYPE))
    poly.SetPolys(cells)
    if surface.face_id is not None:
        arr = numpy_to_vtk(surface.face_id.astype(np.int32), deep=True, array_type=vtk.VTK_INT)
        arr.SetName(FACE_ARRAY)
        poly.GetCellData().AddArray(arr)
    return poly


def triangle_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted triangle normals (t, 3): half the cross product, so |n| is the area."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    return 0.5 * np.cross(b - a, c - a)


def orient_outward(surface: TriSurface) -> TriSurface:
    """Make triangle orientation consistent and outward (VMTK and slicing rely on it)."""
    poly = to_polydata(surface)
    normals = vtk.vtkPolyDataNormals()
    normals.SetInputData(poly)
    normals.ConsistencyOn()
    normals.AutoOrientNormalsOn()  # needs a closed surface: call after capping
    normals.SplittingOff()
    normals.ComputeCellNormalsOff()
    normals.ComputePointNormalsOn()
    normals.Update()
    out = normals.GetOutput()
    tris = vtk_to_numpy(out.GetPolys().GetConnectivityArray()).astype(np.int64).reshape(-1, 3)
    # the signed volume decides in the end (AutoOrient may fail on unusual shapes)
    n = triangle_normals(surface.points_cm, tris)
    volume = np.einsum("ij,ij->", surface.points_cm[tris[:, 0]], n) / 3.0
    if volume < 0:
        tris = tris[:, ::-1]
    return dataclasses.replace(surface, triangles=tris)
