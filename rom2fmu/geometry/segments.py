"""Segments within branches: the ROM stage that turns a labelled centerline into vessel pieces.

Input is a ``LabelledCenterline`` (cm); output is a ``SegmentedTree``: for every branch its
area samples along the path and its segments (length, end areas, stenosis factor), the
junctions that join branches, and which branch end each cap sits on. Needs numpy, scipy and
pwlf only (no vtk), like everything downstream of the centerline.

Two ways to cut a branch (``../shared/docs/rom-pipeline.md`` section 5):

* automatic (the reference's default): relative minima of the area are stenoses, the
  lumen on both sides of each gives its healthy area; the stenosis factor of a (throat a_s, healthy
  a_0) pair is ``f = (a_0/a_s - 1)^2 / a_0^2`` [1/cm^4]. A branch stays one segment carrying
  the sum of f unless its largest stenosis has detected stenoses on both sides; then it is
  cut at the neighbouring minima into proximal, stenosis and distal segments. The
  reference's own pairing of minima with maxima is available (``reference_pairing``); it
  misses an isolated narrowing (see ``detect_stenoses``).
* ``n_segments``: breakpoints from a piecewise-linear least-squares fit of area against path
  (``pwlf``'s ``fitfast``, seeded so that a build is repeatable); each segment's stenosis
  factor comes from the smallest and largest area inside it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rom2fmu.errors import InputError
from rom2fmu.geometry.centerline_data import LabelledCenterline
from rom2fmu.geometry.stenoses import STENOSIS_MIN_AREA_REDUCTION, detect_stenoses, stenosis_factor
from rom2fmu.progress import Progress


@dataclass(frozen=True)
class Segment:
    """One piece of a branch, the unit that becomes a 0D vessel or a 1D segment.

    Attributes:
        branch: ``BranchId`` of the branch it belongs to.
        index: position within the branch, 0 at the upstream end.
        start_cm: path position of its upstream end, from the branch's first sample [cm]
            (negative for a first segment carried back into its junction).
        length_cm: length along the centerline [cm].
        area_in_cm2, area_out_cm2: lumen areas at its upstream and downstream ends [cm^2].
        stenosis_factor: f = (a_0/a_s - 1)^2 / a_0^2 [1/cm^4]; 0 without a stenosis.
        poiseuille_integral_per_cm3: the integral of ds / A(s)^2 over the segment's sampled
            areas [1/cm^3]; its Poiseuille resistance is 8 pi mu times this.
        stenosis: True for the middle segment of a branch cut around its largest stenosis.
    """

    branch: int
    index: int
    start_cm: float
    length_cm: float
    area_in_cm2: float
    area_out_cm2: float
    stenosis_factor: float
    poiseuille_integral_per_cm3: float
    stenosis: bool = False

    @property
    def name(self) -> str:
        """The vessel name used in every output: ``branch{B}_seg{s}``."""
        return f"branch{self.branch}_seg{self.index}"

    @property
    def end_cm(self) -> float:
        return self.start_cm + self.length_cm


@dataclass
class Branch:
    """A branch's samples in downstream order and its segments.

    Attributes:
        id: ``BranchId``.
        point_ids: centerline point indices, upstream to downstream.
        path_cm: arc length of each sample from the branch start [cm].
        area_cm2: lumen area of each sample [cm^2].
        points_cm: (k, 3) coordinates of the samples [cm].
        segments: the branch's segments, upstream to downstream.
        area_from_misr: (k,) True where slicing failed and the area is pi * MISR^2.
    """

    id: int
    point_ids: np.ndarray
    path_cm: np.ndarray
    area_cm2: np.ndarray
    points_cm: np.ndarray
    segments: list[Segment] = field(default_factory=list)
    area_from_misr: np.ndarray | None = None

    @property
    def length_cm(self) -> float:
        return float(self.path_cm[-1])

    def point_at(self, s_cm: float) -> np.ndarray:
        """Coordinates [cm] at path position ``s_cm``, interpolated between samples."""
        return np.array([np.interp(s_cm, self.path_cm, self.points_cm[:, k]) for k in range(3)])


@dataclass(frozen=True)
class Junction:
    """A junction between branches (static pressure continuous, mass conserved).

    Attributes:
        id: ``BifurcationId`` (or a negative id for two branches touching without junction points).
        inlets, outlets: ``BranchId`` s upstream and downstream of it.
    """

    id: int
    inlets: tuple[int, ...]
    outlets: tuple[int, ...]


@dataclass(frozen=True)
class CapEnd:
    """Where a cap sits: the branch and which of its ends (``"inlet"`` or ``"outlet"``)."""

    branch: int
    end: str


@dataclass
class SegmentedTree:
    """Branches cut into segments, their junctions and the caps at branch ends (all in cm).

    Attributes:
        branches: ``BranchId`` -> ``Branch``, in increasing id order.
        junctions: every junction with its inlet and outlet branches.
        caps: cap name -> ``CapEnd``; the inlet cap is at the inlet end of its branch.
        inlet: the inlet cap's name.
        mode: ``"automatic"`` or ``"pwlf N"``, for reports.
        source_unit: the length unit of the model's files (``LabelledCenterline.source_unit``).
        probes: the (BranchId, path position [cm]) where the tree was cut for output points.
    """

    branches: dict[int, Branch]
    junctions: list[Junction]
    caps: dict[str, CapEnd]
    inlet: str
    mode: str
    source_unit: str = "cm"
    probes: tuple[tuple[int, float], ...] = ()

    def probe_names(self) -> dict[str, tuple[Segment, str]]:
        """Every probe by its name ``branch<B>_at_<s>cm`` (4 significant digits) -> the segment
        end where it is read (``probe_end``)."""
        return {f"branch{int(b)}_at_{float(s):.4g}cm": self.probe_end(int(b), float(s)) for b, s in self.probes}

    @property
    def outlets(self) -> list[str]:
        """Outlet cap names in a stable (sorted) order."""
        return sorted(name for name in self.caps if name != self.inlet)

    @property
    def segments(self) -> list[Segment]:
        """All segments, branch by branch, upstream to downstream."""
        return [s for b in self.branches.values() for s in b.segments]

    def cap_segment(self, cap: str) -> Segment:
        """The segment whose free end is the cap."""
        end = self.caps[cap]
        segs = self.branches[end.branch].segments
        return segs[0] if end.end == "inlet" else segs[-1]

    def cap_area_cm2(self, cap: str) -> float:
        """Lumen area at the cap [cm^2] (the end area of its segment)."""
        seg = self.cap_segment(cap)
        return seg.area_in_cm2 if self.caps[cap].end == "inlet" else seg.area_out_cm2

    def probe_end(self, branch: int, s_cm: float) -> tuple[Segment, str]:
        """The segment end at path position ``s_cm`` of ``branch`` [cm] and which end it is
        (``"inlet"`` or ``"outlet"``): where a model's values at that place are read. A probe
        cut the branch there; the branch's ends need no cut. ``InputError`` (naming
        ``probes=``) when no segment end lies within ``PROBE_TOLERANCE_CM``."""
        br = self.branches.get(branch)
        if br is None:
            raise InputError(f"probes=({branch}, {s_cm:g}): no branch {branch}; branches are "
                             f"{', '.join(map(str, self.branches))}", option="probes")
        if abs(s_cm) <= PROBE_TOLERANCE_CM:  # the branch's start (its first segment may reach back further)
            return br.segments[0], "inlet"
        for seg in br.segments:
            if abs(seg.start_cm - s_cm) <= PROBE_TOLERANCE_CM:
                return seg, "inlet"
        last = br.segments[-1]
        if min(abs(last.end_cm - s_cm), abs(br.length_cm - s_cm)) <= PROBE_TOLERANCE_CM:
            return last, "outlet"
        raise InputError(f"branch {branch} at {s_cm:g} cm: no segment ends there; build with probes=({branch}, "
                         f"{s_cm:g}) to cut the branch there", option="probes")

    def position_of(self, point_cm: np.ndarray) -> tuple[int, float]:
        """The branch and path position [cm] on it nearest to ``point_cm`` (on the polyline of
        the branches' samples): where to put a probe for a point of the 3D model."""
        best = (np.inf, -1, 0.0)
        p = np.asarray(point_cm, dtype=float)
        for b in self.branches.values():
            a, d = b.points_cm[:-1], np.diff(b.points_cm, axis=0)
            t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0.0, 1.0)
            dist = np.linalg.norm(a + t[:, None] * d - p, axis=1)
            k = int(np.argmin(dist))
            if dist[k] < best[0]:
                best = (float(dist[k]), b.id, float(b.path_cm[k] + t[k] * (b.path_cm[k + 1] - b.path_cm[k])))
        return best[1], best[2]


def poiseuille_integral(path_cm: np.ndarray, area_cm2: np.ndarray, start: float, end: float) -> float:
    """The integral of ds / A^2 from ``start`` to ``end`` [1/cm^3], the area linear between samples.

    This, not the length over the square of a mean area, is the Poiseuille resistance of a
    lumen that changes along its length (over 8 pi mu): it does not depend on where the
    segment's ends fall, which the end-area formula of the reference does (a stenosis segment
    that carries its throat area over its whole length overstates the narrowing's resistance).
    """
    inside = (path_cm > start) & (path_cm < end)
    s = np.concatenate([[start], path_cm[inside], [end]])
    w = 1.0 / np.interp(s, path_cm, area_cm2) ** 2
    return float(0.5 * np.sum((w[1:] + w[:-1]) * np.diff(s)))


def _segment(branch: int, index: int, start: float, end: float, a_in: float, a_out: float,
             f: float, path_cm: np.ndarray, area_cm2: np.ndarray, stenosis: bool = False) -> Segment:
    return Segment(branch, index, float(start), float(end - start), float(a_in), float(a_out),
                   float(f), poiseuille_integral(path_cm, area_cm2, start, end), stenosis)


def automatic_segments(branch: int, path_cm: np.ndarray, area_cm2: np.ndarray,
                       reference_pairing: bool = False) -> list[Segment]:
    """Cut one branch at its largest stenosis, as the reference's automatic mode does.

    Proximal, stenosis and distal segments split at the throats next to the largest stenosis,
    with f = [sum before, largest, sum after]. The stenosis segment carries the throat area at
    both ends (the reference's choice: it keeps the narrowing's Poiseuille resistance); the
    proximal and distal segments end at the areas of the cut points. A side of the largest
    stenosis with no throat before the branch end is cut where the lumen has recovered (the
    area back within ``STENOSIS_MIN_AREA_REDUCTION`` of the healthy area on that side): the
    reference cut there at slicing-noise throats, which the noise threshold now drops, and an
    isolated narrowing keeps its own segment (and its 1D stenosis loss). No stenosis, or none
    whose narrowing leaves room for a proximal and a distal segment: one segment with the sum of f.
    """
    i_min, f = detect_stenoses(area_cm2, reference_pairing)
    length = path_cm[-1]
    whole = [_segment(branch, 0, 0.0, length, area_cm2[0], area_cm2[-1], f.sum(), path_cm, area_cm2)]
    if not len(f):
        return whole
    i = int(np.argmax(f))
    throat = int(i_min[i])
    if reference_pairing or len(i_min) >= 3:
        if len(f) < 3 or i == 0 or i == len(f) - 1:
            return whole
        before, after = int(i_min[i - 1]), int(i_min[i + 1])
    else:
        before = int(i_min[i - 1]) if i > 0 else _recovered(area_cm2, throat, -1)
        after = int(i_min[i + 1]) if i < len(f) - 1 else _recovered(area_cm2, throat, 1)
    if not 0 < before < throat < after < len(area_cm2) - 1:
        return whole
    return [
        _segment(branch, 0, 0.0, path_cm[before], area_cm2[0], area_cm2[before], f[:i].sum(), path_cm, area_cm2),
        _segment(branch, 1, path_cm[before], path_cm[after], area_cm2[throat], area_cm2[throat], f[i], path_cm,
                 area_cm2, stenosis=True),
        _segment(branch, 2, path_cm[after], length, area_cm2[after], area_cm2[-1], f[i + 1:].sum(), path_cm,
                 area_cm2),
    ]


def _recovered(area_cm2: np.ndarray, throat: int, step: int) -> int:
    """The first sample from ``throat`` in direction ``step`` (-1 or 1) where the area is back
    within ``STENOSIS_MIN_AREA_REDUCTION`` of the largest area on that side (0 or the last
    index when it never is)."""
    side = area_cm2[throat::step] if step > 0 else area_cm2[throat::-1]
    healthy = side.max()
    back = np.flatnonzero(side >= (1.0 - STENOSIS_MIN_AREA_REDUCTION) * healthy)
    k = int(back[0]) if len(back) else len(side) - 1
    return throat + step * k


def fitted_segments(branch: int, path_cm: np.ndarray, area_cm2: np.ndarray, n: int,
                    seed: int = 0) -> list[Segment]:
    """Cut one branch into ``n`` segments at the breakpoints of a piecewise-linear area fit.

    Each segment's end areas are the sampled area interpolated at its breakpoints, and its
    stenosis factor comes from the smallest and largest area inside it (ends included); 0 when
    they differ by no more than ``STENOSIS_MIN_AREA_REDUCTION`` (slicing noise).
    Short branches with fewer than ``n + 1`` samples get one segment per sample interval.
    """
    import pwlf

    n = min(n, len(path_cm) - 1)
    if n <= 1:
        breaks = np.array([0.0, path_cm[-1]])
    else:
        fit = pwlf.PiecewiseLinFit(path_cm, area_cm2, seed=seed)
        breaks = np.sort(np.clip(np.asarray(fit.fitfast(n, pop=3), dtype=float), 0.0, path_cm[-1]))
        breaks[0], breaks[-1] = 0.0, path_cm[-1]
        breaks = breaks[np.concatenate([[True], np.diff(breaks) > 1e-9 * path_cm[-1]])]
        breaks[-1] = path_cm[-1]
    ends = np.interp(breaks, path_cm, area_cm2)
    segments = []
    for k in range(len(breaks) - 1):
        inside = (path_cm > breaks[k]) & (path_cm < breaks[k + 1])
        a = np.concatenate([[ends[k]], area_cm2[inside], [ends[k + 1]]])
        noise = a.min() >= (1.0 - STENOSIS_MIN_AREA_REDUCTION) * a.max()  # slicing noise, as in detect_stenoses
        f = 0.0 if noise else float(stenosis_factor(a.max(), a.min()))
        segments.append(_segment(branch, k, breaks[k], breaks[k + 1], ends[k], ends[k + 1], f, path_cm, area_cm2))
    return segments


def _branch_order(cl: LabelledCenterline, points: np.ndarray, b: int) -> np.ndarray:
    """The points of branch ``b`` as one chain, upstream to downstream (edges point downstream)."""
    e = cl.edges
    internal = e[(cl.branch_id[e[:, 0]] == b) & (cl.branch_id[e[:, 1]] == b)]
    nxt = dict(zip(internal[:, 0].tolist(), internal[:, 1].tolist()))
    starts = np.setdiff1d(points, internal[:, 1])
    if len(starts) != 1 or len(nxt) != len(points) - 1:
        raise InputError(
            f"centerline: branch {b}: its {len(points)} points do not form one chain; "
            "relabel the centerline so that each BranchId is a single unbranched line"
        )
    order = [int(starts[0])]
    while order[-1] in nxt:
        order.append(nxt[order[-1]])
    if len(order) != len(points):
        raise InputError(f"centerline: branch {b}: its points are not connected in one line; "
                         "relabel the centerline")
    return np.array(order, dtype=np.int64)


def _junctions(cl: LabelledCenterline) -> list[Junction]:
    e = cl.edges
    bu, bv = cl.branch_id[e[:, 0]], cl.branch_id[e[:, 1]]
    ins: dict[int, set[int]] = {}
    outs: dict[int, set[int]] = {}
    into = (bu >= 0) & (bv < 0)
    for j, b in zip(cl.bifurcation_id[e[into, 1]], bu[into]):
        ins.setdefault(int(j), set()).add(int(b))
    out_of = (bu < 0) & (bv >= 0)
    for j, b in zip(cl.bifurcation_id[e[out_of, 0]], bv[out_of]):
        outs.setdefault(int(j), set()).add(int(b))
    # two branches touching directly (no junction point between them): a junction of their own
    direct = (bu >= 0) & (bv >= 0) & (bu != bv)
    for b_up, b_down in zip(bu[direct], bv[direct]):
        key = -1 - int(b_up)
        ins.setdefault(key, set()).add(int(b_up))
        outs.setdefault(key, set()).add(int(b_down))
    junctions = []
    for j in sorted(set(ins) | set(outs), key=lambda k: (k < 0, abs(k))):
        if not ins.get(j) or not outs.get(j):
            raise InputError(
                f"centerline: junction {j}: it has {len(ins.get(j, ()))} inlet and "
                f"{len(outs.get(j, ()))} outlet branches; every junction needs both; "
                "check the branch/junction labelling (BranchId, BifurcationId)"
            )
        junctions.append(Junction(j, tuple(sorted(ins[j])), tuple(sorted(outs[j]))))
    return junctions


#: A probe this close to an existing segment end [cm] is read there instead of cutting a
#: sliver of a segment.
PROBE_TOLERANCE_CM = 1e-6


def cut_at(segments: list[Segment], at_cm: list[float], path_cm: np.ndarray,
           area_cm2: np.ndarray) -> list[Segment]:
    """The branch's segments cut at the path positions ``at_cm`` (probes) [cm], renumbered.

    Each piece gets the sampled area at its new ends and its own Poiseuille integral. A cut
    segment's stenosis (factor and flag) stays with the piece holding its narrowest sample;
    the other pieces are healthy (the cut is a place to read values, not a change of the
    lumen's loss). Positions within ``PROBE_TOLERANCE_CM`` of an existing end cut nothing.
    """
    out: list[Segment] = []
    for seg in segments:
        cuts = sorted(x for x in at_cm if seg.start_cm + PROBE_TOLERANCE_CM < x < seg.end_cm - PROBE_TOLERANCE_CM)
        if not cuts:
            out.append(seg)
            continue
        ends = [seg.start_cm, *cuts, seg.end_cm]
        inside = (path_cm >= seg.start_cm) & (path_cm <= seg.end_cm)
        throat = float(path_cm[inside][np.argmin(area_cm2[inside])]) if inside.any() else seg.start_cm
        areas = np.interp(ends, path_cm, area_cm2)
        areas[0], areas[-1] = seg.area_in_cm2, seg.area_out_cm2
        narrowest = min(int(np.searchsorted(ends, throat, side="right")) - 1, len(cuts))
        for k, (a, b) in enumerate(zip(ends[:-1], ends[1:])):
            out.append(_segment(seg.branch, 0, a, b, areas[k], areas[k + 1],
                                seg.stenosis_factor if k == narrowest else 0.0, path_cm, area_cm2,
                                seg.stenosis and k == narrowest))
    return [Segment(s.branch, k, s.start_cm, s.length_cm, s.area_in_cm2, s.area_out_cm2, s.stenosis_factor,
                    s.poiseuille_integral_per_cm3, s.stenosis) for k, s in enumerate(out)]


def junction_reaches(cl: LabelledCenterline, junctions: list[Junction],
                     branches: dict[int, Branch]) -> dict[tuple[int, str], float]:
    """(BranchId, "outlet" or "inlet") -> centerline length [cm] from that branch end to the
    centre of its junction: the junction's fork point nearest the inlet (where the centerlines
    part). Junctions without a fork (two branches touching) reach 0."""
    n = cl.n_points
    e = cl.edges
    parent = np.full(n, -1)
    parent[e[:, 1]] = e[:, 0]
    step = np.zeros(n)
    step[e[:, 1]] = np.linalg.norm(cl.points_cm[e[:, 1]] - cl.points_cm[e[:, 0]], axis=1)
    children = np.bincount(e[:, 0], minlength=n)

    def up(descendant: int, ancestor: int) -> float:
        """Length of the downstream chain from ``ancestor`` to ``descendant`` (0 if not on it)."""
        length, k = 0.0, descendant
        while k != ancestor:
            if parent[k] < 0:
                return 0.0
            length += step[k]
            k = int(parent[k])
        return length

    def depth(k: int) -> int:
        d = 0
        while parent[k] >= 0:
            k, d = int(parent[k]), d + 1
        return d

    out: dict[tuple[int, str], float] = {}
    for j in junctions:
        members = np.flatnonzero((cl.bifurcation_id == j.id) & (cl.branch_id < 0)) if j.id >= 0 else []
        # the fork lies in the junction region, or (in a coarse labelling) at the inlet branch's end
        candidates = [*members, *(int(branches[b].point_ids[-1]) for b in j.inlets)]
        forks = [int(k) for k in candidates if children[k] > 1]
        if not forks:
            continue
        centre = min(forks, key=depth)
        for b in j.inlets:
            out[(b, "outlet")] = float(up(centre, int(branches[b].point_ids[-1])))
        for b in j.outlets:
            out[(b, "inlet")] = float(up(int(branches[b].point_ids[0]), centre))
    return out


def extended_into_junctions(tree: SegmentedTree, cl: LabelledCenterline) -> SegmentedTree:
    """The tree with every branch end at a junction carried on to the junction's centre
    (``junction_reaches``): the last segment of a junction's inlet branch and the first of each
    outlet branch longer by that reach, at the area of their end there (the junction region's
    sections cross more than one vessel and are no vessel's lumen). The vessels then keep the
    length, and so the volume, compliance, resistance and inertance, that a point junction drops
    (for the Boileau aortic bifurcation 0.4 cm of the aorta and 1.2 cm of each iliac, 9 % of
    the vessels' compliance). An outlet branch's first segment then starts at a negative path
    position (before the branch's first sample)."""
    reach = junction_reaches(cl, tree.junctions, tree.branches)
    for b, br in tree.branches.items():
        segs = list(br.segments)
        d_in, d_out = reach.get((b, "inlet"), 0.0), reach.get((b, "outlet"), 0.0)
        if d_in > 0:
            s = segs[0]
            segs[0] = Segment(s.branch, s.index, s.start_cm - d_in, s.length_cm + d_in, s.area_in_cm2,
                              s.area_out_cm2, s.stenosis_factor,
                              float(s.poiseuille_integral_per_cm3 + d_in / s.area_in_cm2 ** 2), s.stenosis)
        if d_out > 0:
            s = segs[-1]
            segs[-1] = Segment(s.branch, s.index, s.start_cm, s.length_cm + d_out, s.area_in_cm2,
                               s.area_out_cm2, s.stenosis_factor,
                               float(s.poiseuille_integral_per_cm3 + d_out / s.area_out_cm2 ** 2), s.stenosis)
        br.segments = segs
    return tree


#: Most pwlf segments per branch: the global fit's cost grows steeply with the count (minutes
#: for 50 on a long branch), and a 0D segment shorter than a few radii models nothing more.
MAX_SEGMENTS = 50


def segment_centerline(cl: LabelledCenterline, n_segments: int | None = None,
                       seed: int = 0, reference_pairing: bool = False,
                       progress: Progress | None = None,
                       probes: tuple[tuple[int, float], ...] = (),
                       extend_into_junctions: bool = True) -> SegmentedTree:
    """Sample every branch of ``cl`` and cut it into segments.

    Args:
        cl: the labelled centerline (cm).
        n_segments: ``None`` for automatic stenosis detection, else segments per branch (pwlf).
        seed: seed of pwlf's stochastic fit (only with ``n_segments``).
        reference_pairing: pair throats with maxima as the reference does (automatic mode).
        progress: reports the fraction of branches done (the pwlf fits take a while).
        probes: (BranchId, path position from the branch's start [cm]) where a segment must
            end (``cut_at``), so that the models have values there (``SegmentedTree.probe_end``).
        extend_into_junctions: carry the branches on to their junctions' centres
            (``extended_into_junctions``; default) instead of ending them where the junction
            region starts (False: the paper's point junctions).
    Raises:
        InputError: a branch that is not one chain, a junction without inlet or outlet, a cap
            not at a branch end, or a branch end that is neither a cap nor a junction; a probe
            on no branch or outside its branch.
    """
    if n_segments is not None and not 1 <= n_segments <= MAX_SEGMENTS:
        raise InputError(f"segments={n_segments}: must be 1 to {MAX_SEGMENTS}; give a number in that range "
                         "(or leave it out for automatic stenosis detection)", option="segments")
    branch_ids = sorted(int(b) for b in np.unique(cl.branch_id) if b >= 0)
    if not branch_ids:
        raise InputError("centerline: no branch points (all BranchId < 0); check the labelling")
    unknown = sorted({int(pb) for pb, _ in probes} - set(branch_ids))
    if unknown:
        raise InputError(f"probes=({unknown[0]}, ...): no branch {unknown[0]}; branches are "
                         f"{', '.join(map(str, branch_ids))}", option="probes")
    progress = progress or Progress.silent()
    branches: dict[int, Branch] = {}
    for k, b in enumerate(branch_ids):
        progress.update(k / len(branch_ids))
        pts = _branch_order(cl, np.flatnonzero(cl.branch_id == b), b)
        if len(pts) < 2:
            raise InputError(f"centerline: branch {b}: has a single point; it needs at least two "
                             "to have a length; relabel the centerline or resample it more finely")
        path = cl.path_cm[pts] - cl.path_cm[pts[0]]
        area = cl.area_cm2[pts]
        if not np.all(np.diff(path) > 0):
            raise InputError(f"centerline: branch {b}: Path does not increase downstream; "
                             "recompute the Path array (arc length from the branch start)")
        if not np.all(np.isfinite(area)) or np.any(area <= 0):
            raise InputError(f"centerline: branch {b}: CenterlineSectionArea has non-positive or "
                             "non-finite values; recompute the cross-sections")
        segs = (automatic_segments(b, path, area, reference_pairing) if n_segments is None
                else fitted_segments(b, path, area, n_segments, seed))
        at = [float(s) for pb, s in probes if int(pb) == b]
        for s in at:
            if not -PROBE_TOLERANCE_CM <= s <= path[-1] + PROBE_TOLERANCE_CM:
                raise InputError(f"probes=({b}, {s:g}): outside branch {b} (0 to {path[-1]:.6g} cm); "
                                 "give a distance from the branch's start within its length", option="probes")
        segs = cut_at(segs, at, path, area) if at else segs
        branches[b] = Branch(b, pts, path, area, cl.points_cm[pts], segs, cl.area_from_misr[pts])

    caps: dict[str, CapEnd] = {}
    for name, p in cl.caps.items():
        b = int(cl.branch_id[p])
        br = branches.get(b)
        if br is None:
            raise InputError(f"centerline: cap {name}: its end point lies in junction "
                             f"{int(cl.bifurcation_id[p])}, not on a branch; relabel so that cap ends are branch points")
        if p == br.point_ids[0]:
            caps[name] = CapEnd(b, "inlet")
        elif p == br.point_ids[-1]:
            caps[name] = CapEnd(b, "outlet")
        else:
            raise InputError(f"centerline: cap {name}: point {p} is inside branch {b}, not at an end; "
                             "check the cap point ids")
    if caps.get(cl.inlet, CapEnd(-1, "")).end != "inlet":
        raise InputError(f"centerline: inlet cap {cl.inlet}: not at the upstream end of a branch; "
                         "name the inlet with inlet=")

    junctions = _junctions(cl)
    fed = {b for j in junctions for b in j.outlets}
    feeding = {b for j in junctions for b in j.inlets}
    for b in branch_ids:
        ends = {c.end for c in caps.values() if c.branch == b}
        if b not in fed and "inlet" not in ends:
            raise InputError(f"centerline: branch {b}: its upstream end is neither the inlet nor a "
                             "junction outlet; check the labelling (is the tree connected?)")
        if b not in feeding and "outlet" not in ends:
            raise InputError(f"centerline: branch {b}: its downstream end is neither a cap nor a "
                             "junction; check the labelling or the caps")
    mode = "automatic" if n_segments is None else f"pwlf {n_segments}"
    tree = SegmentedTree(branches, junctions, caps, cl.inlet, mode, cl.source_unit,
                         tuple((int(b), float(x)) for b, x in probes))
    return extended_into_junctions(tree, cl) if extend_into_junctions else tree
