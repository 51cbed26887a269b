"""Make the built-in idealized geometries and run the surface stages on the demo.

    .venv/bin/python examples/make_geometry.py [OUTPUT_FOLDER]   (default: ./geometry_out)

Writes, for each model, ``<name>.vtp`` (closed surface with ModelFaceID) and ``<name>.mdl``
(its face names, SimVascular's format), so that ``rom2fmu <name>.vtp -o net.json ...`` reads
them like a SimVascular model. Then computes the labelled centerline of the demo bifurcation
(VMTK centerlines, sliced areas, branches and junctions) and writes ``demo_centerline.vtp``,
which ParaView opens (colour by BranchId, CenterlineSectionArea, ...).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from rom2fmu.geometry import idealized
from rom2fmu.geometry.centerline_io import write_labelled_centerline
from rom2fmu.geometry.pipeline import centerline_from_surface
from rom2fmu.progress import Progress


def main() -> int:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "geometry_out")
    models = {
        "demo": idealized.demo_surface(),
        "tube": idealized.build_surface(idealized.tube(length_cm=4.0, radius_cm=0.5)),
        "stenosed_tube": idealized.build_surface(idealized.stenosed_tube(length_cm=4.0, radius_cm=0.5)),
    }
    for name, surface in models.items():
        mdl = idealized.write_model_surface(surface, out / f"{name}.vtp")
        faces = ", ".join(n for n, kind in surface.face_names.values() if kind == "cap")
        print(f"{out / name}.vtp: {surface.n_triangles} triangles, caps {faces} (names in {mdl.name})")

    cl, report = centerline_from_surface(out / "demo.vtp", progress=Progress())
    write_labelled_centerline(cl, out / "demo_centerline.vtp")
    print(f"inlet {report.inlet}: {report.inlet_reason}")
    for b in range(cl.branch_id.max() + 1):
        on = cl.branch_id == b
        print(f"branch {b}: {cl.path_cm[on].max():.2f} cm, area {cl.area_cm2[on].min():.3f}.."
              f"{cl.area_cm2[on].max():.3f} cm^2")
    print(f"{cl.bifurcation_id.max() + 1} junction(s); stages: "
          + ", ".join(f"{k} {v:.2f} s" for k, v in report.timings_s.items()))
    print(f"labelled centerline written to {out / 'demo_centerline.vtp'} "
          f"(min area {np.min(cl.area_cm2):.3f} cm^2 at the stenosis of outlet_1)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
