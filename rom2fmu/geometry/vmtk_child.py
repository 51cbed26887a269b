"""VMTK's centerline filter in a child process that can be given up on: ``timeout=``.

VMTK's Delaunay and backtracing steps are C++ that Python cannot interrupt, and on a bad
surface they can spin for minutes (a surface far from the origin did before the pipeline
moved it there; a degenerate one still may). A thread cannot be stopped; a child process can.
The child is a fresh interpreter (``python -m rom2fmu.geometry.vmtk_child``), not a fork, so
it holds none of the parent's threads or locks and needs no ``__main__`` guard in the
caller's script. The surface goes in and the centerlines come back as ``.npz`` bytes
through the child's stdin and stdout; the child's cost is its start (about 1 s: vtk and
vmtk load), paid only when a time limit is given.
"""
from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import vtk
from vtk.util.numpy_support import numpy_to_vtk, vtk_to_numpy

from rom2fmu.errors import InputError
from rom2fmu.geometry.centerlines import RADIUS_ARRAY, run_centerline_filter
from rom2fmu.geometry.surface import TriSurface, to_polydata


def centerlines_in_child(surface: TriSurface, source_id: int, target_ids: list[int],
                         timeout_s: float) -> vtk.vtkPolyData:
    """``centerlines.run_centerline_filter`` on ``surface`` in a child process; past
    ``timeout_s`` seconds the child is killed and ``InputError`` names the surface and the fix."""
    sent = io.BytesIO()
    np.savez(sent, points=surface.points_cm, triangles=surface.triangles, source=np.int64(source_id),
             targets=np.asarray(target_ids, dtype=np.int64))
    package_root = str(Path(__file__).resolve().parents[2])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [package_root, os.environ.get("PYTHONPATH")]))}
    child = subprocess.Popen([sys.executable, "-m", "rom2fmu.geometry.vmtk_child"], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    try:
        out, err = child.communicate(sent.getvalue(), timeout=timeout_s)
    except subprocess.TimeoutExpired:
        raise InputError(f"{surface.source}: centerlines: VMTK gave no result within timeout_s={timeout_s:g} s "
                         "(stopped); check the surface (closed, no degenerate or self-intersecting triangles: "
                         "remesh it), or give a larger timeout_s=") from None
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    if child.returncode != 0:
        last = (err.decode("utf-8", "replace").strip().splitlines() or ["no message"])[-1]
        raise InputError(f"{surface.source}: centerlines: VMTK's process failed (exit status {child.returncode}: "
                         f"{last}); check the surface (closed, no degenerate triangles: remesh it)")
    return _polydata(np.load(io.BytesIO(out)))


def _polydata(arrays) -> vtk.vtkPolyData:
    """The filter's output as the parent uses it: points, polylines and the radius array."""
    poly = vtk.vtkPolyData()
    pts = vtk.vtkPoints()
    pts.SetData(numpy_to_vtk(np.ascontiguousarray(arrays["points"]), deep=True))
    poly.SetPoints(pts)
    lines = vtk.vtkCellArray()
    lines.SetData(numpy_to_vtk(arrays["offsets"], deep=True, array_type=vtk.VTK_ID_TYPE),
                  numpy_to_vtk(arrays["connectivity"], deep=True, array_type=vtk.VTK_ID_TYPE))
    poly.SetLines(lines)
    radius = numpy_to_vtk(np.ascontiguousarray(arrays["radius"]), deep=True)
    radius.SetName(RADIUS_ARRAY)
    poly.GetPointData().AddArray(radius)
    return poly


def _main() -> None:
    """The child: the surface from stdin, the centerlines to stdout."""
    got = np.load(io.BytesIO(sys.stdin.buffer.read()))
    surface = TriSurface(got["points"], got["triangles"], None)
    out = run_centerline_filter(to_polydata(surface), int(got["source"]), got["targets"].tolist())
    arrays = {"points": np.zeros((0, 3)), "radius": np.zeros(0), "offsets": np.zeros(1, np.int64),
              "connectivity": np.zeros(0, np.int64)}
    if out.GetNumberOfPoints():
        arrays = {"points": vtk_to_numpy(out.GetPoints().GetData()).astype(float),
                  "radius": vtk_to_numpy(out.GetPointData().GetArray(RADIUS_ARRAY)).astype(float),
                  "offsets": vtk_to_numpy(out.GetLines().GetOffsetsArray()).astype(np.int64),
                  "connectivity": vtk_to_numpy(out.GetLines().GetConnectivityArray()).astype(np.int64)}
    sent = io.BytesIO()
    np.savez(sent, **arrays)
    sys.stdout.buffer.write(sent.getvalue())


if __name__ == "__main__":
    _main()
