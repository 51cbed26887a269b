"""Joints as constraints with Lagrange multipliers (one monolithic system).

At a joint with inlet segments i and outlet segments o (their outlet / inlet end nodes):

    sum Q_i - sum Q_o = 0                      (mass, multiplier mu)
    p(S_k) - p(S_origin) = 0  for every end k   (static pressure, multiplier lambda_k)

the origin being the outlet node of the first inlet segment. The multipliers enter the
nodal rows as the constraint gradients (mu on the momentum rows, lambda_k dp/dS on the
mass rows), which is the reference's formulation, so the nodal equations of the ends stay
those of the segments.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rom2fmu.oned.kernels import add_joint_terms
from rom2fmu.oned.material import Wall
from rom2fmu.oned.mesh import Mesh
from rom2fmu.oned.model import OneDModel


@dataclass(frozen=True)
class Junctions:
    """Index arrays of all joints; ``mass_*`` one entry per attached end, ``link_*`` one per
    pressure constraint."""

    mass_node: np.ndarray     # node of each attached end
    mass_sign: np.ndarray     # +1 inlet segment end, -1 outlet segment end
    mass_dof: np.ndarray      # multiplier mu of the joint of each end
    link_node: np.ndarray     # end whose pressure equals the origin's
    link_origin: np.ndarray   # the joint's origin node
    link_dof: np.ndarray      # multiplier lambda of the link
    n_multipliers: int
    wall_k: Wall | None = None  # wall at link_node / link_origin (set by :meth:`on_mesh`)
    wall_o: Wall | None = None
    wall_rows: tuple | None = None  # the two walls packed for the compiled residual

    @classmethod
    def from_model(cls, model: OneDModel, first_node: np.ndarray, last_node: np.ndarray,
                   dof0: int) -> "Junctions":
        index = model.segment_index()
        mass_node, mass_sign, mass_dof, link_node, link_origin, link_dof = [], [], [], [], [], []
        dof = dof0
        for j in model.joints:
            ends = [(int(last_node[index[i]]), 1.0) for i in j.inlet_segments]
            ends += [(int(first_node[index[o]]), -1.0) for o in j.outlet_segments]
            mu = dof
            dof += 1
            origin = ends[0][0]
            for node, sign in ends:
                mass_node.append(node)
                mass_sign.append(sign)
                mass_dof.append(mu)
            for node, _ in ends[1:]:
                link_node.append(node)
                link_origin.append(origin)
                link_dof.append(dof)
                dof += 1
        arr = lambda x, t=int: np.array(x, dtype=t)  # noqa: E731
        return cls(arr(mass_node), arr(mass_sign, float), arr(mass_dof), arr(link_node), arr(link_origin),
                   arr(link_dof), dof - dof0)

    def on_mesh(self, mesh: Mesh) -> "Junctions":
        """A copy that knows the wall at its linked nodes."""
        wall_k, wall_o = mesh.wall_node.take(self.link_node), mesh.wall_node.take(self.link_origin)
        return Junctions(self.mass_node, self.mass_sign, self.mass_dof, self.link_node, self.link_origin,
                         self.link_dof, self.n_multipliers, wall_k, wall_o, (wall_k.packed(), wall_o.packed()))

    def add_residual(self, u: np.ndarray, res: np.ndarray) -> None:
        """Add the constraints and their multiplier terms to ``res``."""
        add_joint_terms(u, self.mass_node, self.mass_sign, self.mass_dof, self.link_node, self.link_origin,
                         self.link_dof, self.wall_rows[0], self.wall_rows[1], res)

    def pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of the Jacobian entries, in the order of :meth:`jacobian`."""
        qn = 2 * self.mass_node + 1
        nk, no = 2 * self.link_node, 2 * self.link_origin
        rows = np.concatenate([qn, self.mass_dof, nk, nk, no, no, self.link_dof, self.link_dof])
        cols = np.concatenate([self.mass_dof, qn, nk, self.link_dof, no, self.link_dof, nk, no])
        return rows, cols

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        """Values at :meth:`pattern`."""
        lam = u[self.link_dof]
        s_k, s_o = u[2 * self.link_node], u[2 * self.link_origin]
        dp_k, dp_o = self.wall_k.dp_ds(s_k), self.wall_o.dp_ds(s_o)
        d2_k, d2_o = self.wall_k.d2p_ds2(s_k), self.wall_o.d2p_ds2(s_o)
        return np.concatenate([self.mass_sign, self.mass_sign, -d2_k * lam, -dp_k, d2_o * lam, dp_o, -dp_k, dp_o])
