"""Issue 14's surfaces from anywhere, without --units: the unit inferred, a sensible tree, and a
default inflow sized to the inlet (the geometry side of its done-when check)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order

from rom2fmu.geometry.pipeline import centerline_from_surface
from rom2fmu.geometry.segments import segment_centerline
from rom2fmu.network.build.inflow_sizing import physiological_mean_inflow_ml_s


def _check_tree(cl, n_caps: int):
    """One tree from the inlet, the caps its end points, each outlet ending a branch of its own."""
    n = cl.n_points
    assert len(cl.caps) == n_caps and cl.edges.shape == (n - 1, 2)
    graph = coo_matrix((np.ones(n - 1), (cl.edges[:, 0], cl.edges[:, 1])), shape=(n, n))
    assert len(breadth_first_order(graph, cl.caps[cl.inlet], directed=True, return_predecessors=False)) == n
    degree = np.bincount(cl.edges.ravel(), minlength=n)
    assert sorted(np.flatnonzero(degree == 1).tolist()) == sorted(cl.caps.values())
    assert len({int(cl.branch_id[i]) for i in cl.caps.values()}) == n_caps
    assert np.all(cl.area_cm2 > 0) and cl.area_from_misr.mean() < 0.01
    return segment_centerline(cl)


def test_simvascular_bifurcation_in_mm_with_legacy_face_names(shared_data):
    cl, report = centerline_from_surface(shared_data / "sv_simple_bifurcation" / "bifurcation.vtp")
    assert report.units_line.startswith("units: mm, inferred from the geometry (largest cap radius 6.4 mm")
    assert report.faces_from == "face names from bifurcation.vtp.facenames, found beside the surface"
    assert report.cap_names == ["rt_iliac", "lt_iliac", "inflow"] and report.inlet == "inflow"
    tree = _check_tree(cl, 3)
    assert [(j.inlets, j.outlets) for j in tree.junctions] == [((0,), (1, 2))]
    # aorta 1.28 cm across, iliacs 0.71 cm (the caps: radii 6.4 and 3.57 mm), about 8.2 cm long
    assert 2 * np.sqrt(tree.cap_area_cm2("inflow") / np.pi) == pytest.approx(1.28, rel=0.03)
    for cap in ("rt_iliac", "lt_iliac"):
        assert 2 * np.sqrt(tree.cap_area_cm2(cap) / np.pi) == pytest.approx(0.714, rel=0.03)
        assert tree.branches[tree.caps[cap].branch].length_cm == pytest.approx(8.2, rel=0.03)
    # an aortic-size inlet: about 1.5 L/min of default inflow, not 10 L/s
    assert 20.0 < physiological_mean_inflow_ml_s(tree.cap_area_cm2("inflow")) < 30.0


def test_vmtk_aorta_open_ends_in_mm(shared_data):
    cl, report = centerline_from_surface(shared_data / "vmtk_aorta" / "aorta-surface-open-ends.stl")
    assert report.units == "mm" and report.caps_found_by == "open ends" and report.faces_from == ""
    tree = _check_tree(cl, 3)
    assert len(tree.junctions) == 1
    assert 2.5 < min(b.length_cm for b in tree.branches.values()) and max(b.length_cm for b in tree.branches.values()) < 3.5


@pytest.mark.benchmark_heavy
def test_cerebral_tree_in_mm_with_nine_open_ends(shared_data):
    cl, report = centerline_from_surface(shared_data / "cerebral_tree_gmsh" / "cerebral.stl")
    assert report.units == "mm" and report.caps_found_by == "open ends"
    tree = _check_tree(cl, 9)
    # the inlet is an internal carotid (0.24 cm^2, 5.5 mm across): 4-5 mL/s, not 5 L/min
    inlet_area = tree.cap_area_cm2(cl.inlet)
    assert 0.15 < inlet_area < 0.35
    assert 3.0 < physiological_mean_inflow_ml_s(inlet_area) < 7.0
    assert all(b.length_cm > 0.1 for b in tree.branches.values())


@pytest.mark.benchmark_heavy
def test_glenn_in_mm_inferred(shared_data):
    cl, report = centerline_from_surface(shared_data / "glenn_lpa_stenosis" / "glenn_exterior_with_ModelFaceID_mm.vtp")
    assert report.units == "mm" and report.faces_from == "face names from face_ids.csv, found beside the surface"
    tree = _check_tree(cl, 21)
    assert 2 * np.sqrt(tree.cap_area_cm2("inlet") / np.pi) == pytest.approx(0.66, rel=0.2)
