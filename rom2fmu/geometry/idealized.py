"""Idealized vessels built from an implicit function: tubes, stenoses, bifurcations.

A model is a set of straight vessels (start, end, radius, optional taper and stenosis). The
lumen is the zero level set of a smooth union of their signed distance functions, extracted
on a regular grid (``vtkFlyingEdges3D``). Free vessel ends are then cut by their end planes
(so each open end is an exactly planar loop) and closed by flat caps; the result carries a
``ModelFaceID`` (1 = wall, then one per cap) and face names, like a SimVascular model.

The radius along a vessel is known in closed form (``Vessel.radius_at``), so sections of
these models have analytic areas, for tests. ``demo_surface()`` is the built-in geometry of
``rom2fmu demo`` and the README: an aortic-like bifurcation with a stenosis in one daughter.
"""
from __future__ import annotations

import os
from xml.sax.saxutils import quoteattr
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import vtk
from vtk.util.numpy_support import numpy_to_vtk, vtk_to_numpy

from rom2fmu.atomic import atomic_path
from rom2fmu.geometry.caps import WALL_FACE_ID, close_open_ends
from rom2fmu.geometry.centerline_io import write_polydata
from rom2fmu.geometry.surface import TriSurface, surface_from_polydata, to_polydata


# Laplacian smoothing passes that spread the extracted vertices evenly before re-projection.
SMOOTHING_ITERATIONS = 30
# Default grid spacing, as a fraction of the smallest lumen radius.
SPACING_RADII = 0.25


@dataclass(frozen=True)
class Stenosis:
    """A smooth (cosine) narrowing: centre at ``position`` (0..1 along the vessel), total
    length ``length_cm``, lumen area reduced by ``area_reduction`` (0..1) at its centre."""

    position: float
    length_cm: float
    area_reduction: float


@dataclass(frozen=True)
class Vessel:
    """A straight vessel from ``start`` to ``end`` [cm] with linearly tapering radius [cm]."""

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    radius_cm: float
    end_radius_cm: float | None = None
    stenosis: Stenosis | None = None

    @property
    def length_cm(self) -> float:
        return float(np.linalg.norm(np.subtract(self.end, self.start)))

    def radius_at(self, s_cm: np.ndarray) -> np.ndarray:
        """Lumen radius [cm] at arc length ``s_cm`` from the start (clamped to the vessel)."""
        length = self.length_cm
        t = np.clip(np.asarray(s_cm, dtype=float) / length, 0.0, 1.0)
        r1 = self.radius_cm if self.end_radius_cm is None else self.end_radius_cm
        r = self.radius_cm + (r1 - self.radius_cm) * t
        if self.stenosis is not None:
            st = self.stenosis
            u = (t * length - st.position * length) / (0.5 * st.length_cm)
            dip = np.where(np.abs(u) < 1.0, 0.5 * (1.0 + np.cos(np.pi * u)), 0.0)
            r = r * (1.0 - (1.0 - np.sqrt(1.0 - st.area_reduction)) * dip)
        return r

    def area_at(self, s_cm: np.ndarray) -> np.ndarray:
        """Analytic lumen area [cm^2] of the section normal to the vessel at ``s_cm``."""
        return np.pi * self.radius_at(s_cm) ** 2

    def poiseuille_resistance(self, viscosity: float, samples: int = 20001) -> float:
        """Viscous resistance 8 pi mu int_0^L ds / A(s)^2 [dyn s/cm^5] of the whole vessel for
        a viscosity ``viscosity`` [P]: Poiseuille flow in every section (the lubrication
        limit, exact for a slowly varying lumen at low Reynolds number)."""
        s = np.linspace(0.0, self.length_cm, samples)
        return float(8.0 * np.pi * viscosity * np.trapezoid(1.0 / self.area_at(s) ** 2, s))

    def young_tsai_coefficient(self, density: float, kt: float) -> float:
        """The turbulent (expansion) term of Young and Tsai's stenosis loss: dP = K Q|Q| with
        K = kt rho / 2 (A0/As - 1)^2 / A0^2 [g/cm^7], A0 the unstenosed area at the throat and
        As the throat's area, for a density ``density`` [g/cm^3] and loss coefficient ``kt``;
        0 for a vessel without stenosis."""
        if self.stenosis is None:
            return 0.0
        throat = self.stenosis.position * self.length_cm
        a0 = float(replace(self, stenosis=None).area_at(throat))
        a_s = float(self.area_at(throat))
        return 0.5 * kt * density * (a0 / a_s - 1.0) ** 2 / a0**2


@dataclass(frozen=True)
class End:
    """A free vessel end that becomes a cap named ``name``."""

    vessel: int
    at_start: bool
    name: str


@dataclass
class IdealizedModel:
    """Vessels, their named free ends, and the inlet's name."""

    vessels: list[Vessel]
    ends: list[End]
    inlet: str
    smoothing_cm: float = 0.0  # blend radius of the smooth union at junctions


def tube(length_cm: float = 10.0, radius_cm: float = 0.5, end_radius_cm: float | None = None, *,
         inlet: str = "inlet", outlet: str = "outlet") -> IdealizedModel:
    """A straight vessel along +z: cap ``inlet`` at z = 0 with radius ``radius_cm``, cap
    ``outlet`` at z = length with ``end_radius_cm`` (default the same: a cylinder; otherwise
    the radius tapers linearly)."""
    v = Vessel((0.0, 0.0, 0.0), (0.0, 0.0, length_cm), radius_cm, end_radius_cm)
    return IdealizedModel([v], [End(0, True, inlet), End(0, False, outlet)], inlet)


def stenosed_tube(length_cm: float = 10.0, radius_cm: float = 0.5, area_reduction: float = 0.75,
                  stenosis_length_cm: float = 2.0) -> IdealizedModel:
    """A cylinder along +z with a cosine stenosis in its middle."""
    v = Vessel((0.0, 0.0, 0.0), (0.0, 0.0, length_cm), radius_cm,
               stenosis=Stenosis(0.5, stenosis_length_cm, area_reduction))
    return IdealizedModel([v], [End(0, True, "inlet"), End(0, False, "outlet")], "inlet")


def bifurcation(parent_length_cm: float = 6.0, parent_radius_cm: float = 0.6,
                daughter_length_cm: float = 5.0, daughter_radius_cm: float = 0.45,
                half_angle_deg: float = 30.0, stenosis: Stenosis | None = None,
                blend_cm: float = 0.15, *, inlet: str = "inlet",
                outlets: tuple[str, str] = ("outlet_1", "outlet_2")) -> IdealizedModel:
    """A parent vessel along +z splitting symmetrically into two daughters in the x-z plane,
    each ``half_angle_deg`` off the parent's axis; the daughters start at the parent's end
    (the fork), so every vessel keeps its full length. Caps: ``inlet`` at the parent's start,
    ``outlets`` at the +x and -x daughters' ends.

    ``stenosis`` (if given) narrows the first daughter (the +x one).
    """
    a = np.radians(half_angle_deg)
    fork = (0.0, 0.0, parent_length_cm)
    ends = []
    vessels = [Vessel((0.0, 0.0, 0.0), fork, parent_radius_cm)]
    for k, side in enumerate((1.0, -1.0)):
        tip = (side * daughter_length_cm * np.sin(a), 0.0, parent_length_cm + daughter_length_cm * np.cos(a))
        vessels.append(Vessel(fork, tip, daughter_radius_cm, stenosis=stenosis if k == 0 else None))
        ends.append(End(k + 1, False, outlets[k]))
    return IdealizedModel(vessels, [End(0, True, inlet), *ends], inlet, smoothing_cm=blend_cm)


def demo_model() -> IdealizedModel:
    """The built-in demo: an aortic-like bifurcation, 60 % area stenosis in ``outlet_1``."""
    return bifurcation(stenosis=Stenosis(position=0.5, length_cm=1.5, area_reduction=0.6))


def _segment_sdf(x: np.ndarray, v: Vessel, extend_start: float, extend_end: float) -> np.ndarray:
    """Signed distance-like function of one vessel (negative inside), extended past free ends."""
    a, b = np.asarray(v.start, float), np.asarray(v.end, float)
    axis = (b - a) / v.length_cm
    s = (x - a) @ axis
    s_clamped = np.clip(s, -extend_start, v.length_cm + extend_end)
    foot = a + s_clamped[..., None] * axis
    return np.linalg.norm(x - foot, axis=-1) - v.radius_at(s)


def _smooth_min(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    if k <= 0:
        return np.minimum(a, b)
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def _end_geometry(model: IdealizedModel, end: End) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre [cm], outward unit normal and radius [cm] of a free end."""
    v = model.vessels[end.vessel]
    a, b = np.asarray(v.start, float), np.asarray(v.end, float)
    axis = (b - a) / v.length_cm
    if end.at_start:
        return a, -axis, float(v.radius_at(0.0))
    return b, axis, float(v.radius_at(v.length_cm))


def model_field(model: IdealizedModel, x: np.ndarray) -> np.ndarray:
    """The implicit function of ``model`` at points ``x`` (..., 3) [cm]: negative inside the
    lumen, zero on the wall; free ends are extended past their cap planes (cut later)."""
    margin = 2.0 * _max_radius(model)
    free = {(e.vessel, e.at_start) for e in model.ends}
    out = None
    for i, v in enumerate(model.vessels):
        ext = (margin if (i, True) in free else 0.0, margin if (i, False) in free else 0.0)
        sdf = _segment_sdf(x, v, *ext)
        out = sdf if out is None else _smooth_min(out, sdf, model.smoothing_cm)
    return out


def _radii(model: IdealizedModel) -> np.ndarray:
    return np.concatenate([v.radius_at(np.linspace(0, v.length_cm, 200)) for v in model.vessels])


def _max_radius(model: IdealizedModel) -> float:
    return float(_radii(model).max())


def project_onto_wall(model: IdealizedModel, x: np.ndarray, steps: int = 4) -> np.ndarray:
    """Newton steps moving points onto the zero level set along the (numerical) gradient."""
    eps = 1e-4 * float(_radii(model).min())
    for _ in range(steps):
        f = model_field(model, x)
        grad = np.stack([(model_field(model, x + eps * e) - model_field(model, x - eps * e)) / (2 * eps)
                         for e in np.eye(3)], axis=-1)
        x = x - (f / np.maximum(np.einsum("ij,ij->i", grad, grad), 1e-12))[:, None] * grad
    return x


def build_surface(model: IdealizedModel, *, spacing_cm: float | None = None) -> TriSurface:
    """Triangulated, closed surface of ``model`` [cm] with ``ModelFaceID`` and face names.

    The zero level set is extracted on a grid of spacing ``spacing_cm`` (default a quarter of
    the smallest lumen radius), its vertices are spread evenly by Laplacian smoothing (the
    raw extraction clusters vertices near grid nodes, which makes VMTK's Delaunay step slow
    and fragile) and then put back exactly onto the wall by Newton steps on the implicit
    function, so section areas differ from the analytic ones by the chord error only.
    """
    r_min = float(_radii(model).min())
    h = spacing_cm or SPACING_RADII * r_min
    margin = 2.0 * _max_radius(model)
    pts = np.array([p for v in model.vessels for p in (v.start, v.end)], dtype=float)
    lo, hi = pts.min(axis=0) - 2 * margin, pts.max(axis=0) + 2 * margin
    dims = np.ceil((hi - lo) / h).astype(int) + 1
    grid = np.stack(np.meshgrid(*[lo[k] + h * np.arange(dims[k]) for k in range(3)], indexing="ij"), axis=-1)
    field_ = model_field(model, grid)
    image = vtk.vtkImageData()
    image.SetDimensions(*dims.tolist())
    image.SetOrigin(*lo.tolist())
    image.SetSpacing(h, h, h)
    values = numpy_to_vtk(np.ascontiguousarray(field_.transpose(2, 1, 0).ravel()), deep=True)
    values.SetName("sdf")
    image.GetPointData().SetScalars(values)
    contour = vtk.vtkFlyingEdges3D()
    contour.SetInputData(image)
    contour.SetValue(0, 0.0)
    contour.ComputeNormalsOff()
    contour.ComputeGradientsOff()
    smooth = vtk.vtkSmoothPolyDataFilter()
    smooth.SetInputConnection(contour.GetOutputPort())
    smooth.SetNumberOfIterations(SMOOTHING_ITERATIONS)
    smooth.SetRelaxationFactor(0.3)
    smooth.FeatureEdgeSmoothingOff()
    smooth.BoundarySmoothingOn()
    smooth.Update()
    poly = smooth.GetOutput()
    x = vtk_to_numpy(poly.GetPoints().GetData()).astype(float)
    moved = vtk.vtkPoints()
    moved.SetData(numpy_to_vtk(project_onto_wall(model, x), deep=True))
    poly.SetPoints(moved)
    surface = _cut_ends(poly, model)
    closed, centres = close_open_ends(surface)
    names = {WALL_FACE_ID: ("wall", "wall")}
    face_of_end = {}
    for fid, c in centres.items():
        best = min(model.ends, key=lambda e: np.linalg.norm(_end_geometry(model, e)[0] - c))
        face_of_end[best.name] = fid
        names[fid] = (best.name, "cap")
    if len(face_of_end) != len(model.ends):
        raise RuntimeError("idealized model: cut ends do not match the vessel ends one to one")
    closed.face_names = names
    closed.source = "<idealized model>"
    return closed


def _cut_ends(poly: vtk.vtkPolyData, model: IdealizedModel) -> TriSurface:
    """Clip the level-set surface by each free end's plane, near that end only."""
    x = vtk_to_numpy(poly.GetPoints().GetData()).astype(float)
    # positive only in the half-cylinder (radius 2.5 r) beyond each end plane; continuous, so
    # the clip cannot leave stray pieces, and exactly the plane where it crosses the tube
    g = np.full(len(x), -np.inf)
    for end in model.ends:
        centre, normal, r = _end_geometry(model, end)
        along = (x - centre) @ normal
        radial = np.linalg.norm((x - centre) - along[:, None] * normal, axis=1)
        g = np.maximum(g, np.minimum(along, 2.5 * r - radial))
    arr = numpy_to_vtk(g, deep=True)
    arr.SetName("clip")
    poly.GetPointData().SetScalars(arr)
    clip = vtk.vtkClipPolyData()
    clip.SetInputData(poly)
    clip.SetValue(0.0)
    clip.InsideOutOn()  # keep g <= 0
    clip.Update()
    conn = vtk.vtkPolyDataConnectivityFilter()  # drop the cut-off end pieces
    conn.SetInputConnection(clip.GetOutputPort())
    conn.SetExtractionModeToLargestRegion()
    conn.Update()
    out = vtk.vtkPolyData()
    out.ShallowCopy(conn.GetOutput())
    out.GetPointData().Initialize()
    return surface_from_polydata(out, 1.0, "<idealized model>")


# Grid spacing of the demo surface [cm]: about 7000 vertices, so that VMTK takes a few
# seconds; section areas stay within 1 % of the analytic ones (tests).
DEMO_SPACING_CM = 0.1


def demo_surface() -> TriSurface:
    """The built-in demo geometry (``demo_model``) as a closed, named surface [cm]."""
    return build_surface(demo_model(), spacing_cm=DEMO_SPACING_CM)


def write_model_surface(surface: TriSurface, path: str | os.PathLike[str]) -> Path:
    """Write ``surface`` as a VTP with ``ModelFaceID`` and its face names as ``<stem>.mdl`` beside it.

    Returns the path of the .mdl file.
    """
    path = Path(path)
    write_polydata(to_polydata(surface), path)
    mdl = path.with_suffix(".mdl")
    faces = "\n".join(
        f'                <face id="{fid}" name={quoteattr(name)} type={quoteattr(kind)} />'
        for fid, (name, kind) in sorted(surface.face_names.items())
    )
    text = (
        '<?xml version="1.0" encoding="UTF-8" ?>\n<format version="1.0" />\n<model type="PolyData">\n'
        '    <timestep id="0">\n        <model_element type="PolyData">\n            <faces>\n'
        f"{faces}\n            </faces>\n        </model_element>\n    </timestep>\n</model>\n"
    )
    with atomic_path(mdl) as tmp:
        tmp.write_text(text)
    return mdl
