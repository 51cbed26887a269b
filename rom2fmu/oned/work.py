"""What a 1D run will cost, estimated before it starts, and the bound past which it needs ``force``.

The cost of the solver is about proportional to elements x time steps: measured 0.42 us per
element-step on svOneDSolver's bifurcation_R and 0.57 us on 14_AortoFem_Pulse_RCR (one core,
stenosis-free); Newton iterations and factorisations vary with the case, so the estimate takes
1 us. The saved states take 16 bytes per node and saved step (area and flow).
"""
from __future__ import annotations

from dataclasses import dataclass

from rom2fmu.errors import InputError
from rom2fmu.oned.model import OneDModel

#: seconds per element and time step the estimate takes (a measured 0.4-0.6 us, rounded up)
SECONDS_PER_ELEMENT_STEP = 1e-6
#: estimated run time [s] past which a run needs ``force``: an hour
TIME_LIMIT_S = 3600.0
#: memory for the saved states [bytes] past which a run needs ``force``
MEMORY_LIMIT_BYTES = 4e9


@dataclass(frozen=True)
class OneDWork:
    """The size of a run: ``elements`` over all segments, ``steps`` time steps, ``saved`` states
    kept of ``nodes`` nodes each."""

    elements: int
    steps: int
    saved: int
    nodes: int

    @property
    def seconds(self) -> float:
        """Estimated solver time [s]."""
        return float(self.elements) * float(self.steps) * SECONDS_PER_ELEMENT_STEP

    @property
    def memory_bytes(self) -> float:
        """Memory of the saved area and flow states [bytes]."""
        return 16.0 * float(self.saved) * float(self.nodes)


def estimate(model: OneDModel) -> OneDWork:
    """The work of ``model``'s run (its ``SOLVEROPTIONS`` must be set)."""
    opts = model.options
    elements = sum(int(s.n_elements) for s in model.segments)
    nodes = elements + len(model.segments)
    return OneDWork(elements, int(opts.n_steps), int(opts.n_steps) // int(opts.save_every) + 1, nodes)


def check_work(model: OneDModel) -> OneDWork:
    """Refuse a run estimated at over ``TIME_LIMIT_S`` or ``MEMORY_LIMIT_BYTES``, with the
    estimate and the fixes; return the estimate."""
    work = estimate(model)
    if work.seconds > TIME_LIMIT_S or work.memory_bytes > MEMORY_LIMIT_BYTES:
        raise InputError(
            f"{model.source}: SOLVEROPTIONS: {work.steps:.3g} time steps of {work.elements:.3g} elements would take "
            f"about {work.seconds / 3600:.2g} h and {work.memory_bytes / 1e9:.2g} GB for {work.saved:.3g} saved "
            f"states (limits {TIME_LIMIT_S / 3600:g} h, {MEMORY_LIMIT_BYTES / 1e9:g} GB); lower the step count or "
            "raise the save interval in SOLVEROPTIONS, or use fewer elements (when building: cycles=, "
            "elements_per_cm=), or give force=True to run it anyway", option="force")
    return work
