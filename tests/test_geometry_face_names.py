"""SimVascular face-name files as SimVascular writes them (.mdl, legacy .facenames, faces CSV),
found beside the surface or given, and refusals for names that would drop a branch."""
from __future__ import annotations

import numpy as np
import pytest

from rom2fmu.errors import InputError
from rom2fmu.geometry.caps import find_caps
from rom2fmu.geometry.face_names import find_face_file, read_face_names
from rom2fmu.geometry.idealized import demo_surface, write_model_surface
from rom2fmu.geometry.surface import read_surface


def test_legacy_facenames_of_simvascular_bifurcation_are_found_and_used(shared_data):
    folder = shared_data / "sv_simple_bifurcation"
    assert find_face_file(folder / "bifurcation.vtp") == folder / "bifurcation.vtp.facenames"
    faces = read_face_names(folder / "bifurcation.vtp.facenames")
    assert faces == {1: ("rt_iliac", ""), 2: ("wall", ""), 3: ("lt_iliac", ""), 4: ("inflow", "")}
    surface = read_surface(folder / "bifurcation.vtp", units="mm")
    assert surface.faces_from == "face names from bifurcation.vtp.facenames, found beside the surface"
    capped = find_caps(surface)  # no types in the legacy file: the flat faces are the caps
    assert [c.name for c in capped.caps] == ["rt_iliac", "lt_iliac", "inflow"]
    # the inflow is the aorta (the largest cap), the iliacs alike
    areas = {c.name: c.area_cm2 for c in capped.caps}
    assert max(areas, key=areas.get) == "inflow"
    assert areas["rt_iliac"] == pytest.approx(areas["lt_iliac"], rel=0.02)


def test_tcl_set_form_and_comments(tmp_path):
    path = tmp_path / "model.vtp.facenames"
    path.write_text("# written by SimVascular\nglobal gPolyDataFaceNames\n"
                    "set gPolyDataFaceNames(1) {wall}\nset gPolyDataFaceNames(2) \"in flow\"\n"
                    "set gPolyDataFaceNames(3) out_1\n# set gPolyDataFaceNames(4) old\n"
                    "set gPolyDataFaceNamesInfo(timestamp) 1437377999\n")
    assert read_face_names(path) == {1: ("wall", ""), 2: ("in flow", ""), 3: ("out_1", "")}


@pytest.fixture(scope="module")
def demo():
    return demo_surface()


def _demo_with_mdl(demo, tmp_path, edit):
    mdl = write_model_surface(demo, tmp_path / "demo.vtp")
    mdl.write_text(edit(mdl.read_text()))
    return tmp_path / "demo.vtp", mdl


def test_two_faces_named_alike_are_refused(demo, tmp_path):
    _, mdl = _demo_with_mdl(demo, tmp_path, lambda t: t.replace('name="outlet_2"', 'name="outlet_1"'))
    with pytest.raises(InputError, match=r"demo.mdl: faces 3 and 4 are both named 'outlet_1'.*own name"):
        read_face_names(mdl)
    csv = tmp_path / "faces.csv"
    csv.write_text("ModelFaceID,name,type\n1,wall,wall\n2,inlet,cap\n3,out,cap\n4,out,cap\n")
    with pytest.raises(InputError, match=r"faces.csv: faces 3 and 4 are both named 'out'"):
        read_face_names(csv)


def test_a_cap_typed_wall_is_refused_naming_it(demo, tmp_path):
    surface_path, _ = _demo_with_mdl(
        demo, tmp_path, lambda t: t.replace('name="outlet_2" type="cap"', 'name="outlet_2" type="wall"'))
    with pytest.raises(InputError, match=r"face 'outlet_2' \(ModelFaceID 4\) is typed wall but is flat.*type=\"cap\""):
        find_caps(read_surface(surface_path))


def test_unknown_face_type_is_refused(demo, tmp_path):
    _, mdl = _demo_with_mdl(demo, tmp_path, lambda t: t.replace('name="outlet_2" type="cap"', 'name="outlet_2" type="lid"'))
    with pytest.raises(InputError, match=r"face 'outlet_2' \(id 4\) has type 'lid'; use 'wall' or 'cap'"):
        read_face_names(mdl)


def test_explicit_faces_csv_names_the_caps(demo, tmp_path):
    write_model_surface(demo, tmp_path / "demo.vtp")
    csv = tmp_path / "names.csv"
    csv.write_text("ModelFaceID,name,type\n1,wall,wall\n2,aorta,inlet\n3,left,outlet\n4,right,cap\n")
    surface = read_surface(tmp_path / "demo.vtp", faces=csv)
    assert surface.faces_from == f"face names from {csv}"
    capped = find_caps(surface)
    assert [c.name for c in capped.caps] == ["aorta", "left", "right"]
    np.testing.assert_allclose(capped.cap("aorta").area_cm2, np.pi * 0.6**2, rtol=0.01)
