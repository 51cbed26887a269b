"""Plain data for a 1D blood-flow network: what an svOneDSolver deck says, and nothing more.

All quantities are CGS (cm, g, s; pressure in dyn/cm^2 = barye, flow in mL/s = cm^3/s,
area in cm^2). The geometry pipeline builds a :class:`OneDModel` directly (or writes deck
text that :func:`rom2fmu.oned.deck.read_deck` turns into one); the solver reads it and never
writes to it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

#: outlet conditions the solver knows (``NOBOUND`` = the segment ends in a joint)
OUTLET_TYPES = ("NOBOUND", "PRESSURE", "PRESSURE_WAVE", "RESISTANCE", "RCR", "CORONARY")
#: inlet conditions of the first segment
INLET_TYPES = ("FLOW", "PRESSURE_WAVE")
LOSS_TYPES = ("NONE", "STENOSIS")
#: wall laws; the index of a kind is its code in the compiled kernels (SMALL_DISPLACEMENT is
#: rom2fmu's, svOneDSolver has only the first two)
MATERIAL_TYPES = ("OLUFSEN", "LINEAR", "SMALL_DISPLACEMENT")


@dataclass(frozen=True)
class Node:
    """A point of the network drawing (cm); used for output geometry only."""

    name: str
    x_cm: float
    y_cm: float
    z_cm: float


@dataclass(frozen=True)
class Joint:
    """A junction: the outlet ends of ``inlet_segments`` meet the inlet ends of
    ``outlet_segments`` (segment ids). Mass is conserved and the static pressure of every
    attached end is the same."""

    name: str
    node: str
    inlet_segments: tuple[int, ...]
    outlet_segments: tuple[int, ...]


@dataclass(frozen=True)
class DataTable:
    """``DATATABLE name LIST``: rows of (time_s, value); meaning depends on the user.

    Boundary parameter tables (RESISTANCE, RCR, CORONARY) keep their parameters in the
    value column, in the order the deck format defines.
    """

    name: str
    times: tuple[float, ...]
    values: tuple[float, ...]


@dataclass(frozen=True)
class Material:
    """Blood and wall law of a segment.

    ``kind`` OLUFSEN: p = pref + 4/3 (k1 exp(k2 r0) + k3) (1 - sqrt(S0/S));
    ``kind`` LINEAR:  p = pref + k1 (sqrt(S/S0) - 1)  (k2, k3 unused).
    ``kind`` SMALL_DISPLACEMENT: p = pref + k1/2 (S/S0 - 1), LINEAR's tangent at S0, with the
    fluid on the reference section S0 (convective flux Q^2/S0, friction N Q/S0, pressure
    force S0 dp/dz): the 1D reduction of a linear membrane with linear kinematics, such as
    the coupled-momentum method's 3D FSI (k2, k3 unused; not an svOneDSolver type).
    ``zeta`` is the velocity-profile exponent: momentum correction 1 + 1/(1+zeta),
    friction N = -2 pi nu (zeta + 2) (zeta = 2: Poiseuille, -8 pi nu).
    ``flux_coefficient``, when given, replaces that momentum correction in the convective
    flux (Q^2/S times it) and leaves the friction to ``zeta``: openBF and the Boileau et al.
    2015 benchmark take 1 (a flat profile for the flux) with the friction of zeta = 9. The
    deck format has no field for it (svOneDSolver derives both from zeta).
    """

    name: str
    kind: str
    density_g_cm3: float
    viscosity_poise: float
    pref_barye: float
    zeta: float
    k1: float
    k2: float = 0.0
    k3: float = 0.0
    flux_coefficient: float | None = None


@dataclass(frozen=True)
class Segment:
    """One vessel: ``length_cm`` split in ``n_elements`` equal linear finite elements.

    ``area_in_cm2`` / ``area_out_cm2`` are the lumen areas at the reference pressure
    (radius tapers linearly between them). ``loss`` STENOSIS adds the Young-Tsai / Wan et al.
    loss computed with ``upstream_segment``. ``outlet`` is the outlet condition with its
    parameter table ``outlet_table`` (``NONE`` for NOBOUND).
    """

    name: str
    id: int
    length_cm: float
    n_elements: int
    in_node: str
    out_node: str
    area_in_cm2: float
    area_out_cm2: float
    q0_ml_s: float
    material: str
    loss: str = "NONE"
    branch_angle: float = 0.0
    upstream_segment: int = 0
    branch_segment: int = 0
    outlet: str = "NOBOUND"
    outlet_table: str = "NONE"


@dataclass(frozen=True)
class SolverOptions:
    """``SOLVEROPTIONS``: backward-Euler step, saving, quadrature, inlet and Newton settings.

    ``n_steps`` time steps of ``dt_s``; every ``save_every``-th state is kept (plus the
    initial one). ``conservative`` False (advective form) is read but solved in the
    conservative form, which the reference recommends. ``stabilization`` switches the
    Galerkin/least-squares term on.
    """

    dt_s: float
    save_every: int
    n_steps: int
    quad_points: int
    inlet_table: str
    inlet_type: str
    newton_tol: float
    conservative: bool = True
    stabilization: bool = True


@dataclass
class OneDModel:
    """A whole deck: name, geometry, laws, tables, solver options, output kind."""

    name: str
    nodes: list[Node] = field(default_factory=list)
    joints: list[Joint] = field(default_factory=list)
    segments: list[Segment] = field(default_factory=list)
    tables: dict[str, DataTable] = field(default_factory=dict)
    materials: dict[str, Material] = field(default_factory=dict)
    options: SolverOptions | None = None
    output: str = "TEXT"
    source: str = "<model>"
    #: comment lines (without ``#``) a written deck starts with: its origin, where each cap is
    comments: tuple[str, ...] = ()

    def segment_index(self) -> dict[int, int]:
        """Segment id -> position in ``segments``."""
        return {seg.id: k for k, seg in enumerate(self.segments)}
