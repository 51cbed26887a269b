"""Caps: the flat ends of the vessels, where boundary conditions attach.

Three kinds of input surface, one result (a closed, outward-oriented surface whose every
triangle has a ``ModelFaceID``, and the list of caps with their names):

* ``ModelFaceID`` present (SimVascular): the caps are the faces the .mdl types "cap"; with
  no names, the planar faces. Names are the face names, or ``cap_<id>``.
* open ends (STL/VTP without face ids): every boundary loop is a cap; it is closed by a fan
  of triangles around the loop's centroid and named ``cap_<id>``.
* closed without face ids: planar regions bounded by sharp edges are caps.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from rom2fmu.errors import InputError
from rom2fmu.geometry.surface import TriSurface, _where, edge_table, orient_outward, triangle_normals
from rom2fmu.geometry.units import CapSizes

WALL_FACE_ID = 1
# Triangles within this angle of their neighbour count as one flat region [deg].
COPLANAR_DEG = 2.0
# A flat region is a cap only if every edge around it is at least this sharp [deg].
SHARP_RIM_DEG = 30.0
# An open end whose area is below this fraction of the largest one, or whose loop has fewer
# edges than this, is a hole in the wall (a vessel end is resolved by many edges).
HOLE_FRACTION = 2e-3
HOLE_EDGES = 8
# A face counts as planar if all its triangle normals lie within this angle of the mean [deg].
PLANAR_FACE_DEG = 5.0


@dataclass(frozen=True)
class Cap:
    """One cap: its name, face id, centroid [cm], outward unit normal and area [cm^2]."""

    name: str
    face_id: int
    centroid_cm: np.ndarray
    normal: np.ndarray
    area_cm2: float

    @property
    def radius_cm(self) -> float:
        """Radius of the circle with the cap's area [cm]."""
        return float(np.sqrt(self.area_cm2 / np.pi))


def cap_sizes(capped: "CappedSurface") -> CapSizes:
    """Largest and smallest cap radius and the cap span, in the surface's coordinate unit."""
    return CapSizes.of(np.array([c.radius_cm for c in capped.caps]), np.array([c.centroid_cm for c in capped.caps]))


@dataclass
class CappedSurface:
    """A closed, outward-oriented triangulated surface with face ids, and its caps."""

    surface: TriSurface
    caps: list[Cap]
    how: str  # "faces", "open ends" or "planar caps": how the caps were found

    def cap(self, name: str) -> Cap:
        return next(c for c in self.caps if c.name == name)

    def moved(self, origin: np.ndarray, scale: float, unit: str = "cm") -> "CappedSurface":
        """A copy with coordinates ``(x - origin) * scale`` (areas times ``scale^2``), in ``unit``."""
        surface = dataclasses.replace(self.surface, points_cm=(self.surface.points_cm - origin) * scale, unit=unit)
        caps = [dataclasses.replace(c, centroid_cm=(c.centroid_cm - origin) * scale, area_cm2=c.area_cm2 * scale**2)
                for c in self.caps]
        return CappedSurface(surface, caps, self.how)


def find_caps(surface: TriSurface) -> CappedSurface:
    """Find the caps of ``surface`` (see the module docstring) and close it if it is open."""
    edges, tri_edges, counts = edge_table(surface.triangles)
    n_open = int(np.count_nonzero(counts == 1))
    if surface.face_id is not None:
        if n_open:
            where = _where(surface.points_cm[edges[counts == 1]].reshape(-1, 3), surface.unit)
            raise InputError(
                f"{surface.source}: not watertight: {n_open} open edges (holes) near {where} although the "
                f"surface has ModelFaceID caps; close the holes, or give the open-ended surface without ModelFaceID"
            )
        return _caps_from_faces(surface)
    if n_open:
        return _caps_from_open_ends(surface)
    return _caps_from_planar_regions(surface, edges, tri_edges, counts)


def _finish(surface: TriSurface, names: dict[int, str], how: str) -> CappedSurface:
    surface = orient_outward(surface)
    normals = triangle_normals(surface.points_cm, surface.triangles)
    caps = []
    for fid, name in names.items():
        sel = surface.face_id == fid
        verts = np.unique(surface.triangles[sel])
        n = normals[sel].sum(axis=0)
        area = float(np.linalg.norm(normals[sel], axis=1).sum())
        caps.append(Cap(name, int(fid), surface.points_cm[verts].mean(axis=0), n / np.linalg.norm(n), area))
    if len(caps) < 2:
        raise InputError(
            f"{surface.source}: found {len(caps)} cap(s) ({how}); a vessel model needs an inlet and at least one "
            "outlet: give the .mdl with the cap faces (faces=), or a surface whose vessel ends are open or cut "
            "flat (rounded, closed ends have no caps)"
        )
    return CappedSurface(surface, caps, how)


def _caps_from_faces(surface: TriSurface) -> CappedSurface:
    ids = np.unique(surface.face_id)
    if surface.face_names:
        unknown = sorted(set(ids.tolist()) - set(surface.face_names))
        if unknown:
            raise InputError(
                f"{surface.source}: ModelFaceID {unknown} not named in the face file; give the .mdl that belongs "
                "to this surface (faces=)"
            )
        typed = {int(f): surface.face_names[int(f)] for f in ids}
        planar = set(_planar_faces(surface, ids))
        if not any(kind for _, kind in typed.values()):  # names without types: the flat faces are the caps
            return _finish(surface, {f: name for f, (name, _) in typed.items() if f in planar},
                           "faces (the planar ones; the face file gives no types)")
        flat_walls = [f for f, (_, kind) in typed.items() if kind == "wall" and f in planar]
        if flat_walls:
            name = typed[flat_walls[0]][0]
            raise InputError(
                f"{surface.source}: face {name!r} (ModelFaceID {flat_walls[0]}) is typed wall but is flat like a cap; "
                f"a cap typed wall would lose the branch behind it: set type=\"cap\" for it in the face file"
            )
        # typed faces as typed; untyped ones are caps when flat
        caps = {f: name for f, (name, kind) in typed.items() if kind == "cap" or (not kind and f in planar)}
        return _finish(surface, caps, "faces")
    return _finish(surface, {f: f"cap_{f}" for f in _planar_faces(surface, ids)},
                   "faces (the planar ones; no face names given)")


def _planar_faces(surface: TriSurface, ids: np.ndarray) -> list[int]:
    """Face ids whose triangle normals all lie within ``PLANAR_FACE_DEG`` of their mean."""
    normals = triangle_normals(surface.points_cm, surface.triangles)
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    planar = []
    for f in ids:
        u = unit[surface.face_id == f]
        mean = u.sum(axis=0)
        mean /= np.linalg.norm(mean)
        if np.degrees(np.arccos(np.clip(u @ mean, -1, 1))).max() <= PLANAR_FACE_DEG:
            planar.append(int(f))
    return planar


def _loops(open_edges: np.ndarray) -> list[np.ndarray]:
    """Order the open edges into closed vertex loops."""
    nxt: dict[int, list[int]] = {}
    for a, b in open_edges.tolist():
        nxt.setdefault(a, []).append(b)
        nxt.setdefault(b, []).append(a)
    seen: set[int] = set()
    loops = []
    for start in nxt:
        if start in seen:
            continue
        loop, prev, cur = [start], -1, start
        seen.add(start)
        while True:
            a, b = nxt[cur]
            step = b if a == prev else a
            if step == start or step in seen:
                break
            loop.append(step)
            seen.add(step)
            prev, cur = cur, step
        loops.append(np.array(loop))
    return loops


def close_open_ends(surface: TriSurface) -> tuple[TriSurface, dict[int, np.ndarray]]:
    """Close every boundary loop with a fan of triangles around the loop's centroid.

    Returns the closed surface (wall ``WALL_FACE_ID``, caps 2, 3, ...) and each cap face id's
    loop centroid [cm].
    """
    edges, _, counts = edge_table(surface.triangles)
    points = [surface.points_cm]
    tris = [surface.triangles]
    fids = [np.full(surface.n_triangles, WALL_FACE_ID)]
    centres = {}
    n = len(surface.points_cm)
    for k, loop in enumerate(_loops(edges[counts == 1])):
        fid = WALL_FACE_ID + 1 + k
        centre = surface.points_cm[loop].mean(axis=0)
        points.append(centre[None])
        tris.append(np.column_stack([loop, np.roll(loop, -1), np.full(len(loop), n)]))
        fids.append(np.full(len(loop), fid))
        centres[fid] = centre
        n += 1
    closed = dataclasses.replace(surface, points_cm=np.vstack(points), triangles=np.vstack(tris),
                                 face_id=np.concatenate(fids), face_names={})
    return closed, centres


def _caps_from_open_ends(surface: TriSurface) -> CappedSurface:
    closed, centres = close_open_ends(surface)
    capped = _finish(closed, {fid: f"cap_{fid}" for fid in centres}, "open ends")
    largest = max(c.area_cm2 for c in capped.caps)
    loop_edges = np.bincount(capped.surface.face_id)  # a fan has one triangle per loop edge
    holes = [c for c in capped.caps if c.area_cm2 < HOLE_FRACTION * largest or loop_edges[c.face_id] < HOLE_EDGES]
    if holes:
        where = ", ".join(f"{x:.3g}" for x in holes[0].centroid_cm)
        raise InputError(
            f"{surface.source}: not watertight: {len(holes)} open boundary loop(s) far too small to be vessel ends "
            f"(the first, {holes[0].area_cm2:.2g} cm^2, at ({where}) cm); close these holes in the wall and try again"
        )
    return capped


def _caps_from_planar_regions(surface: TriSurface, edges: np.ndarray, tri_edges: np.ndarray,
                              counts: np.ndarray) -> CappedSurface:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    normals = triangle_normals(surface.points_cm, surface.triangles)
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    # the two triangles of every (manifold, closed) edge
    flat = tri_edges.ravel()
    order = np.argsort(flat, kind="stable")
    pairs = (order // 3).reshape(-1, 2)
    cosang = np.abs(np.einsum("ij,ij->i", unit[pairs[:, 0]], unit[pairs[:, 1]]))  # orientation not yet fixed
    coplanar = cosang >= np.cos(np.radians(COPLANAR_DEG))
    t = surface.n_triangles
    graph = coo_matrix((np.ones(coplanar.sum()), (pairs[coplanar, 0], pairs[coplanar, 1])), shape=(t, t))
    n_regions, region = connected_components(graph, directed=False)
    sharp = cosang <= np.cos(np.radians(SHARP_RIM_DEG))
    crossing = region[pairs[:, 0]] != region[pairs[:, 1]]
    smooth_rim = np.zeros(n_regions, dtype=bool)
    smooth_rim[region[pairs[crossing & ~sharp].ravel()]] = True
    sizes = np.bincount(region, minlength=n_regions)
    # the wall breaks into many flat pieces at this tolerance, but each meets its neighbours
    # smoothly somewhere; a cap is a flat piece with a sharp edge all around
    cap_regions = [r for r in range(n_regions) if not smooth_rim[r] and sizes[r] >= 2]
    face_id = np.full(t, WALL_FACE_ID)
    names = {}
    for k, r in enumerate(cap_regions):
        fid = WALL_FACE_ID + 1 + k
        face_id[region == r] = fid
        names[fid] = f"cap_{fid}"
    found = dataclasses.replace(surface, face_id=face_id, face_names={})
    return _finish(found, names, "planar caps")
