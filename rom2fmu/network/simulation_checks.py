"""Checks over a whole network's timing: the ranges of ``simulation_parameters`` (what the
solver needs for a meaningful run; svZeroDSolver checks none of them) and the one cardiac
period every time-dependent input must share."""
from __future__ import annotations

from .model import Chamber, SimulationParameters

WHERE = "simulation_parameters"


def check_simulation_parameters(sim: SimulationParameters) -> tuple[str, str] | None:
    """``(where, what is wrong and the fix)`` for the first value out of range, else ``None``."""
    for key in ("number_of_cardiac_cycles", "maximum_nonlinear_iterations", "output_interval"):
        value = getattr(sim, key)
        if value is not None and value < 1:
            return f"{WHERE}.{key}", f"must be at least 1, got {value}"
    for key, what in (("absolute_tolerance", "a Newton tolerance"), ("external_step_size", "a time step"),
                      ("cardiac_period", "a period (or leave it out to take the inflow's)")):
        value = getattr(sim, key)
        if value is not None and value <= 0:
            return f"{WHERE}.{key}", f"{value!r} must be positive: it is {what}"
    if not 0.0 <= sim.rho_infty <= 1.0:
        return f"{WHERE}.rho_infty", (f"{sim.rho_infty!r} is outside [0, 1]: generalized-alpha's spectral "
                                      "radius is between 0 (most damping) and 1 (none); svZeroDSolver uses 0.5")
    if not 0.0 < sim.sim_cycle_to_cycle_percent_error < 100.0:
        return f"{WHERE}.sim_cycle_to_cycle_percent_error", (
            f"{sim.sim_cycle_to_cycle_percent_error!r} must be above 0 and below 100 (a percent change of the "
            "cycle means between cycles); svZeroDSolver uses 1")
    if sim.coupled_simulation:
        if sim.number_of_time_pts is None:
            return WHERE, "coupled_simulation needs 'number_of_time_pts'"
        if sim.number_of_time_pts < 2:
            return f"{WHERE}.number_of_time_pts", (f"must be at least 2 (both ends of an external step), "
                                                   f"got {sim.number_of_time_pts}")
        return None
    for key in ("number_of_cardiac_cycles", "number_of_time_pts_per_cardiac_cycle"):
        if getattr(sim, key) is None:
            return WHERE, f"missing required key '{key}'"
    if sim.number_of_time_pts_per_cardiac_cycle < 2:
        return (f"{WHERE}.number_of_time_pts_per_cardiac_cycle",
                f"must be at least 2 (both ends of the cycle), got {sim.number_of_time_pts_per_cardiac_cycle}")
    if sim.use_cycle_to_cycle_error and sim.number_of_cardiac_cycles < 2:
        return f"{WHERE}.number_of_cardiac_cycles", "use_cycle_to_cycle_error needs at least 2 cycles"
    return None


def check_periods(periods: list[tuple[str, float]], chambers: list[Chamber]) -> tuple[str, str] | None:
    """``(where, what)`` if the periods (``(where, seconds)`` of each periodic input) differ, or if
    a half-cosine contraction outlasts the period: the activation is evaluated at the time
    within the cycle, so a longer one would be cut off, its elastance dropping to diastole in
    one step."""
    if not periods:
        return None
    first_where, first = periods[0]
    for where, period in periods[1:]:
        if period != first:
            return ("inconsistent cardiac cycle period",
                    f"{first_where} gives {first:g} s but {where} gives {period:g} s; make all "
                    "time-dependent inputs share one period")
    for c in chambers:
        act = c.activation or {}
        if act.get("type") == "half_cosine" and act["t_active"] + act["t_twitch"] > first:
            return (f"chamber '{c.name}'.activation_function",
                    f"contraction t_active + t_twitch = {act['t_active'] + act['t_twitch']:g} s is longer "
                    f"than the cardiac period {first:g} s ({first_where}); shorten t_twitch or lengthen the period")
    return None
