"""Segments within branches: stenosis detection, pwlf breakpoints, tree topology (analytic and real data)."""
from __future__ import annotations

import numpy as np
import pytest

from rom2fmu.errors import InputError
from rom2fmu.geometry.centerline_data import LabelledCenterline
from rom2fmu.geometry.segments import (
    automatic_segments,
    detect_stenoses,
    fitted_segments,
    segment_centerline,
    stenosis_factor,
)


def dips(s: np.ndarray, centres: list[float], depths: list[float], base: float = 2.0,
         width: float = 0.15) -> np.ndarray:
    """A baseline area with narrow Gaussian narrowings (well separated: tails below 1e-12)."""
    a = np.full_like(s, base)
    for c, d in zip(centres, depths):
        a -= d * np.exp(-0.5 * ((s - c) / width) ** 2)
    return a


def test_stenosis_factor_is_young_tsai_and_symmetric():
    # (a0/as - 1)^2 / a0^2 with a0 = 2, as = 0.5: (4 - 1)^2 / 4
    assert stenosis_factor(2.0, 0.5) == pytest.approx(2.25, rel=1e-14)
    assert stenosis_factor(0.5, 2.0) == pytest.approx(2.25, rel=1e-14)  # the reference's swapped naming


def test_isolated_stenosis_is_found_where_the_reference_pairing_misses_it():
    s = np.linspace(0.0, 10.0, 1001)
    a = dips(s, [5.0], [1.5])
    i_min, f = detect_stenoses(a)
    assert s[i_min].tolist() == [5.0]
    assert f[0] == pytest.approx(float(stenosis_factor(2.0, 0.5)), rel=1e-9)
    _, f_ref = detect_stenoses(a, reference_pairing=True)
    assert f_ref.size == 0  # one minimum, no interior maximum: the reference drops it
    # alone in the branch it still gets its own segment, cut where the lumen is back within 5 %
    # of the healthy area on each side (the dip's ends), so a 1D model gets its stenosis loss
    prox, sten, dist = automatic_segments(0, s, a)
    assert [x.stenosis for x in (prox, sten, dist)] == [False, True, False]
    assert sten.stenosis_factor == pytest.approx(2.25, rel=1e-9) and prox.stenosis_factor == dist.stenosis_factor == 0
    assert sten.area_in_cm2 == sten.area_out_cm2 == pytest.approx(0.5)
    for x in (prox, dist):
        assert 0.95 * 2.0 <= max(x.area_in_cm2, x.area_out_cm2) and min(x.area_in_cm2, x.area_out_cm2) <= 2.0
    assert prox.length_cm + sten.length_cm + dist.length_cm == pytest.approx(10.0)
    assert 4.0 < prox.length_cm < 5.0 and sten.start_cm + sten.length_cm / 2 == pytest.approx(5.0, abs=0.01)


def test_largest_middle_stenosis_splits_the_branch_in_three():
    s = np.linspace(0.0, 20.0, 2001)  # samples every 0.01 cm, dips centred on samples
    centres, depths = [4.0, 8.0, 12.0, 16.0], [0.5, 1.6, 0.8, 0.3]
    a = dips(s, centres, depths)
    f = [float(stenosis_factor(2.0, 2.0 - d)) for d in depths]
    segs = automatic_segments(3, s, a)
    assert [x.name for x in segs] == ["branch3_seg0", "branch3_seg1", "branch3_seg2"]
    assert [x.stenosis for x in segs] == [False, True, False]
    assert [x.start_cm for x in segs] == pytest.approx([0.0, 4.0, 12.0])
    assert [x.length_cm for x in segs] == pytest.approx([4.0, 8.0, 8.0])
    assert [x.stenosis_factor for x in segs] == pytest.approx([f[0], f[1], f[2] + f[3]], rel=1e-9)
    assert (segs[0].area_in_cm2, segs[0].area_out_cm2) == pytest.approx((2.0, 1.5))
    assert (segs[1].area_in_cm2, segs[1].area_out_cm2) == pytest.approx((0.4, 0.4))  # the throat
    assert (segs[2].area_in_cm2, segs[2].area_out_cm2) == pytest.approx((1.2, 2.0))
    # largest stenosis at an end: one segment with the sum
    (one,) = automatic_segments(0, s, dips(s, centres, [1.6, 0.5, 0.8, 0.3]))
    assert one.stenosis_factor == pytest.approx(sum(float(stenosis_factor(2.0, 2.0 - d)) for d in [1.6, 0.5, 0.8, 0.3]))


def test_pairings_on_a_zigzag_with_known_extrema():
    s = np.linspace(0.0, 20.0, 2001)
    knots = [0, 2, 4, 6, 8, 10, 12, 14, 16, 20]
    a = np.interp(s, knots, [2.0, 2.5, 1.5, 2.4, 0.4, 2.3, 1.2, 2.2, 1.7, 2.0])
    i_min, f = detect_stenoses(a, reference_pairing=True)
    # 4 maxima, 4 minima: paired in order, maximum k with minimum k
    assert s[i_min].tolist() == [4.0, 8.0, 12.0, 16.0]
    assert f == pytest.approx(stenosis_factor([2.5, 2.4, 2.3, 2.2], [1.5, 0.4, 1.2, 1.7]), rel=1e-12)
    # both sides: the smaller of the largest areas before and after each throat
    _, f_both = detect_stenoses(a)
    assert f_both == pytest.approx(stenosis_factor([2.4, 2.3, 2.2, 2.0], [1.5, 0.4, 1.2, 1.7]), rel=1e-12)
    # starting downhill adds a minimum first: 5 minima, 4 maxima, the reference drops the last
    b = np.interp(s, [0, 1] + knots[1:], [2.0, 1.9, 2.5, 1.5, 2.4, 0.4, 2.3, 1.2, 2.2, 1.7, 2.0])
    i_min, f = detect_stenoses(b, reference_pairing=True)
    assert s[i_min].tolist() == [1.0, 4.0, 8.0, 12.0]
    assert f == pytest.approx(stenosis_factor([2.5, 2.4, 2.3, 2.2], [1.9, 1.5, 0.4, 1.2]), rel=1e-12)


def test_pwlf_breakpoints_of_a_piecewise_linear_area():
    s = np.linspace(0.0, 10.0, 201)
    a = np.interp(s, [0.0, 4.0, 6.0, 10.0], [3.0, 3.0, 1.0, 1.0])
    segs = fitted_segments(1, s, a, 3, seed=1)
    assert len(segs) == 3
    assert [x.start_cm for x in segs] == pytest.approx([0.0, 4.0, 6.0], abs=0.02)
    assert sum(x.length_cm for x in segs) == pytest.approx(10.0)
    assert [x.area_in_cm2 for x in segs] == pytest.approx([3.0, 3.0, 1.0], abs=0.02)
    assert segs[0].stenosis_factor == pytest.approx(0.0, abs=1e-4)
    assert segs[1].stenosis_factor == pytest.approx(float(stenosis_factor(3.0, 1.0)), rel=0.03)
    # end areas are continuous from segment to segment
    assert all(u.area_out_cm2 == v.area_in_cm2 for u, v in zip(segs[:-1], segs[1:]))


def y_centerline(n0: int = 11, nj: int = 3, n1: int = 9, n2: int = 7) -> LabelledCenterline:
    """A Y: branch 0 along z (1 cm spacing, area 4), a junction, branches 1 and 2 (area 2, 1.5)."""
    pts, bid, jid, path, area, edges, caps = [], [], [], [], [], [], {}

    def add(p, b, j, s, a):
        pts.append(p)
        bid.append(b)
        jid.append(j)
        path.append(s)
        area.append(a)
        return len(pts) - 1

    prev = None
    for k in range(n0):
        i = add((0.0, 0.0, -float(k)), 0, -1, float(k), 4.0)
        if prev is not None:
            edges.append((prev, i))
        prev = i
    caps["in"] = 0
    z0 = -(n0 - 1.0)
    last0 = prev
    for sign, b, n, a_b, name in ((1.0, 1, n1, 2.0, "right"), (-1.0, 2, n2, 1.5, "left")):
        prev = last0
        for k in range(nj):
            i = add((sign * 0.1 * (k + 1), 0.0, z0 - 0.5 * (k + 1)), -1, 0, 0.5 * k, 3.0)
            edges.append((prev, i))
            prev = i
        for k in range(n):
            i = add((sign * (1.0 + k), 0.0, z0 - 2.0 - k), b, -1, float(k) * np.sqrt(2.0), a_b)
            edges.append((prev, i))
            prev = i
        caps[name] = prev
    n = len(pts)
    return LabelledCenterline(
        points_cm=np.array(pts), edges=np.array(edges), branch_id=np.array(bid),
        bifurcation_id=np.array(jid), path_cm=np.array(path), global_node_id=np.arange(n),
        centerline_id=np.ones((n, 2), dtype=int), area_cm2=np.array(area), misr_cm=np.sqrt(np.array(area) / np.pi),
        area_from_misr=np.zeros(n, dtype=bool), caps=caps, inlet="in",
    )


def test_tree_topology_lengths_and_caps():
    tree = segment_centerline(y_centerline())
    assert sorted(tree.branches) == [0, 1, 2]
    assert [(j.inlets, j.outlets) for j in tree.junctions] == [((0,), (1, 2))]
    assert {c: (e.branch, e.end) for c, e in tree.caps.items()} == {
        "in": (0, "inlet"), "right": (1, "outlet"), "left": (2, "outlet")}
    assert tree.outlets == ["left", "right"]
    assert [b.length_cm for b in tree.branches.values()] == pytest.approx([10.0, 8 * np.sqrt(2), 6 * np.sqrt(2)])
    assert tree.cap_area_cm2("right") == 2.0 and tree.cap_area_cm2("left") == 1.5
    assert [s.stenosis_factor for s in tree.segments] == [0.0, 0.0, 0.0]  # constant areas


def test_bad_labelling_is_an_input_error():
    cl = y_centerline()
    cl.caps["right"] = int(np.flatnonzero(cl.bifurcation_id == 0)[0])
    with pytest.raises(InputError, match="cap right: .*junction"):
        segment_centerline(cl)
    cl = y_centerline()
    cl.caps["right"] = int(np.flatnonzero(cl.branch_id == 1)[3])
    with pytest.raises(InputError, match="cap right: .*inside branch 1"):
        segment_centerline(cl)
    cl = y_centerline()
    cl.area_cm2[np.flatnonzero(cl.branch_id == 2)[2]] = 0.0
    with pytest.raises(InputError, match="branch 2: CenterlineSectionArea"):
        segment_centerline(cl)
    with pytest.raises(InputError, match="segments=0"):
        segment_centerline(y_centerline(), 0)


def test_sv_demo_centerline_branches(shared_data):
    from rom2fmu.geometry.centerline_io import read_labelled_centerline

    cl = read_labelled_centerline(shared_data / "sv_demo_aorta_iliac" / "centerlines.vtp")
    tree = segment_centerline(cl, extend_into_junctions=False)  # the branches as sampled
    assert [(j.inlets, j.outlets) for j in tree.junctions] == [((0,), (1, 2))]
    # branch lengths as SimVascular's Path gives them (README: about 20.3, 20.2, 22.2 cm)
    assert [b.length_cm for b in tree.branches.values()] == pytest.approx([20.326, 20.159, 22.229], abs=1e-3)
    for b in tree.branches.values():
        assert sum(s.length_cm for s in b.segments) == pytest.approx(b.length_cm)
        assert all(s.stenosis_factor >= 0 for s in b.segments)
    assert {e.end for e in tree.caps.values()} == {"inlet", "outlet"}
    # five pwlf segments per branch cover the branch, with continuous end areas
    # by default each branch is carried on to the junction's centre (where the centerlines part):
    # the aorta by 0.065 cm to the fork, each iliac back by its part of the junction region
    # (2.36 and 2.27 cm: the iliacs leave at a shallow angle), which point junctions drop
    extended = segment_centerline(cl)
    added = [sum(s.length_cm for s in e.segments) - b.length_cm
             for b, e in zip(tree.branches.values(), extended.branches.values())]
    assert added == pytest.approx([0.065, 2.365, 2.275], abs=2e-3)
    assert [e.segments[0].start_cm for e in extended.branches.values()] == pytest.approx([0.0, -2.365, -2.275], abs=2e-3)
    tree5 = segment_centerline(cl, 5, extend_into_junctions=False)
    for b in tree5.branches.values():
        assert len(b.segments) == 5
        assert sum(s.length_cm for s in b.segments) == pytest.approx(b.length_cm)
        assert b.segments[0].area_in_cm2 == b.area_cm2[0] and b.segments[-1].area_out_cm2 == b.area_cm2[-1]
