"""Clean topology: a stub between two close forks joins them into one junction, uniform tubes
carry no stenosis, the built-in stenosis keeps its coefficient."""
from __future__ import annotations

import numpy as np
import pytest
import vtk
from vtk.util.numpy_support import numpy_to_vtk, vtk_to_numpy

from testkit.level_sets import zero_level_set
from rom2fmu.geometry.surface import TriSurface
from rom2fmu.geometry import idealized
from rom2fmu.geometry.branches import SHORT_BRANCH_RADII, junction_mask, label_tree
from rom2fmu.geometry.caps import find_caps
from rom2fmu.geometry.centerlines import CenterlineTree
from rom2fmu.geometry.pipeline import centerline_from_capped, centerline_from_trisurface
from rom2fmu.geometry.segments import segment_centerline
from rom2fmu.geometry.stenoses import STENOSIS_MIN_AREA_REDUCTION, detect_stenoses
from rom2fmu.geometry.surface import surface_from_polydata
from rom2fmu.physics import BLOOD_DENSITY, KT_STENOSIS


def two_close_forks(stub_points: int, spacing_cm: float, misr_cm: float) -> CenterlineTree:
    """An inlet chain forking into a long daughter and a stub of ``stub_points`` points that
    forks again into two long daughters; points ``spacing_cm`` apart along x, y offsets per chain."""
    pts, parent = [], []

    def run(start: int, n: int, direction) -> int:
        last = start
        for _ in range(n):
            pts.append(pts[last] + spacing_cm * np.asarray(direction, float))
            parent.append(last)
            last = len(pts) - 1
        return last

    pts.append(np.zeros(3))
    parent.append(-1)
    fork1 = run(0, 20, (1, 0, 0))
    cap_a = run(fork1, 20, (1, 1, 0))
    fork2 = run(fork1, stub_points + 1, (1, -1, 0))
    cap_b = run(fork2, 20, (1, -2, 0))
    cap_c = run(fork2, 20, (0, -1, 0))
    n = len(pts)
    cid = np.zeros((n, 3), dtype=np.int64)
    caps = {"in": 0, "a": cap_a, "b": cap_b, "c": cap_c}
    for j, name in enumerate(("a", "b", "c")):
        k = caps[name]
        while k >= 0:
            cid[k, j] = 1
            k = parent[k]
    return CenterlineTree(np.array(pts), np.array(parent), np.full(n, misr_cm), cid, ["a", "b", "c"], caps, "in")


@pytest.mark.parametrize("misr_cm, merged", [(0.3, True), (0.1, False)])
def test_a_stub_shorter_than_its_radius_merges_the_two_forks(misr_cm, merged):
    # the stub: 3 points (not squeezed by the point-count rule), 0.2 cm from fork to fork
    tree = two_close_forks(stub_points=3, spacing_cm=0.05, misr_cm=misr_cm)
    assert (4 * 0.05 < SHORT_BRANCH_RADII * misr_cm) == merged
    zeros = np.zeros(tree.n_points, dtype=np.int64)
    labels = label_tree(tree, junction_mask(tree, zeros, zeros))
    assert labels.bifurcation_id.max() == (0 if merged else 1)
    assert labels.branch_id.max() == (3 if merged else 4)  # inlet + 3 daughters (+ the stub)


def _marching_cubes_tube(length_cm: float, radius_cm: float, h_cm: float) -> TriSurface:
    """An open-ended uniform tube along (1, 1, 2) extracted by marching cubes at spacing h,
    without smoothing: the faceted, grid-oblique lumen of a segmentation."""
    d = np.array([1.0, 1.0, 2.0]) / np.sqrt(6.0)
    axes = [np.arange(-3 * radius_cm, e + h_cm, h_cm) for e in length_cm * d + 3 * radius_cm]
    x = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    sdf = np.linalg.norm(x - (x @ d)[..., None] * d, axis=-1) - radius_cm
    poly = zero_level_set(sdf, tuple(a[0] for a in axes), h_cm)
    s = vtk_to_numpy(poly.GetPoints().GetData()) @ d
    keep = numpy_to_vtk(np.maximum(0.3 * radius_cm - s, s - (length_cm - 0.3 * radius_cm)), deep=True)
    poly.GetPointData().SetScalars(keep)
    clip = vtk.vtkClipPolyData()
    clip.SetInputData(poly)
    clip.SetValue(0.0)
    clip.InsideOutOn()
    clip.Update()
    return surface_from_polydata(clip.GetOutput(), 1.0, "tube.stl")


@pytest.mark.parametrize("radius_cm, h_cm", [(0.5, 0.2), (0.3, 0.12)])
def test_uniform_faceted_tubes_get_no_stenosis(radius_cm, h_cm):
    cl, _ = centerline_from_capped(find_caps(_marching_cubes_tube(4.0, radius_cm, h_cm)))
    tree = segment_centerline(cl)
    (branch,) = tree.branches.values()
    wiggle = np.ptp(branch.area_cm2) / branch.area_cm2.max()
    assert 1e-3 < wiggle < STENOSIS_MIN_AREA_REDUCTION / 4  # slicing noise there, and well below the threshold
    assert len(detect_stenoses(branch.area_cm2, reference_pairing=True)[0]) > 3  # the reference flags the wiggles
    assert len(detect_stenoses(branch.area_cm2)[0]) == 0
    assert [s.stenosis_factor for s in branch.segments] == [0.0]
    # nor in pwlf segments (each segment's f from its own smallest and largest area)
    assert [s.stenosis_factor for s in segment_centerline(cl, 3).segments] == [0.0, 0.0, 0.0]


def test_builtin_stenosis_keeps_its_young_tsai_coefficient():
    model = idealized.demo_model()
    cl, _ = centerline_from_trisurface(idealized.demo_surface())
    tree = segment_centerline(cl)
    f = {b: sum(s.stenosis_factor for s in br.segments) for b, br in tree.branches.items()}
    stenosed = tree.caps["outlet_1"].branch
    analytic = model.vessels[1].young_tsai_coefficient(BLOOD_DENSITY, KT_STENOSIS)
    assert KT_STENOSIS * BLOOD_DENSITY / 2 * f[stenosed] == pytest.approx(analytic, rel=0.05)
    assert all(v == 0.0 for b, v in f.items() if b != stenosed)  # the healthy parts: noise dropped
