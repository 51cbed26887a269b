"""The Boileau et al. 2015 cases (cca, uta, ibif) as surfaces, and where their 3D series are.

Each case's vessels are drawn with the openBF file's lengths and the benchmark's radii at the
diastolic pressure (:data:`testkit.boileau.BENCHMARK_WALLS`): the 3D FSI mesh is the lumen at
Pd (its dr column is 0 there), so a segmentation of that model would give these radii. The
files' R0 is the zero-pressure radius of the same law, smaller by 3/4 R^2 Pd / (E h)
(cca 4 %, uta 10 %, ibif 9-12 %). Caps are named so that ``rom2fmu convert-bc`` of the
openBF file fits them: the inlet ``inlet``, each outlet by its vessel's ``label``.

The aortic bifurcation's iliacs leave the aorta's end symmetrically at
:data:`IBIF_HALF_ANGLE_DEG` from its axis. The 0D and 1D models do not depend on the angle
(their junctions hold one static pressure); it only sets how long the junction region is
that the centerline pipeline takes out of the branches.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rom2fmu.geometry import idealized
from rom2fmu.geometry.surface import TriSurface
from testkit.boileau import BENCHMARK_WALLS, CASES

#: half the angle between the two iliacs of ibif [deg]
IBIF_HALF_ANGLE_DEG = 30.0
#: surface grid spacing in lumen radii of the smallest vessel: 8 grid cells across the
#: diameter, about what a CT segmentation of these vessels has (cca: 0.75 mm at a 6 mm lumen)
SPACING_RADII = 0.25


@dataclass(frozen=True)
class Location:
    """A place where the benchmark gives a 3D series: its label, the point [cm] on the vessel
    axis, the vessel (index in the openBF file) and the distance along it [cm]."""

    label: str
    point_cm: tuple[float, float, float]
    vessel: int
    distance_cm: float


def _lengths_cm(case_dir: Path, case: str) -> list[tuple[str, float]]:
    import yaml

    spec = yaml.safe_load((Path(case_dir) / CASES[case][0]).read_text())
    return [(v["label"], float(v["L"]) * 100.0) for v in spec["network"]]


def benchmark_model(case_dir: str | Path, case: str) -> idealized.IdealizedModel:
    """The implicit-function model of a case (cm): lengths from its openBF file, radii from
    the benchmark's walls at Pd, caps named ``inlet`` and after the outlet vessels."""
    vessels = _lengths_cm(Path(case_dir), case)
    radii = [w[0] for w in BENCHMARK_WALLS[case][1]]
    if case in ("cca", "uta"):
        (label, length), = vessels
        return idealized.tube(length, radii[0], outlet=label)
    (_, parent), (d1, daughter), (d2, daughter2) = vessels
    if daughter2 != daughter or radii[1] != radii[2]:
        raise ValueError(f"{case}: the generator draws symmetric daughters")
    return idealized.bifurcation(parent, radii[0], daughter, radii[1], IBIF_HALF_ANGLE_DEG,
                                 blend_cm=0.25 * radii[1], outlets=(d1, d2))


def benchmark_surface(case_dir: str | Path, case: str) -> TriSurface:
    """The closed, capped surface of a case [cm] with ``ModelFaceID`` and face names."""
    model = benchmark_model(case_dir, case)
    r_min = min(v.radius_cm for v in model.vessels)
    return idealized.build_surface(model, spacing_cm=SPACING_RADII * r_min)


def locations(case_dir: str | Path, case: str) -> list[Location]:
    """The 3D series' locations of a case (``CASES``: mid-vessel or a vessel's end)."""
    model = benchmark_model(case_dir, case)
    out = []
    for label, _, _, vessel, where in CASES[case][1]:
        v = model.vessels[vessel]
        s = 0.5 * v.length_cm if where == "mid" else v.length_cm
        point = np.asarray(v.start) + s / v.length_cm * (np.asarray(v.end) - np.asarray(v.start))
        out.append(Location(label, tuple(float(x) for x in point), vessel, s))
    return out
