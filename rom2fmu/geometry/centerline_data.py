"""The labelled centerline: the plain-data hand-over from the surface stages to the ROM stages.

Produced by ``rom2fmu.geometry.pipeline`` from a surface (or read from SimVascular's own
centerline VTP), consumed by ``rom2fmu.geometry.segments`` and the network builders.
Needs numpy only (no vtk), so everything downstream of it stays vtk-free.
Conventions follow SimVascular's ROM centerline arrays (see ../shared/docs/rom-pipeline.md).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class LabelledCenterline:
    """A merged centerline tree in cm, labelled into branches and junctions.

    Attributes:
        points_cm: (n, 3) point coordinates [cm].
        edges: (m, 2) point-index pairs of the line cells, each oriented downstream
            (first index nearer the inlet along the tree).
        branch_id: (n,) ``BranchId``: 0 at the inlet branch, increasing downstream; -1 in junctions.
        bifurcation_id: (n,) ``BifurcationId``: junction id; -1 in branches.
        path_cm: (n,) ``Path``: arc length from the start of the point's branch or junction [cm].
        global_node_id: (n,) ``GlobalNodeId``.
        centerline_id: (n, k) ``CenterlineId``: 1 where source centerline j (one per outlet)
            passes through the point, else 0.
        area_cm2: (n,) ``CenterlineSectionArea``: lumen area of the slice at the point [cm^2].
        misr_cm: (n,) ``MaximumInscribedSphereRadius`` [cm].
        area_from_misr: (n,) True where slicing failed and the area is pi * misr^2 instead.
        caps: cap name -> index of the centerline end point at that cap (inlet included).
        inlet: name of the inlet cap (a key of ``caps``).
        source_unit: the length unit of the file the centerline came from ("cm" when built in
            memory): SimVascular's boundary-condition files of the model are in its unit system.
    """

    points_cm: np.ndarray
    edges: np.ndarray
    branch_id: np.ndarray
    bifurcation_id: np.ndarray
    path_cm: np.ndarray
    global_node_id: np.ndarray
    centerline_id: np.ndarray
    area_cm2: np.ndarray
    misr_cm: np.ndarray
    area_from_misr: np.ndarray
    caps: dict[str, int]
    inlet: str
    source_unit: str = "cm"

    @property
    def n_points(self) -> int:
        return int(self.points_cm.shape[0])

    @property
    def outlets(self) -> list[str]:
        """Cap names other than the inlet, in a stable (sorted) order."""
        return sorted(name for name in self.caps if name != self.inlet)
