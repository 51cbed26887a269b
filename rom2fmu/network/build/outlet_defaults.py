"""Documented defaults for what the user did not give: a pulsatile inflow and outlets sized by
Murray's law for a target mean pressure (docs/boundary-conditions.md, "Defaults")."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rom2fmu import physics
from rom2fmu.errors import InputError
from rom2fmu.network.build.conditions import RCR, BoundaryConditions, Inflow, OutletBC, Resistance

DEFAULT_KINDS = ("RCR", "RESISTANCE")


@dataclass(frozen=True)
class OutletDefaults:
    """What ``default_outlets=`` assumes (all documented in docs/boundary-conditions.md).

    Attributes:
        kind: "RCR" or "RESISTANCE".
        mean_pressure_mmHg: target mean inlet pressure; the outlets' total resistance is this
            over the mean inflow.
        cardiac_output_l_min: mean inflow [L/min] of the default inflow waveform (used only
            when no inflow is given).
        murray_exponent: flow splits in proportion to r^m (Murray's law: m = 3).
        rp_fraction: Rp / (Rp + Rd) of each RCR.
        time_constant_s: Rd C of each RCR.
        period_s: period of the default inflow waveform.
    """

    kind: str = "RCR"
    mean_pressure_mmHg: float = 90.0
    cardiac_output_l_min: float = 5.0
    murray_exponent: float = 3.0
    rp_fraction: float = 0.09
    time_constant_s: float = 1.0
    period_s: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in DEFAULT_KINDS:
            raise InputError(f"default_outlets={self.kind!r}: unknown; use RCR or RESISTANCE",
                             option="default_outlets")
        for name, low, high in (("mean_pressure_mmHg", 0.0, None), ("cardiac_output_l_min", 0.0, None),
                                ("murray_exponent", None, None), ("rp_fraction", 0.0, 1.0),
                                ("time_constant_s", 0.0, None), ("period_s", 0.0, None)):
            value = getattr(self, name)
            if not np.isfinite(value) or (low is not None and value <= low) or (high is not None and value >= high):
                bounds = f"between {low:g} and {high:g}" if high is not None else "positive" if low is not None else "finite"
                raise InputError(f"default outlets: {name}={value}: must be {bounds}", option=name)


def default_inflow(defaults: OutletDefaults, n: int = 101) -> Inflow:
    """A pulsatile inflow with the default mean: a half sine over the first 35 % of the period
    (systole), zero in diastole, scaled to ``cardiac_output_l_min``."""
    t = np.linspace(0.0, defaults.period_s, n)
    ts = 0.35 * defaults.period_s
    shape = np.where(t < ts, np.sin(np.pi * np.minimum(t, ts) / ts), 0.0)
    mean = defaults.cardiac_output_l_min * physics.ML_PER_S_PER_L_PER_MIN
    q = shape * mean / (np.trapezoid(shape, t) / defaults.period_s)
    return Inflow(t, q, f"default (half-sine systole, {defaults.cardiac_output_l_min:g} L/min, "
                        f"period {defaults.period_s:g} s)")


def default_outlets(cap_areas_cm2: dict[str, float], mean_flow_ml_s: float,
                    defaults: OutletDefaults, only: list[str] | None = None,
                    ) -> tuple[dict[str, OutletBC], str]:
    """Outlet conditions sized for a target mean pressure: the flow splits over all outlets
    by Murray's law (share proportional to r^m, r from the cap area), so outlet i gets the
    total resistance P_mean / (Q_mean share_i); RCRs with a fixed proximal fraction and time
    constant. ``only`` limits the result to those caps (the others keep the user's
    conditions). Returns the conditions and a sentence stating them.
    """
    if mean_flow_ml_s <= 0:
        raise InputError(f"inflow: mean flow {mean_flow_ml_s:g} mL/s is not positive, so default "
                         "outlets cannot be sized; give outlet conditions or a positive inflow")
    caps = sorted(cap_areas_cm2)
    r = np.sqrt(np.array([cap_areas_cm2[c] for c in caps]) / np.pi)
    share = r**defaults.murray_exponent / np.sum(r**defaults.murray_exponent)
    p_mean = defaults.mean_pressure_mmHg * physics.MMHG
    out: dict[str, OutletBC] = {}
    for cap, s in zip(caps, share):
        if only is not None and cap not in only:
            continue
        total = p_mean / (mean_flow_ml_s * s)
        if defaults.kind == "RESISTANCE":
            out[cap] = Resistance(total)
        else:
            rd = (1.0 - defaults.rp_fraction) * total
            out[cap] = RCR(defaults.rp_fraction * total, defaults.time_constant_s / rd, rd)
    text = (f"default outlets for {', '.join(out)}: {defaults.kind} sized for mean pressure "
            f"{defaults.mean_pressure_mmHg:g} mmHg at mean inflow {mean_flow_ml_s:.4g} mL/s, "
            f"flow split by Murray's law (r^{defaults.murray_exponent:g}: "
            + ", ".join(f"{c} {100 * s:.1f} %" for c, s in zip(caps, share)) + ")"
            + (f", Rp = {defaults.rp_fraction:g} of each outlet's resistance, Rd C = "
               f"{defaults.time_constant_s:g} s" if defaults.kind == "RCR" else ""))
    return out, text


def complete_conditions(bcs: BoundaryConditions, inlet: str, outlet_areas_cm2: dict[str, float],
                        defaults: OutletDefaults | None) -> BoundaryConditions:
    """Check ``bcs`` against the model's caps and, with ``defaults``, fill in what is missing.

    Without ``defaults`` a missing inflow or outlet condition is an ``InputError`` naming the
    cap. With them, a missing inflow becomes ``default_inflow`` and the outlets without a
    condition get ``default_outlets`` sized for the inflow's mean; each choice is added to
    ``bcs.notes``.
    """
    missing = bcs.check_caps(inlet, sorted(outlet_areas_cm2), allow_missing=defaults is not None)
    if bcs.inflow is None:
        if defaults is None:
            raise InputError(f"cap {inlet} (inlet): no inflow; give inflow= (a file), an 'inflow' in "
                             "bc=, or use default_outlets=", option="inflow")
        bcs.inflow = default_inflow(defaults)
        bcs.notes.append(f"inflow: none given; using the {bcs.inflow.source}")
    if missing:
        conditions, text = default_outlets(outlet_areas_cm2, bcs.inflow.mean_ml_s, defaults,
                                           only=missing)
        bcs.add_outlets(conditions, "default")
        bcs.notes.append(text)
    return bcs
