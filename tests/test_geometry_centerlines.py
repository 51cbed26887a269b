"""Surface -> labelled centerline on real data (against SimVascular's and VMTK's own results)
and on idealized vessels with analytic lengths and areas."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order
from scipy.spatial import cKDTree

from rom2fmu.errors import InputError
from rom2fmu.geometry import idealized
from rom2fmu.geometry.caps import find_caps
from rom2fmu.geometry.centerline_io import read_labelled_centerline, read_polydata, write_labelled_centerline
from rom2fmu.geometry.pipeline import centerline_from_capped, centerline_from_surface, centerline_from_trisurface
from vtk.util.numpy_support import vtk_to_numpy


def _branch_ending_at(cl, cap: str) -> int:
    return int(cl.branch_id[cl.caps[cap]])


def _assert_one_tree(cl):
    """n - 1 edges, each point reachable from the inlet, every cap an end point."""
    n = cl.n_points
    assert cl.edges.shape == (n - 1, 2)
    graph = coo_matrix((np.ones(n - 1), (cl.edges[:, 0], cl.edges[:, 1])), shape=(n, n))
    order = breadth_first_order(graph, cl.caps[cl.inlet], directed=True, return_predecessors=False)
    assert len(order) == n
    degree = np.bincount(cl.edges.ravel(), minlength=n)
    assert sorted(np.flatnonzero(degree == 1).tolist()) == sorted(cl.caps.values())


# --- SimVascular demo aorta against SimVascular's own centerline of the same surface ---

@pytest.fixture(scope="module")
def demo_aorta(shared_data):
    folder = shared_data / "sv_demo_aorta_iliac"
    ours, report = centerline_from_surface(folder / "model_surface.vtp", inlet="cap_aorta")
    theirs = read_labelled_centerline(folder / "centerlines.vtp")
    # name SimVascular's end points after the caps they sit on
    theirs.caps = {ours_name: theirs.caps[min(theirs.caps, key=lambda k: np.linalg.norm(
        theirs.points_cm[theirs.caps[k]] - ours.points_cm[ours.caps[ours_name]]))] for ours_name in ours.caps}
    theirs.inlet = "cap_aorta"
    return ours, theirs, report


def test_demo_aorta_same_branches_and_junctions(demo_aorta):
    ours, theirs, report = demo_aorta
    assert ours.branch_id.max() == theirs.branch_id.max() == 2
    assert ours.bifurcation_id.max() == theirs.bifurcation_id.max() == 0
    for cap in ours.caps:
        assert _branch_ending_at(ours, cap) == _branch_ending_at(theirs, cap)
    assert report.inlet == "cap_aorta" and report.inlet_reason == "named by inlet="
    assert report.cap_names == ["cap_aorta", "cap_right_iliac", "cap_aorta_2"]
    assert set(report.timings_s) == {"read", "caps", "centerlines", "sections", "labelling"}
    _assert_one_tree(ours)


def test_demo_aorta_branch_lengths_within_2_percent(demo_aorta):
    ours, theirs, _ = demo_aorta
    for b in range(3):
        mine = ours.path_cm[ours.branch_id == b].max()
        ref = theirs.path_cm[theirs.branch_id == b].max()
        assert mine == pytest.approx(ref, rel=0.02), f"branch {b}: {mine:.3f} cm vs SimVascular {ref:.3f} cm"


def test_demo_aorta_areas_along_each_branch_within_5_percent(demo_aorta):
    ours, theirs, _ = demo_aorta
    assert not ours.area_from_misr.any()
    for b in range(3):
        mine, ref = ours.branch_id == b, theirs.branch_id == b
        _, nearest = cKDTree(theirs.points_cm[ref]).query(ours.points_cm[mine])
        rel = ours.area_cm2[mine] / theirs.area_cm2[ref][nearest] - 1.0
        assert np.median(np.abs(rel)) < 0.05, f"branch {b}: median relative area difference {np.median(np.abs(rel)):.3f}"


def test_demo_aorta_writes_a_centerline_that_reads_back(demo_aorta, tmp_path):
    ours, _, _ = demo_aorta
    write_labelled_centerline(ours, tmp_path / "cl.vtp")
    back = read_labelled_centerline(tmp_path / "cl.vtp")
    assert back.caps == ours.caps and back.inlet == ours.inlet
    np.testing.assert_array_equal(back.branch_id, ours.branch_id)
    np.testing.assert_allclose(back.area_cm2, ours.area_cm2)


def test_unknown_inlet_names_the_caps(shared_data):
    with pytest.raises(InputError, match="caps are cap_aorta, cap_right_iliac, cap_aorta_2"):
        centerline_from_surface(shared_data / "sv_demo_aorta_iliac" / "model_surface.vtp", inlet="aorta")


# --- Glenn model: 21 caps, mm ---

def test_glenn_model_gives_one_tree_with_20_outlets(shared_data):
    cl, report = centerline_from_surface(
        shared_data / "glenn_lpa_stenosis" / "glenn_exterior_with_ModelFaceID_mm.vtp", units="mm")
    assert report.inlet == "inlet" and report.inlet_reason.startswith("largest cap")
    assert cl.outlets == sorted(f"outlet_{k}" for k in range(1, 21))
    assert cl.centerline_id.shape[1] == 20
    _assert_one_tree(cl)
    assert np.all(cl.area_cm2 > 0)
    assert cl.area_from_misr.mean() < 0.01
    # one branch leaves its parent at a shallow angle: there the slice planes also cut the
    # parent's lumen (3.1-4.4 pi MISR^2 over its first 0.2 cm); those points fall back to MISR
    on_branch = cl.branch_id >= 0
    assert np.all(cl.area_cm2[on_branch] <= 3.0 * np.pi * cl.misr_cm[on_branch] ** 2 * (1 + 1e-12))
    b17 = cl.branch_id == cl.branch_id[cl.caps["outlet_17"]]
    assert cl.area_cm2[b17].max() < 1.6 * np.median(cl.area_cm2[b17])  # 5.1x before
    assert cl.area_from_misr[b17].sum() == 12
    # every outlet ends a branch of its own; the branch ids are 0.. without gaps
    ends = {int(cl.branch_id[i]) for i in cl.caps.values()}
    assert len(ends) == 21 and -1 not in ends
    assert sorted(set(cl.branch_id[cl.branch_id >= 0].tolist())) == list(range(cl.branch_id.max() + 1))
    # mm converted once: the inlet (SVC) is about 1.2 cm across
    assert 2 * np.sqrt(cl.area_cm2[cl.caps["inlet"]] / np.pi) == pytest.approx(0.66, rel=0.2)


# --- VMTK's aorta as an open-ended STL, against VMTK's own centerlines ---

def test_open_ended_stl_follows_vmtk_reference_centerlines(shared_data):
    folder = shared_data / "vmtk_aorta"
    cl, report = centerline_from_surface(folder / "aorta-surface-open-ends.stl", units="mm")
    assert report.caps_found_by == "open ends"
    assert len(cl.outlets) == 2
    assert cl.branch_id.max() == 2 and cl.bifurcation_id.max() == 0
    _assert_one_tree(cl)
    ref = read_polydata(folder / "aorta-centerline.vtp")
    ref_pts = vtk_to_numpy(ref.GetPoints().GetData()) * 0.1
    ref_r = vtk_to_numpy(ref.GetPointData().GetArray("MaximumInscribedSphereRadius")) * 0.1
    dist, _ = cKDTree(cl.points_cm).query(ref_pts)
    assert np.median(dist / ref_r) < 0.1
    assert np.max(dist / ref_r) < 0.5


# --- idealized vessels with analytic answers ---

@pytest.fixture(scope="module")
def tube_centerline():
    model = idealized.tube(length_cm=4.0, radius_cm=0.5)
    return model, centerline_from_capped(find_caps(idealized.build_surface(model, spacing_cm=0.0625)))[0]


def test_tube_length_and_area_are_analytic(tube_centerline):
    _, cl = tube_centerline
    assert cl.branch_id.max() == 0 and cl.bifurcation_id.max() == -1
    assert cl.path_cm.max() == pytest.approx(4.0, rel=0.005)
    # inscribed polygon of the extracted wall: within 0.5 % of pi r^2
    np.testing.assert_allclose(cl.area_cm2, np.pi * 0.25, rtol=0.005)
    assert not cl.area_from_misr.any()


def test_stenosed_tube_follows_the_analytic_area_profile():
    model = idealized.stenosed_tube(length_cm=4.0, radius_cm=0.5, area_reduction=0.75, stenosis_length_cm=1.5)
    cl, _ = centerline_from_capped(find_caps(idealized.build_surface(model, spacing_cm=0.0625)))
    vessel = model.vessels[0]
    z = cl.points_cm[:, 2]  # the tube runs along +z from 0
    exact = vessel.area_at(z)
    inside = (z > 0.1) & (z < 3.9)
    np.testing.assert_allclose(cl.area_cm2[inside], exact[inside], rtol=0.02)
    k = np.argmin(cl.area_cm2)
    assert z[k] == pytest.approx(2.0, abs=0.05)
    assert cl.area_cm2[k] == pytest.approx(0.25 * np.pi * 0.25, rel=0.01)


def test_demo_bifurcation_has_three_branches_one_junction_and_the_stenosis():
    model = idealized.demo_model()
    cl, report = centerline_from_trisurface(idealized.demo_surface())
    assert report.inlet == "inlet" and report.inlet_reason.startswith("largest cap")
    assert report.cap_names == ["inlet", "outlet_1", "outlet_2"] and report.warnings == []
    assert cl.branch_id.max() == 2 and cl.bifurcation_id.max() == 0
    _assert_one_tree(cl)
    parent, d1, d2 = (cl.branch_id == b for b in range(3))
    assert _branch_ending_at(cl, "outlet_1") == 1 and _branch_ending_at(cl, "outlet_2") == 2
    parent_v, stenosed_v, healthy_v = model.vessels
    # the junction takes a little of each vessel (parent 6 cm, daughters 5 cm), less than a diameter
    assert parent_v.length_cm - 2 * parent_v.radius_cm < cl.path_cm[parent].max() < parent_v.length_cm
    for d, v in ((d1, stenosed_v), (d2, healthy_v)):
        assert v.length_cm - 2 * parent_v.radius_cm < cl.path_cm[d].max() < v.length_cm
    # areas away from the stenosis and the junction are pi r^2
    np.testing.assert_allclose(np.median(cl.area_cm2[parent]), np.pi * parent_v.radius_cm**2, rtol=0.01)
    np.testing.assert_allclose(np.median(cl.area_cm2[d2]), np.pi * healthy_v.radius_cm**2, rtol=0.01)
    # the 60 % area stenosis of outlet_1's daughter, and only there
    throat = stenosed_v.area_at(stenosed_v.stenosis.position * stenosed_v.length_cm)
    assert cl.area_cm2[d1].min() == pytest.approx(throat, rel=0.02)
    assert throat == pytest.approx(0.4 * np.pi * stenosed_v.radius_cm**2)
    assert cl.area_cm2[d2].min() > 0.95 * np.pi * healthy_v.radius_cm**2
