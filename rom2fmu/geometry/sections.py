"""Cross-sections: slice the surface with the normal plane at every centerline point.

Written here rather than with ``vtkCutter`` (one full-surface cut per point: far too slow
for thousands of points) or ``vtkvmtkPolyDataCenterlineSections`` (15.7 s on the Glenn
model, and it does not report what the junction labelling needs: which surface colours a
section crosses and whether other centerlines pass through it). Each slice only looks at
the triangles near its point (a k-d tree over triangle centroids).

The area of a section is that of its closed contour in its own plane. The contour comes out
of the triangles as a set of oriented segments (orientation from the outward triangle
normals), so the area is Newell's formula ``1/2 sum t . ((a - c) x (b - c))`` over the
segments, no ordering needed, and whether the contour surrounds the point is its winding
number. The contour kept is the smallest closed one around the point; where there is none
(even after widening the search), the area is pi * MISR^2 and the point is flagged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from rom2fmu.geometry.surface import TriSurface, edge_table
from rom2fmu.progress import Progress

# First search radius around a point, in MISRs, and the widening factor per retry.
SEARCH_RADII = (1.6, 4.0, 12.0)
# A branch's own section is at most this many times its inscribed circle (an ellipse of
# aspect 3); a larger contour is the plane also cutting a neighbouring lumen, as it does where
# a side branch leaves its parent at a shallow angle (seen on the Glenn model: 3.1-4.4 over the
# first 0.2 cm of one branch, while every other branch point stays below 2.5).
MAX_AREA_TO_MISR_CIRCLE = 3.0


@dataclass
class Sections:
    """Per centerline point: section area [cm^2], failure flag, and what the slice crossed.

    Attributes:
        area_cm2: (n,) area of the closed contour around the point (pi * MISR^2 where flagged).
        from_misr: (n,) True where no closed contour around the point was found.
        n_colours: (n,) number of distinct surface colours on the contour (0 if none given).
        n_chains: (n,) number of distinct centerline chains crossing the plane inside the contour.
    """

    area_cm2: np.ndarray
    from_misr: np.ndarray
    n_colours: np.ndarray
    n_chains: np.ndarray


class Slicer:
    """Slices one triangulated, outward-oriented, closed surface by planes near anchor points.

    Triangles are bucketed by their nearest anchor (centerline) point, so the triangles within
    ``rho`` of a centre are found from the few anchors within ``2 rho`` (a triangle at distance
    D from the centre has its nearest anchor within 2 D of the centre): one small k-d tree
    query and index arithmetic, no per-triangle Python lists.
    """

    def __init__(self, surface: TriSurface, anchors_cm: np.ndarray) -> None:
        self.points = surface.points_cm
        self.triangles = surface.triangles
        _, self.tri_edges, _ = edge_table(surface.triangles)
        corners = self.points[self.triangles]
        self.centroids = corners.mean(axis=1)
        self.tri_reach = float(np.linalg.norm(corners - self.centroids[:, None], axis=2).max())
        self.anchors = anchors_cm
        self.anchor_tree = cKDTree(anchors_cm)
        _, owner = self.anchor_tree.query(self.centroids)
        self.order = np.argsort(owner, kind="stable")
        self.indptr = np.searchsorted(owner[self.order], np.arange(len(anchors_cm) + 1))

    def near(self, centre: np.ndarray, normal: np.ndarray, rho: float) -> np.ndarray:
        """Triangles within rho of ``centre`` that the plane may meet, and some more.

        A triangle within rho of the centre has its nearest anchor within 2 rho of the centre
        and within rho of the plane (plus the triangle size), so only those anchors are used.
        """
        js = np.asarray(self.anchor_tree.query_ball_point(centre, 2.0 * rho + self.tri_reach), dtype=np.int64)
        js = js[np.abs((self.anchors[js] - centre) @ normal) <= rho + 2.0 * self.tri_reach]
        starts, ends = self.indptr[js], self.indptr[js + 1]
        lens = ends - starts
        total = int(lens.sum())
        if total == 0:
            return np.zeros(0, dtype=np.int64)
        shift = np.repeat(starts - np.concatenate([[0], np.cumsum(lens)[:-1]]), lens)
        return self.order[np.arange(total) + shift]

    def contours(self, centre: np.ndarray, normal: np.ndarray, tris: np.ndarray):
        """Closed contours of the plane (centre, normal) through triangles ``tris``.

        Returns (area, winding, component of each segment, crossed edge ids per segment
        (s, 2), closed flag per component) or None if the plane meets none of them.
        """
        tri = self.triangles[tris]
        d = (self.points[tri] - centre) @ normal  # (k, 3) signed distances of the corners
        pos = d >= 0.0
        crossing = pos.any(axis=1) & ~pos.all(axis=1)
        if not crossing.any():
            return None
        tri, d, pos = tri[crossing], d[crossing], pos[crossing]
        eids = self.tri_edges[tris[crossing]]  # side k joins corner k and k+1
        nxt_pos = np.roll(pos, -1, axis=1)
        enter = ~pos & nxt_pos  # side goes from the negative to the positive side
        leave = pos & ~nxt_pos
        rows = np.arange(len(tri))
        k_in, k_out = np.argmax(enter, axis=1), np.argmax(leave, axis=1)

        def cut(k: np.ndarray) -> np.ndarray:
            a, b = tri[rows, k], tri[rows, (k + 1) % 3]
            da, db = d[rows, k], d[rows, (k + 1) % 3]
            w = da / (da - db)
            return self.points[a] + w[:, None] * (self.points[b] - self.points[a])

        p_in, p_out = cut(k_in), cut(k_out)
        e_in, e_out = eids[rows, k_in], eids[rows, k_out]
        # follow the segments: the exit edge of one triangle is the entry edge of the next
        nodes, inv = np.unique(np.concatenate([e_in, e_out]), return_inverse=True)
        s = len(tri)
        n_in, n_out = inv[:s], inv[s:]
        succ = np.arange(len(nodes))
        succ[n_in] = n_out
        has_pred = np.zeros(len(nodes), dtype=bool)
        has_pred[n_out] = True
        has_succ = np.zeros(len(nodes), dtype=bool)
        has_succ[n_in] = True
        label = np.arange(len(nodes))
        jump = succ.copy()
        for _ in range(int(np.ceil(np.log2(len(nodes) + 1))) + 1):  # pointer jumping
            label = np.minimum(label, label[jump])
            jump = jump[jump]
        comp = label[n_in]
        n_comp = len(nodes)
        open_nodes = ~(has_pred & has_succ)
        closed = np.ones(n_comp, dtype=bool)
        closed[label[open_nodes]] = False
        a, b = p_in - centre, p_out - centre
        area = 0.5 * np.bincount(comp, np.cross(a, b) @ normal, minlength=n_comp)
        # winding number around the centre: summed signed angles of the segments in the plane
        ang = np.arctan2(np.cross(a, b) @ normal, np.einsum("ij,ij->i", a, b))
        winding = np.bincount(comp, ang, minlength=n_comp) / (2 * np.pi)
        return area, winding, comp, np.column_stack([e_in, e_out]), closed

    def section(self, centre: np.ndarray, normal: np.ndarray, misr: float):
        """The smallest closed contour around ``centre``: (area, crossed edge ids) or None."""
        for factor in SEARCH_RADII:
            tris = self.near(centre, normal, factor * misr)
            # keep the slab of triangles the plane can meet
            tris = tris[np.abs((self.centroids[tris] - centre) @ normal) <= self.tri_reach]
            if not len(tris):
                continue
            found = self.contours(centre, normal, tris)
            if found is None:
                continue
            area, winding, comp, seg_edges, closed = found
            around = np.flatnonzero(closed & (np.abs(winding) > 0.5))
            if len(around):
                best = around[np.argmin(np.abs(area[around]))]
                return abs(area[best]), seg_edges[comp == best]
            if closed[np.unique(comp)].all():
                return None  # closed contours only, none around the point: widening will not help
        return None


def slice_sections(
    surface: TriSurface,
    centres_cm: np.ndarray,
    normals: np.ndarray,
    misr_cm: np.ndarray,
    *,
    point_colour: np.ndarray | None = None,
    centerline_edges: np.ndarray | None = None,
    centerline_chain: np.ndarray | None = None,
    progress: Progress | None = None,
) -> Sections:
    """Slice ``surface`` at every centre with the plane normal to ``normals``.

    Args:
        surface: closed, outward-oriented triangulated surface [cm].
        centres_cm, normals: (n, 3) plane points [cm] and unit normals.
        misr_cm: (n,) maximum inscribed sphere radius, the search scale and the fallback.
        point_colour: optional (v,) colour of every surface vertex, counted per contour.
        centerline_edges, centerline_chain: optional (m, 2) centerline edges (point indices into
            ``centres_cm``) and (m,) chain id per edge; chains crossing inside the contour are counted.
    """
    progress = progress or Progress.silent()
    slicer = Slicer(surface, centres_cm)
    edges, _, _ = edge_table(surface.triangles)
    n = len(centres_cm)
    area = np.pi * misr_cm**2
    failed = np.ones(n, dtype=bool)
    n_colours = np.zeros(n, dtype=np.int64)
    n_chains = np.zeros(n, dtype=np.int64)
    if centerline_edges is not None:
        mid = 0.5 * (centres_cm[centerline_edges[:, 0]] + centres_cm[centerline_edges[:, 1]])
        half = 0.5 * np.linalg.norm(centres_cm[centerline_edges[:, 0]] - centres_cm[centerline_edges[:, 1]], axis=1)
        edge_tree = cKDTree(mid)
        edge_reach = float(half.max()) if len(half) else 0.0
    for i in range(n):
        if i % 64 == 0:
            progress.update(i / n)
        got = slicer.section(centres_cm[i], normals[i], float(misr_cm[i]))
        if got is None:
            continue
        a, seg_edges = got
        area[i], failed[i] = a, False
        if point_colour is not None:
            n_colours[i] = len(np.unique(point_colour[edges[np.unique(seg_edges)]]))
        if centerline_edges is not None:
            n_chains[i] = _chains_inside(
                slicer, edges, seg_edges, centres_cm, normals[i], centres_cm[i], centerline_edges,
                centerline_chain, edge_tree.query_ball_point(centres_cm[i], np.sqrt(a / np.pi) * 4 + edge_reach),
            )
    progress.update(1.0)
    return Sections(area, failed, n_colours, n_chains)


def merged_with_neighbour(area_cm2: np.ndarray, misr_cm: np.ndarray, on_branch: np.ndarray) -> np.ndarray:
    """Branch points whose contour also encloses a neighbouring lumen (area above
    ``MAX_AREA_TO_MISR_CIRCLE`` pi MISR^2). Junction points are left alone: there the merged
    section is the junction's own."""
    return on_branch & (area_cm2 > MAX_AREA_TO_MISR_CIRCLE * np.pi * misr_cm**2)


def _chains_inside(slicer: Slicer, edges: np.ndarray, seg_edges: np.ndarray, pts: np.ndarray,
                   normal: np.ndarray, centre: np.ndarray, cl_edges: np.ndarray, cl_chain: np.ndarray,
                   near: list[int]) -> int:
    """Distinct chains whose centerline crosses the plane inside the contour."""
    if not near:
        return 0
    near = np.asarray(near)
    e = cl_edges[near]
    da = (pts[e[:, 0]] - centre) @ normal
    db = (pts[e[:, 1]] - centre) @ normal
    cross = (da >= 0) != (db >= 0)
    if not cross.any():
        return 0
    w = da[cross] / (da[cross] - db[cross])
    q = pts[e[cross, 0]] + w[:, None] * (pts[e[cross, 1]] - pts[e[cross, 0]])
    # contour segments from their crossed mesh edges, rebuilt in the plane
    seg = []
    for k in range(2):
        ab = edges[seg_edges[:, k]]
        pa, pb = slicer.points[ab[:, 0]], slicer.points[ab[:, 1]]
        sa, sb = (pa - centre) @ normal, (pb - centre) @ normal
        seg.append(pa + (sa / (sa - sb))[:, None] * (pb - pa))
    a, b = seg[0][None] - q[:, None], seg[1][None] - q[:, None]  # (crossings, segments, 3)
    ang = np.arctan2(np.cross(a, b) @ normal, np.einsum("ijk,ijk->ij", a, b))
    inside = np.abs(ang.sum(axis=1)) > np.pi  # winding number of the contour around each crossing
    return len(np.unique(cl_chain[near[cross][inside]]))
