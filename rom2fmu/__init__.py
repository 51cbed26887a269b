"""rom2fmu: 3D vascular surfaces to 0D/1D reduced-order blood-flow models, shipped as FMUs.

The pipeline as library calls (``rom2fmu.pipeline``; the command line is a shell over them):

    import rom2fmu
    net = rom2fmu.build_network("model.vtp", faces="model.mdl", default_outlets="RCR")
    rom2fmu.export_fmu(net, "net.fmu")               # FMI 2.0 co-simulation unit
    table = rom2fmu.simulate(net)                    # svZeroDSolver's result table
    table.where("branch0_seg0")["pressure_in"]       # its columns as numpy arrays
    net.to_json("net.json"); rom2fmu.load_network("net.json")
    deck = rom2fmu.build_oned("model.vtp", faces="model.mdl", default_outlets="RCR")  # 1D model
    tuned = rom2fmu.calibrate(json.load(open("calibrate.json")))    # svZeroDCalibrator's job

The names are loaded on first use, so ``import rom2fmu`` stays cheap (and vtk/vmtk load only
for the geometry stages).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: the public API: name -> module that defines it
_API = {
    "BuildOptions": "rom2fmu.pipeline",
    "build_centerline": "rom2fmu.pipeline",
    "build_tree": "rom2fmu.pipeline",
    "build_network": "rom2fmu.pipeline",
    "build_oned": "rom2fmu.pipeline",
    "export_fmu": "rom2fmu.pipeline",
    "load_network": "rom2fmu.pipeline",
    "simulate": "rom2fmu.pipeline",
    "calibrate": "rom2fmu.calibration",
    "ensemble": "rom2fmu.ensemble",
    "InputError": "rom2fmu.errors",
}

__all__ = ["BuildOptions", "InputError", "build_centerline", "build_network", "build_oned", "build_tree",
           "calibrate", "ensemble", "export_fmu", "load_network", "simulate"]

if TYPE_CHECKING:
    from rom2fmu.calibration import calibrate
    from rom2fmu.ensemble import ensemble
    from rom2fmu.errors import InputError
    from rom2fmu.pipeline import (BuildOptions, build_centerline, build_network, build_oned, build_tree,
                                  export_fmu, load_network, simulate)


def __getattr__(name: str) -> Any:
    if name in _API:
        import importlib  # noqa: PLC0415

        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'rom2fmu' has no attribute {name!r}")
