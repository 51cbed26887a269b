"""Branches and junctions: label the centerline tree by the paper's method.

1. Colour every surface vertex by the chain (unbranched run of the tree) of its nearest
   centerline point.
2. A centerline point is a junction point if its section crosses more than one colour, or if
   more than one chain crosses its section plane inside the contour (``sections``).
3. Clean-up: every bifurcation point of the tree is a junction point; junction regions
   without a bifurcation point (a bend that crossed colours) become branch; short runs of
   branch points between junction points (fewer than ``MIN_BRANCH_POINTS``, the paper's rule
   that isolated branch points between junction points become junction) become junction, and
   so do branches between two junctions shorter than ``SHORT_BRANCH_RADII`` of their radius
   (the same rule measured in length, so that it does not depend on the point spacing); the
   two points next to each cap are branch.
4. Connected regions get ids in downstream order: ``BranchId`` 0 at the inlet,
   ``BifurcationId`` for junctions (any number of outlets); ``Path`` is the arc length from
   each region's upstream end.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from rom2fmu.geometry.centerlines import CenterlineTree

MIN_BRANCH_POINTS = 3
CAP_BRANCH_POINTS = 2
# A branch between two junctions shorter than this many times its (median inscribed) radius
# merges the two junctions into one. Pfaller et al. 2022 (``../shared/docs/rom-pipeline.md``
# section 4) name closely spaced junctions as a source of large errors and clean up isolated
# branch points between junction points; such a stub is no vessel: shorter than its radius,
# its Poiseuille resistance and inertance are a small part of the junction's own losses, and as
# a 0D vessel of its own it adds two junctions of zero size in place of one real one (as the
# 0.069 cm branch between two close forks of issue 14's cerebral tree did).
SHORT_BRANCH_RADII = 1.0


def chain_of_points(tree: CenterlineTree) -> tuple[np.ndarray, list[np.ndarray]]:
    """Chain id of every point (a bifurcation point belongs to the chain ending at it)."""
    chains = tree.chains()
    chain = np.full(tree.n_points, -1)
    for k, run in enumerate(chains):
        chain[run[1:]] = k
    chain[0] = chain[chains[0][1]] if len(chains) else 0
    return chain, chains


def colour_surface(surface_points_cm: np.ndarray, tree: CenterlineTree, chain: np.ndarray) -> np.ndarray:
    """Colour of each surface vertex: the chain of its nearest centerline point."""
    _, nearest = cKDTree(tree.points_cm).query(surface_points_cm)
    return chain[nearest]


def edge_chain(tree: CenterlineTree, chain: np.ndarray) -> np.ndarray:
    """Chain of each tree edge (parent, child): the child's chain."""
    return chain[tree.edges[:, 1]]


@dataclass
class Labels:
    """Per point ``BranchId``, ``BifurcationId`` and ``Path`` [cm]; see the module docstring."""

    branch_id: np.ndarray
    bifurcation_id: np.ndarray
    path_cm: np.ndarray


def _regions(tree: CenterlineTree, mask: np.ndarray) -> np.ndarray:
    """Connected components (over tree edges) of the points in ``mask``; -1 elsewhere."""
    e = tree.edges
    keep = mask[e[:, 0]] & mask[e[:, 1]]
    n = tree.n_points
    graph = coo_matrix((np.ones(keep.sum()), (e[keep, 0], e[keep, 1])), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    out = np.full(n, -1)
    _, out[mask] = np.unique(comp[mask], return_inverse=True)
    return out


def junction_mask(tree: CenterlineTree, n_colours: np.ndarray, n_chains: np.ndarray) -> np.ndarray:
    """Junction points from the slice criteria, after the clean-up rules."""
    junction = (n_colours > 1) | (n_chains > 1)
    forks = tree.n_children() > 1
    junction |= forks
    # regions without a fork are bends that crossed colours, not junctions
    regions = _regions(tree, junction)
    has_fork = np.zeros(regions.max() + 2, dtype=bool)
    has_fork[regions[forks]] = True
    junction &= (regions >= 0) & has_fork[np.maximum(regions, 0)]
    # short branch runs squeezed between junction points join the junction
    caps = np.zeros(tree.n_points, dtype=bool)
    caps[list(tree.caps.values())] = True
    branch_regions = _regions(tree, ~junction)
    sizes = np.bincount(branch_regions[branch_regions >= 0], minlength=1)
    with_cap = np.zeros(len(sizes), dtype=bool)
    with_cap[branch_regions[caps & ~junction]] = True
    short = ((sizes < MIN_BRANCH_POINTS) | _shorter_than_radius(tree, branch_regions, len(sizes))) & ~with_cap
    junction |= (branch_regions >= 0) & short[np.maximum(branch_regions, 0)]
    # the points next to each cap are branch
    for run in _cap_runs(tree, CAP_BRANCH_POINTS):
        junction[run] = False
    junction[forks] = True
    return junction


def _shorter_than_radius(tree: CenterlineTree, regions: np.ndarray, n_regions: int) -> np.ndarray:
    """Per region: its length along the tree is below ``SHORT_BRANCH_RADII`` median MISRs.

    The length counts the edges into and out of the region (to the junction points on both
    sides), as the branch's vessel would once its ends are joined to the junctions."""
    s = tree.arc_length_cm()
    inside = regions >= 0
    lo = np.full(n_regions, np.inf)
    hi = np.full(n_regions, -np.inf)
    child = np.flatnonzero(tree.parent >= 0)
    edge_region = np.where(inside[child], regions[child], regions[tree.parent[child]])  # edges touching a region
    touching = edge_region >= 0
    np.minimum.at(lo, edge_region[touching], s[tree.parent[child[touching]]])
    np.maximum.at(hi, edge_region[touching], s[child[touching]])
    radius = np.array([np.median(tree.misr_cm[regions == r]) for r in range(n_regions)])
    return hi - lo < SHORT_BRANCH_RADII * radius


def _cap_runs(tree: CenterlineTree, n: int) -> list[list[int]]:
    """For each cap, its point and the next ``n - 1`` points into the tree (stopping at forks)."""
    kids = np.bincount(tree.parent[tree.parent >= 0], minlength=tree.n_points)
    only_child = np.full(tree.n_points, -1)
    single = np.flatnonzero(tree.parent >= 0)
    only_child[tree.parent[single]] = single  # valid where kids == 1
    runs = []
    for name, idx in tree.caps.items():
        run = [idx]
        while len(run) < n:
            k = run[-1]
            nxt = (only_child[k] if kids[k] == 1 else -1) if name == tree.inlet else tree.parent[k]
            if nxt < 0 or kids[nxt] > 1:
                break
            run.append(int(nxt))
        runs.append(run)
    return runs


def label_tree(tree: CenterlineTree, junction: np.ndarray) -> Labels:
    """Ids in downstream order and per-region arc length from the region's upstream end.

    Regions (branches and junctions together) are ordered by their depth in the region tree,
    then by the first source centerline passing through them (SimVascular's order), so ids
    increase downstream and sibling branches follow the outlet order.
    """
    s = tree.arc_length_cm()
    branch_regions = _regions(tree, ~junction)
    junction_regions = _regions(tree, junction)
    nb = branch_regions.max() + 1
    region = np.where(junction, nb + junction_regions, branch_regions)  # one numbering for both
    n_reg = region.max() + 1
    start = np.full(n_reg, -1)
    for i in np.argsort(s, kind="stable")[::-1]:  # ends up at each region's least-s point
        start[region[i]] = i
    depth = np.zeros(n_reg, dtype=np.int64)
    for r in np.argsort(s[start], kind="stable"):
        up = tree.parent[start[r]]
        depth[r] = 0 if up < 0 else depth[region[up]] + 1
    first_line = np.argmax(tree.centerline_id[start] > 0, axis=1)
    order = np.lexsort((first_line, depth))
    branch_id = np.full(tree.n_points, -1)
    bif_id = np.full(tree.n_points, -1)
    is_branch = order < nb
    rank = np.empty(n_reg, dtype=np.int64)
    rank[order[is_branch]] = np.arange(is_branch.sum())
    rank[order[~is_branch]] = np.arange((~is_branch).sum())
    branch_id[~junction] = rank[region[~junction]]
    bif_id[junction] = rank[region[junction]]
    path = s - s[start[region]]
    return Labels(branch_id, bif_id, path)
