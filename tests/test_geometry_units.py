"""Length units: given or inferred from the geometry, the same network whatever the file's unit
and position, and clear refusals when the sizes do not decide."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rom2fmu.errors import InputError
from rom2fmu.geometry.caps import cap_sizes, find_caps
from rom2fmu.geometry.idealized import demo_surface, write_model_surface
from rom2fmu.geometry.pipeline import capped_in_cm, centerline_from_surface, centerline_from_trisurface
from rom2fmu.geometry.segments import segment_centerline
from rom2fmu.geometry.surface import read_surface
from rom2fmu.geometry.units import CapSizes, infer_length_unit, unit_scale_to_cm
from rom2fmu.network.build.builders import Blood, Material, vessel_values

# metres of the demo (cm) and the shift that made VMTK spin for minutes (issue 21): 1e8 cm
TO_M, FAR_M = 0.01, np.array([1.0e6, -2.0e6, 0.5e6])


@pytest.fixture(scope="module")
def demo():
    return demo_surface()


def _write(surface, factor, shift, path):
    moved = dataclasses.replace(surface, points_cm=surface.points_cm * factor + shift)
    write_model_surface(moved, path)
    return path


def test_demo_sizes_give_one_unit_whatever_the_file_unit(demo):
    sizes = cap_sizes(find_caps(demo))  # in cm: radii 0.6 and 0.45 cm, caps 10.6 cm apart
    assert sizes.largest_radius == pytest.approx(0.6, rel=0.01)
    for unit, per_cm in (("m", 0.01), ("cm", 1.0), ("mm", 10.0), ("um", 1.0e4)):
        in_file = CapSizes(sizes.largest_radius * per_cm, sizes.smallest_radius * per_cm, sizes.span * per_cm)
        got = infer_length_unit(in_file, "demo")
        assert (got.name, got.inferred) == (unit, True)
        assert got.to_cm == unit_scale_to_cm(unit, "test") and got.line.startswith(f"units: {unit}, inferred")


def test_ambiguous_and_impossible_sizes_are_refused_with_the_fix():
    # largest cap radius 1.8: a 3.6 cm aorta in cm or a 3.6 mm artery in mm; both are vessels
    with pytest.raises(InputError, match=r"ambiguous: the largest cap radius is 1.8 cm or 1.8 mm.*units=cm or units=mm"):
        infer_length_unit(CapSizes(1.8, 0.4, 30.0), "aorta.stl")
    # a largest radius 1e3 times the smallest fits no unit
    with pytest.raises(InputError, match=r"no length unit makes this a human vessel model.*units=m\|cm\|mm\|um"):
        infer_length_unit(CapSizes(50.0, 0.05, 100.0), "odd.stl")
    with pytest.raises(InputError, match="units 'inch' unknown; use one of 'm', 'cm', 'mm', 'um'"):
        unit_scale_to_cm("inch", "x.stl")


def test_a_wrong_explicit_unit_is_warned_with_the_plausible_one(demo):
    assert capped_in_cm(demo, "cm")[2] == []
    capped, unit, (warning,) = capped_in_cm(demo, "mm")  # the cm file read as mm: a 0.6 mm radius
    assert unit.line == "units: mm, as given" and capped.caps[0].radius_cm == pytest.approx(0.06, rel=0.01)
    assert "(largest cap radius 0.0599 cm outside 0.125-2.5 cm)" in warning and warning.endswith("give units=cm")


def test_explicit_and_inferred_units_give_the_same_surface_in_cm(demo, tmp_path):
    path = _write(demo, 1.0e4, 0.0, tmp_path / "demo_um.vtp")
    raw = read_surface(path, units=None)
    assert raw.unit == "file units" and raw.faces_from == "face names from demo_um.mdl, found beside the surface"
    inferred, unit, warnings = capped_in_cm(raw, None)
    given, _, _ = capped_in_cm(raw, "um")
    assert unit.name == "um" and warnings == []
    np.testing.assert_array_equal(inferred.surface.points_cm, given.surface.points_cm)
    np.testing.assert_allclose(inferred.surface.points_cm, demo.points_cm, rtol=0, atol=1e-12)
    assert [c.area_cm2 for c in inferred.caps] == pytest.approx([c.area_cm2 for c in find_caps(demo).caps], rel=1e-12)


def _network(cl) -> dict[str, dict[str, float]]:
    tree = segment_centerline(cl)
    return {s.name: vessel_values(s, Blood(), Material()) for s in tree.segments}


@pytest.fixture(scope="module")
def demo_cm_centerline(demo):
    return centerline_from_trisurface(demo)


@pytest.mark.parametrize("case", ["metres far from the origin, inferred", "micrometres, given"])
def test_metres_and_micrometres_build_the_cm_network(demo, demo_cm_centerline, tmp_path, case):
    ref_cl, _ = demo_cm_centerline
    if case.startswith("metres"):
        path, units, unit_name, offset_cm = _write(demo, TO_M, FAR_M, tmp_path / "m.vtp"), None, "m", FAR_M * 100
    else:
        path, units, unit_name, offset_cm = _write(demo, 1.0e4, 0.0, tmp_path / "um.vtp"), "um", "um", 0.0
    cl, report = centerline_from_surface(path, units=units)
    assert report.units == unit_name
    assert report.units_line.startswith(f"units: {unit_name}, {'inferred' if units is None else 'as given'}")
    # the same labelled centerline, in cm, back at the file's position; VMTK's Voronoi diagram
    # answers the rounding of a 1e8 cm shift (1.5e-8 cm) by moving a few points by up to 0.01 cm
    np.testing.assert_array_equal(cl.branch_id, ref_cl.branch_id)
    moved = np.linalg.norm(cl.points_cm - offset_cm - ref_cl.points_cm, axis=1)
    assert np.median(moved) < 1e-4 and moved.max() < 0.02
    ours, ref = _network(cl), _network(ref_cl)
    assert ours.keys() == ref.keys()
    for name in ref:
        for key in ("R_poiseuille", "C", "L", "stenosis_coefficient"):
            assert ours[name][key] == pytest.approx(ref[name][key], rel=1e-4, abs=1e-12), f"{name} {key}"


def test_shared_surfaces_infer_their_unit(shared_data):
    cases = {
        "cerebral_tree_gmsh/cerebral.stl": "mm",
        "sv_simple_bifurcation/bifurcation.vtp": "mm",
        "glenn_lpa_stenosis/glenn_exterior_with_ModelFaceID_mm.vtp": "mm",
        "vmtk_aorta/aorta-surface-open-ends.stl": "mm",
        "sv_demo_aorta_iliac/model_surface.vtp": "cm",
    }
    for rel, unit in cases.items():
        capped, got, warnings = capped_in_cm(read_surface(shared_data / rel, units=None), None)
        assert got.name == unit, rel
        assert warnings == []
        # in cm now: every cap is a human vessel end
        radii = [c.radius_cm for c in capped.caps]
        assert 0.03 < min(radii) and max(radii) < 2.0, rel


def test_labelled_centerline_unit_inferred_from_its_end_points(shared_data, tmp_path):
    from vtk.util.numpy_support import numpy_to_vtk, vtk_to_numpy

    from rom2fmu.geometry.centerline_io import (
        centerline_length_unit, read_labelled_centerline, read_polydata, write_labelled_centerline, write_polydata)

    src = shared_data / "sv_demo_aorta_iliac" / "centerlines.vtp"
    unit, warnings = centerline_length_unit(src)
    assert (unit.name, unit.inferred, warnings) == ("cm", True, []) and unit.line.startswith("units: cm, inferred")
    unit, (warning,) = centerline_length_unit(src, "mm")  # a cm file said to be in mm
    assert unit.line == "units: mm, as given" and warning.endswith("if the file is in cm, give units=cm")
    # the same file in mm: coordinates, Path and MISR times 10, areas times 100
    poly = read_polydata(src)
    pts = poly.GetPoints()
    pts.SetData(numpy_to_vtk(vtk_to_numpy(pts.GetData()).astype(float) * 10.0, deep=True))
    for name, power in (("Path", 1), ("MaximumInscribedSphereRadius", 1), ("CenterlineSectionArea", 2)):
        arr = poly.GetPointData().GetArray(name)
        scaled = numpy_to_vtk(vtk_to_numpy(arr).astype(float) * 10.0**power, deep=True)
        scaled.SetName(name)
        poly.GetPointData().AddArray(scaled)
    write_polydata(poly, tmp_path / "mm.vtp")
    assert centerline_length_unit(tmp_path / "mm.vtp")[0].name == "mm"
    ref, mm = read_labelled_centerline(src), read_labelled_centerline(tmp_path / "mm.vtp", units="mm")
    np.testing.assert_allclose(mm.points_cm, ref.points_cm, rtol=1e-12)
    np.testing.assert_allclose(mm.area_cm2, ref.area_cm2, rtol=1e-12)
    # ours name their caps and are in cm
    write_labelled_centerline(ref, tmp_path / "ours.vtp")
    assert centerline_length_unit(tmp_path / "ours.vtp")[0].line == "units: cm (a centerline written by rom2fmu, which writes cm)"


def test_a_later_failure_after_an_implausible_unit_names_the_unit(demo, monkeypatch):
    import rom2fmu.geometry.pipeline as pipeline

    def no_centerline(capped, **_):
        raise InputError(f"{capped.surface.source}: VMTK found no centerline")

    monkeypatch.setattr(pipeline, "centerline_from_capped", no_centerline)
    with pytest.raises(InputError, match=r"VMTK found no centerline; but first check the unit: .*give units=cm$"):
        pipeline.centerline_from_trisurface(demo, units="mm")
    with pytest.raises(InputError, match=r"VMTK found no centerline$"):  # a plausible unit: the error as it is
        pipeline.centerline_from_trisurface(demo, units="cm")
