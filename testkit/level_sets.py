"""Surfaces of distance functions sampled on a grid, for geometry tests: the zero level set
extracted by VTK's flying edges, unsmoothed (faceted like a segmentation's)."""
from __future__ import annotations

import numpy as np
import vtk
from vtk.util.numpy_support import numpy_to_vtk


def zero_level_set(sdf: np.ndarray, origin: tuple[float, float, float], spacing: float) -> vtk.vtkPolyData:
    """The surface where ``sdf`` (indexed x, y, z on a grid of ``spacing`` from ``origin``) is 0."""
    image = vtk.vtkImageData()
    image.SetDimensions(*sdf.shape)
    image.SetOrigin(*origin)
    image.SetSpacing(spacing, spacing, spacing)
    image.GetPointData().SetScalars(numpy_to_vtk(np.ascontiguousarray(sdf.transpose(2, 1, 0).ravel()), deep=True))
    contour = vtk.vtkFlyingEdges3D()
    contour.SetInputData(image)
    contour.SetValue(0, 0.0)
    contour.Update()
    return contour.GetOutput()
