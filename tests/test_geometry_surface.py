"""Surface input and caps: real surfaces of every kind, and clear errors for bad ones."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import vtk

from rom2fmu.errors import InputError
from testkit.level_sets import zero_level_set
from rom2fmu.geometry.caps import find_caps
from rom2fmu.geometry.centerline_io import write_polydata
from rom2fmu.geometry.idealized import demo_surface, write_model_surface
from rom2fmu.geometry.pipeline import capped_in_cm
from rom2fmu.geometry.surface import TriSurface, read_face_names, read_surface, to_polydata


def test_demo_aorta_faces_named_by_the_mdl(shared_data):
    s = read_surface(shared_data / "sv_demo_aorta_iliac" / "model_surface.vtp")
    assert s.n_triangles == 18560 or s.n_triangles > 18000
    assert s.face_names[3] == ("cap_aorta", "cap")
    capped = find_caps(s)
    assert capped.how == "faces"
    assert [c.name for c in capped.caps] == ["cap_aorta", "cap_right_iliac", "cap_aorta_2"]
    # SimVascular's own centerline file has the section area right at the inlet: 4.62 cm^2
    assert capped.cap("cap_aorta").area_cm2 == pytest.approx(4.62, rel=0.03)
    assert capped_in_cm(s, "cm")[2] == []  # plausible in cm: no warning


@pytest.fixture(scope="module")
def glenn(shared_data):
    return read_surface(shared_data / "glenn_lpa_stenosis" / "glenn_exterior_with_ModelFaceID_mm.vtp", units="mm")


def test_glenn_faces_from_csv_beside_the_surface_and_mm(glenn):
    capped = find_caps(glenn)
    names = [c.name for c in capped.caps]
    assert len(names) == 21 and names[0] == "inlet" and "outlet_20" in names
    # mm converted once: the whole model is about 7 cm across
    assert np.linalg.norm(np.ptp(glenn.points_cm, axis=0)) == pytest.approx(7.3, rel=0.05)
    # the same coordinates taken as cm are implausible, and the warning says what to do
    _, _, (warning,) = capped_in_cm(dataclasses.replace(glenn, points_cm=glenn.points_cm * 10.0), "cm")
    assert "units=mm" in warning


def test_open_ended_stl_gets_one_cap_per_boundary_loop(shared_data):
    capped = find_caps(read_surface(shared_data / "vmtk_aorta" / "aorta-surface-open-ends.stl", units="mm"))
    assert capped.how == "open ends"
    assert [c.name for c in capped.caps] == ["cap_2", "cap_3", "cap_4"]
    # closed now: every edge shared by two triangles, and the caps are flat discs
    from rom2fmu.geometry.surface import edge_table
    _, _, counts = edge_table(capped.surface.triangles)
    assert np.all(counts == 2)
    for cap in capped.caps:
        assert 0.3 < cap.area_cm2 < 3.0


@pytest.fixture(scope="module")
def demo():
    return demo_surface()


def test_closed_surface_without_face_ids_gets_its_flat_caps(demo):
    named = demo
    bare = dataclasses.replace(named, face_id=None, face_names={})
    capped = find_caps(bare)
    assert capped.how == "planar caps"
    areas = sorted(c.area_cm2 for c in capped.caps)
    # the demo's caps: radii 0.45, 0.45 and 0.6 cm; the polygon is inscribed in the circle
    np.testing.assert_allclose(areas, np.pi * np.array([0.45, 0.45, 0.6]) ** 2, rtol=0.01)


def test_rounded_ends_have_no_caps_and_say_so(shared_data):
    with pytest.raises(InputError, match="rounded, closed ends"):
        find_caps(read_surface(shared_data / "vmtk_aorta" / "aorta-surface.vtp", units="mm"))


def test_written_model_reads_back_with_its_face_names(demo, tmp_path):
    surface = demo
    mdl = write_model_surface(surface, tmp_path / "demo.vtp")
    assert read_face_names(mdl) == surface.face_names
    back = read_surface(tmp_path / "demo.vtp")
    assert [c.name for c in find_caps(back).caps] == ["inlet", "outlet_1", "outlet_2"]


def _write(poly: vtk.vtkPolyData, path):
    write_polydata(poly, path)
    return path


def test_unreadable_and_empty_files(tmp_path):
    bad = tmp_path / "bad.vtp"
    bad.write_text("not a vtp file")
    with pytest.raises(InputError, match="unreadable or empty"):
        read_surface(bad)
    with pytest.raises(InputError, match="unknown surface format"):
        read_surface(_touch(tmp_path / "x.obj"))
    with pytest.raises(InputError, match="units"):
        read_surface(bad, units="inch")


def _touch(path):
    path.write_text("")
    return path


def _sphere(centre=(0.0, 0.0, 0.0)) -> vtk.vtkPolyData:
    src = vtk.vtkSphereSource()
    src.SetCenter(*centre)
    src.SetThetaResolution(16)
    src.SetPhiResolution(16)
    src.Update()
    return src.GetOutput()


def test_non_manifold_edge_is_named_with_its_place(tmp_path):
    sphere = read_surface(_write(_sphere(), tmp_path / "s.vtp"))
    fin = np.array([[sphere.triangles[0, 0], sphere.triangles[0, 1], len(sphere.points_cm)]])
    pts = np.vstack([sphere.points_cm, [[2.0, 2.0, 2.0]]])
    broken = TriSurface(pts, np.vstack([sphere.triangles, fin]), None)
    with pytest.raises(InputError, match=r"non-manifold surface: 1 edges .* near \("):
        read_surface(_write(to_polydata(broken), tmp_path / "fin.vtp"))


def test_hole_in_a_surface_with_face_ids_is_not_watertight(shared_data, tmp_path):
    s = read_surface(shared_data / "sv_demo_aorta_iliac" / "model_surface.vtp")
    holed = TriSurface(s.points_cm, s.triangles[5:], s.face_id[5:], s.face_names)
    with pytest.raises(InputError, match="not watertight"):
        find_caps(holed)


def test_two_pieces_are_rejected(tmp_path):
    app = vtk.vtkAppendPolyData()
    app.AddInputData(_sphere())
    app.AddInputData(_sphere((5.0, 0.0, 0.0)))
    app.Update()
    with pytest.raises(InputError, match="2 disconnected pieces"):
        read_surface(_write(app.GetOutput(), tmp_path / "two.vtp"))


def test_vessel_loop_is_rejected_with_its_count(tmp_path):
    # a ring-shaped vessel: the zero level set of a torus' distance function
    h = 0.1
    ax = np.arange(-4.0, 4.0 + h, h)
    x, y, z = np.meshgrid(ax, ax, np.arange(-1.0, 1.0 + h, h), indexing="ij")
    ring = zero_level_set(np.hypot(np.hypot(x, y) - 3.0, z) - 0.5, (ax[0], ax[0], -1.0), h)
    with pytest.raises(InputError, match=r"form 1 closed loop\(s\)"):
        read_surface(_write(ring, tmp_path / "ring.vtp"))


def test_circle_of_willis_gives_a_clear_error(shared_data):
    # the circle of Willis closes its loop where two vessels touch at one vertex
    with pytest.raises(InputError, match=r"single vertex at \(-3.51, 1.7, 0\) cm, which closes a vessel loop"):
        read_surface(shared_data / "vmtk_aorta" / "cow.vtp")


def test_inlet_by_name_face_id_or_largest_cap(shared_data):
    from rom2fmu.geometry.pipeline import choose_inlet

    capped = find_caps(read_surface(shared_data / "sv_demo_aorta_iliac" / "model_surface.vtp"))
    assert choose_inlet(capped, "cap_aorta_2") == ("cap_aorta_2", "named by inlet=")
    assert choose_inlet(capped, 4)[0] == "cap_right_iliac"
    name, why = choose_inlet(capped, None)
    assert name == "cap_aorta" and why.startswith("largest cap (4.6")
    with pytest.raises(InputError, match="inlet='7' is not a cap"):
        choose_inlet(capped, "7")


@pytest.mark.parametrize("model", ["demo aorta", "glenn"])
def test_planar_caps_of_real_models_are_their_cap_faces(shared_data, glenn, model):
    with_faces = glenn if model == "glenn" else read_surface(shared_data / "sv_demo_aorta_iliac" / "model_surface.vtp")
    bare = dataclasses.replace(with_faces, face_id=None, face_names={})
    by_faces, found = find_caps(with_faces), find_caps(bare)
    assert found.how == "planar caps"
    np.testing.assert_allclose(sorted(c.area_cm2 for c in found.caps), sorted(c.area_cm2 for c in by_faces.caps),
                               rtol=1e-9)


def test_face_ids_without_names_or_types_use_the_planar_faces(shared_data):
    s = read_surface(shared_data / "sv_demo_aorta_iliac" / "model_surface.vtp")
    unnamed = find_caps(dataclasses.replace(s, face_names={}))
    assert [c.name for c in unnamed.caps] == ["cap_3", "cap_4", "cap_5"]
    untyped = find_caps(dataclasses.replace(s, face_names={k: (n, "") for k, (n, _) in s.face_names.items()}))
    assert [c.name for c in untyped.caps] == ["cap_aorta", "cap_right_iliac", "cap_aorta_2"]


def test_small_hole_in_an_open_ended_surface_is_not_taken_for_a_cap(shared_data):
    s = read_surface(shared_data / "vmtk_aorta" / "aorta-surface-open-ends.stl", units="mm")
    # remove the two triangles around one interior edge: a tiny hole in the wall
    from rom2fmu.geometry.surface import edge_table
    edges, tri_edges, counts = edge_table(s.triangles)
    first = np.flatnonzero(counts == 2)[len(counts) // 2]
    holed = TriSurface(s.points_cm, s.triangles[~(tri_edges == first).any(axis=1)], None, source="holed.stl")
    with pytest.raises(InputError, match=r"not watertight: 1 open boundary loop\(s\) far too small"):
        find_caps(holed)


def test_zero_area_triangles_are_dropped_and_face_ids_stay_aligned(demo, tmp_path):
    # issue 21: 100 zero-area triangles made ModelFaceID twice as long as the triangles
    t = demo.triangles
    k = np.arange(50)
    repeated = np.column_stack([t[k, 0], t[k, 1], t[k, 1]])
    twin = np.arange(len(demo.points_cm), len(demo.points_cm) + 50)  # copies of existing points
    coincident = np.column_stack([t[k, 0], t[k, 2], twin])  # distinct ids, two at one place
    broken = dataclasses.replace(
        demo, points_cm=np.vstack([demo.points_cm, demo.points_cm[t[k, 2]]]),
        triangles=np.vstack([t, repeated, coincident]), face_id=np.concatenate([demo.face_id, np.full(100, 3)]))
    write_model_surface(broken, tmp_path / "broken.vtp")
    back = read_surface(tmp_path / "broken.vtp")
    assert back.warnings == [f"{tmp_path / 'broken.vtp'}: dropped 100 zero-area triangles"]
    assert back.n_triangles == demo.n_triangles and len(back.face_id) == back.n_triangles
    np.testing.assert_array_equal(np.bincount(back.face_id), np.bincount(demo.face_id))
    assert [c.name for c in find_caps(back).caps] == ["inlet", "outlet_1", "outlet_2"]


def test_legacy_vtk_surface_reads_with_its_mdl(demo, tmp_path):
    write_model_surface(demo, tmp_path / "demo.vtp")
    writer = vtk.vtkPolyDataWriter()
    writer.SetInputData(to_polydata(demo))
    writer.SetFileName(str(tmp_path / "demo.vtk"))
    writer.Write()
    back = read_surface(tmp_path / "demo.vtk")  # demo.mdl beside it names the faces
    assert back.faces_from == "face names from demo.mdl, found beside the surface"
    np.testing.assert_allclose(back.points_cm, demo.points_cm, rtol=1e-6)
    assert [c.name for c in find_caps(back).caps] == ["inlet", "outlet_1", "outlet_2"]
