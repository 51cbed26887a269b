"""Labelled centerline VTP in and out: SimVascular's own file, and a round trip of ours."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rom2fmu.errors import InputError
from rom2fmu.geometry.centerline_io import read_labelled_centerline, write_labelled_centerline


@pytest.fixture(scope="module")
def sv_centerline(shared_data):
    return read_labelled_centerline(shared_data / "sv_demo_aorta_iliac" / "centerlines.vtp")


def test_reads_simvascular_demo_centerline(sv_centerline):
    cl = sv_centerline
    assert cl.n_points == 1274
    assert sorted(set(cl.branch_id.tolist())) == [-1, 0, 1, 2]
    assert sorted(set(cl.bifurcation_id.tolist())) == [-1, 0]
    assert len(cl.caps) == 3 and cl.branch_id[cl.caps[cl.inlet]] == 0
    assert cl.path_cm[cl.caps[cl.inlet]] == 0.0
    assert cl.centerline_id.shape == (1274, 2)
    # a tree oriented away from the inlet: every point but the inlet has exactly one parent
    parents = np.bincount(cl.edges[:, 1], minlength=cl.n_points)
    assert parents[cl.caps[cl.inlet]] == 0
    assert np.all(np.delete(parents, cl.caps[cl.inlet]) == 1)
    # the README's branch lengths: about 20.3, 20.2, 22.2 cm
    lengths = [cl.path_cm[cl.branch_id == b].max() for b in range(3)]
    assert lengths == pytest.approx([20.3, 20.2, 22.2], abs=0.1)


def test_round_trip_keeps_arrays_and_cap_names(sv_centerline, tmp_path):
    old = sv_centerline.caps
    cl = dataclasses.replace(
        sv_centerline,
        caps={"cap_aorta": old["cap_0"], "cap_right_iliac": old["cap_1"], "cap_aorta_2": old["cap_2"]},
        inlet="cap_aorta",
        area_from_misr=sv_centerline.area_cm2 < 0.7,
    )
    out = tmp_path / "cl.vtp"
    write_labelled_centerline(cl, out)
    back = read_labelled_centerline(out)
    assert back.caps == cl.caps and back.inlet == "cap_aorta"
    for name in ("points_cm", "edges", "branch_id", "bifurcation_id", "path_cm", "centerline_id",
                 "area_cm2", "misr_cm", "area_from_misr", "global_node_id"):
        np.testing.assert_array_equal(getattr(back, name), getattr(cl, name))


def test_mm_file_is_converted_to_cm(sv_centerline, shared_data):
    mm = read_labelled_centerline(shared_data / "sv_demo_aorta_iliac" / "centerlines.vtp", units="mm")
    np.testing.assert_allclose(mm.area_cm2, sv_centerline.area_cm2 * 0.01)
    np.testing.assert_allclose(mm.points_cm, sv_centerline.points_cm * 0.1)


def test_not_a_centerline_is_a_clear_error(shared_data):
    with pytest.raises(InputError, match="BranchId"):
        read_labelled_centerline(shared_data / "sv_demo_aorta_iliac" / "model_surface.vtp")
    with pytest.raises(InputError, match="not found"):
        read_labelled_centerline(shared_data / "nope.vtp")


def test_simvascular_end_points_named_by_the_surface_caps(shared_data):
    from rom2fmu.geometry.pipeline import cap_centroids

    folder = shared_data / "sv_demo_aorta_iliac"
    cl = read_labelled_centerline(folder / "centerlines.vtp",
                                  cap_centroids=cap_centroids(folder / "model_surface.vtp"))
    assert cl.caps == {"cap_aorta": 0, "cap_right_iliac": 784, "cap_aorta_2": 1273}
    assert cl.inlet == "cap_aorta"
