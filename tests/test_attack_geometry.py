"""The issue-21 attack on surfaces, through the command line where it is quick: face names that
would drop a branch, coordinates that are not finite, a surface far from the origin, and the
time limit on VMTK (``--timeout``). Generated surfaces (a coarse idealized tube), no fixtures."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rom2fmu.errors import InputError
from rom2fmu.geometry import idealized
from rom2fmu.geometry.pipeline import centerline_from_trisurface
from testkit.cli_run import refused


@pytest.fixture(scope="module")
def tube():
    """A 3 cm tube of radius 0.5 cm, coarse (about 1900 triangles: VMTK takes a second)."""
    return idealized.build_surface(idealized.tube(length_cm=3.0, radius_cm=0.5), spacing_cm=0.12)


def _files(tube, folder, edit_mdl=lambda t: t, edit=lambda s: s):
    mdl = idealized.write_model_surface(edit(tube), folder / "tube.vtp")
    mdl.write_text(edit_mdl(mdl.read_text()))
    return "tube.vtp"


def test_face_names_that_would_drop_a_branch(tube, tmp_path, capsys):
    names = [n for n, kind in tube.face_names.values() if kind == "cap"]
    alike = _files(tube, tmp_path, lambda t: t.replace(f'name="{names[1]}"', f'name="{names[0]}"'))
    refused([alike, "-o", "net.json", "--default-outlets"], tmp_path, capsys, "tube.mdl", f"'{names[0]}'")
    wall = _files(tube, tmp_path, lambda t: t.replace(f'name="{names[1]}" type="cap"', f'name="{names[1]}" type="wall"'))
    refused([wall, "-o", "net.json", "--default-outlets"], tmp_path, capsys, "tube.vtp", names[1], "wall")


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_coordinates_that_are_not_finite(tube, tmp_path, capsys, value):
    def spoil(s):
        points = s.points_cm.copy()
        points[7, 1] = value
        return dataclasses.replace(s, points_cm=points)

    refused([_files(tube, tmp_path, edit=spoil), "-o", "net.json", "--default-outlets"], tmp_path, capsys, "tube.vtp",
            "not finite")


def test_a_surface_far_from_the_origin_gives_the_centerline_moved(tube):
    """The demo shifted by 1e8 cm spun in VMTK for minutes: the pipeline centres it first."""
    near, _ = centerline_from_trisurface(tube, units="cm")
    far, _ = centerline_from_trisurface(dataclasses.replace(tube, points_cm=tube.points_cm + 1e8), units="cm")
    assert far.n_points == near.n_points
    np.testing.assert_allclose(far.points_cm - 1e8, near.points_cm, atol=1e-5)  # float64 at 1e8: 1.5e-8 cm apart
    np.testing.assert_allclose(far.area_cm2, near.area_cm2, rtol=1e-6)


def test_timeout_runs_vmtk_in_a_child_and_gives_up(tube, tmp_path, capsys):
    """With a time limit VMTK runs in a child process: the same centerline; past the limit, one
    line naming the surface, the step and the fix, and nothing written."""
    here, _ = centerline_from_trisurface(tube, units="cm")
    there, _ = centerline_from_trisurface(tube, units="cm", timeout_s=300)
    np.testing.assert_array_equal(there.points_cm, here.points_cm)
    np.testing.assert_array_equal(there.area_cm2, here.area_cm2)
    with pytest.raises(InputError, match=r"centerlines: VMTK gave no result within timeout_s=0.01 s"):
        centerline_from_trisurface(tube, units="cm", timeout_s=0.01)
    refused([_files(tube, tmp_path), "-o", "net.json", "--default-outlets", "--timeout", "0.01"], tmp_path, capsys,
            "tube.vtp", "centerlines", "--timeout 0.01", "remesh")
