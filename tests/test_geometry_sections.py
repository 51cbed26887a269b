"""Slicing: in-plane contour areas against analytic ellipses, the MISR fallback flag, and the
junction criteria (colours crossed, chains inside the contour)."""
from __future__ import annotations

import numpy as np
import pytest

from rom2fmu.geometry import idealized
from rom2fmu.geometry.caps import find_caps
from rom2fmu.geometry.sections import slice_sections


@pytest.fixture(scope="module")
def tube():
    """A closed tube of radius 0.5 cm along z from 0 to 4 cm, finely meshed."""
    return find_caps(idealized.build_surface(idealized.tube(length_cm=4.0, radius_cm=0.5),
                                             spacing_cm=0.05)).surface


def test_oblique_slices_are_ellipses_of_area_pi_r2_over_cos(tube):
    angles = np.radians([0.0, 20.0, 40.0, 55.0])
    normals = np.column_stack([np.sin(angles), np.zeros_like(angles), np.cos(angles)])
    centres = np.tile([0.0, 0.0, 2.0], (len(angles), 1))
    sec = slice_sections(tube, centres, normals, np.full(len(angles), 0.5))
    assert not sec.from_misr.any()
    np.testing.assert_allclose(sec.area_cm2, np.pi * 0.25 / np.cos(angles), rtol=0.005)


def test_off_axis_centre_still_gets_the_whole_lumen(tube):
    sec = slice_sections(tube, np.array([[0.3, 0.1, 1.0]]), np.array([[0.0, 0.0, 1.0]]), np.array([0.5]))
    assert sec.area_cm2[0] == pytest.approx(np.pi * 0.25, rel=0.005)


def test_failed_slice_falls_back_to_misr_and_is_flagged(tube):
    # a centre outside the lumen: no contour surrounds it
    sec = slice_sections(tube, np.array([[2.0, 0.0, 2.0], [0.0, 0.0, 2.0]]),
                         np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]), np.array([0.4, 0.5]))
    assert sec.from_misr.tolist() == [True, False]
    assert sec.area_cm2[0] == pytest.approx(np.pi * 0.16)


def test_colours_and_chains_counted_on_the_contour(tube):
    # colour the wall by the sign of x: a slice normal to the axis crosses both colours
    colour = (tube.points_cm[:, 0] > 0).astype(int)
    centres = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0], [0.0, 0.0, 3.0],  # chain 0
                        [-0.3, 0.0, 1.5], [-0.2, 0.0, 3.5]])  # chain 1, crossing z = 2 inside the lumen
    normals = np.tile([0.0, 0.0, 1.0], (6, 1))
    edges = np.array([[0, 1], [1, 2], [2, 3], [4, 5]])
    sec = slice_sections(tube, centres, normals, np.full(6, 0.5), point_colour=colour,
                         centerline_edges=edges, centerline_chain=np.array([0, 0, 0, 1]))
    assert sec.n_colours[2] == 2
    # at z = 2 both chains cross inside the contour; at z = 1 only chain 0 (its edge ending there)
    assert sec.n_chains[2] == 2 and sec.n_chains[1] == 1
