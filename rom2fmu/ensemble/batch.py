"""The batched run: many parameter sets of one network solved together.

``run_chunk`` gives a chunk to the compiled rows path (``compiled_rows.py``: each row its own
compiled Newton step, side by side in one kernel call per time step) when that path can run
it, else to the copies path below, which runs on the existing numpy solver:

A chunk of rows becomes ONE network holding a disjoint, renamed copy of the network per row
(``<block>@<k>``), each with its row's parameters. The solver's assembler groups same-kind
blocks into numpy operations over all their instances, so the copies advance in lock-step
through the same generalized-alpha steps with one set of vectorised evaluations per Newton
iteration and one sparse LU of a block-diagonal Jacobian; the copies share no unknown, so each
row's solution is that of its own network.

What the whole-system Newton changes: it stops when max |r| < absolute_tolerance over all copies,
so every row ends at least as converged as alone, but a row may take extra iterations (and
see a Jacobian refactorised for another row's sake); the difference is within the tolerance
(measured by the tests against single runs: the 1e-7 rule holds with a wide margin).

A chunk whose Newton fails (divergence, a singular Jacobian) is split in halves, recursively,
until each failing row runs alone and is marked with its reason while the others go on.
"""
from __future__ import annotations

import dataclasses
import logging
import re

import numpy as np

from ..errors import InputError
from ..network.model import BoundaryCondition, Chamber, Junction, Network, Valve, Vessel
from ..solver.simulator import Simulator
from .compiled_rows import Unavailable, solve_rows
from .paths import SCALE_KEY, ParameterRef, apply
from .shared_series import share_series
from .summaries import caps, summarise

log = logging.getLogger("rom2fmu")

#: how the copy k of a block is named
COPY_SEPARATOR = "@"
#: what makes a chunk fail (Newton's divergence is an InputError; splu raises RuntimeError when singular)
_FAILURES = (InputError, RuntimeError, ArithmeticError, np.linalg.LinAlgError)


def check_replicable(network: Network, source: str = "network") -> None:
    """``InputError`` for networks whose blocks cannot be copied side by side."""
    if network.closed_loop_heart is not None:
        raise InputError(f"{source}: a closed-loop heart (ClosedLoopHeartAndPulmonary) exists once per network; "
                         "an ensemble needs an open-loop network (run rom2fmu.simulate per parameter set)")
    if network.coupling_blocks or network.simulation_parameters.coupled_simulation:
        raise InputError(f"{source}: a network coupled to an external solver has no cycles to run; "
                         "an ensemble needs number_of_cardiac_cycles")


def fixed_cycles(network: Network, cycles: int | None) -> Network:
    """The network's simulation set for an ensemble: a fixed number of cycles (``cycles``, or
    the network's ``number_of_cardiac_cycles``), no cycle-to-cycle stopping (its cycle count
    would differ per row), the last cycle's states only."""
    sp = network.simulation_parameters
    n = sp.number_of_cardiac_cycles if cycles is None else int(cycles)
    if n is None or n < 1:
        raise InputError(f"cycles={cycles}: an ensemble runs a fixed number of cardiac cycles, at least 1", option="cycles")
    if sp.use_cycle_to_cycle_error and cycles is None:
        log.info("ensemble: use_cycle_to_cycle_error is ignored; every row runs %d cycles (cycles= changes it)", n)
    fixed = dataclasses.replace(sp, number_of_cardiac_cycles=n, use_cycle_to_cycle_error=False, output_all_cycles=False,
                                output_interval=1, output_mean_only=False)
    return dataclasses.replace(network, simulation_parameters=fixed)


def _copy_name(name: str, k: int) -> str:
    """The name of block ``name`` in copy ``k``."""
    return f"{name}{COPY_SEPARATOR}{k}"


def _changes(row: dict[ParameterRef, float]) -> dict[str, dict[tuple[str, int | None], float]]:
    out: dict[str, dict[tuple[str, int | None], float]] = {}
    for ref, value in row.items():
        out.setdefault(ref.block, {})[(ref.key, ref.index)] = value
    return out


def _variable(name: str, rename) -> str:
    """An initial-condition key (``pressure:A:B``, ``P_c:RCR_0``, ``pressure_all``) in copy ``rename``."""
    parts = name.split(":")
    return name if len(parts) == 1 else ":".join([parts[0]] + [rename(p) for p in parts[1:]])


def replicate(network: Network, rows: list[dict[ParameterRef, float]]) -> Network:
    """One network holding a renamed copy of ``network`` per row, each with its row's values."""
    vessels, bcs, junctions, chambers, valves = [], [], [], [], []
    ic, icd = {}, {}
    n_vessels = len(network.vessels)
    for k, row in enumerate(rows):
        def rename(name: str, k: int = k) -> str:
            return _copy_name(name, k)

        changes = _changes(row)

        def values(block, changes=changes):
            return apply(block.type, block.values, changes[block.name]) if block.name in changes else block.values

        vessels += [Vessel(k * n_vessels + v.id, rename(v.name), v.type, values(v),
                           None if v.inlet_bc is None else rename(v.inlet_bc),
                           None if v.outlet_bc is None else rename(v.outlet_bc), v.length) for v in network.vessels]
        bcs += [BoundaryCondition(rename(b.name), b.type, values(b)) for b in network.boundary_conditions]
        junctions += [Junction(rename(j.name), j.type, [rename(n) for n in j.inlets], [rename(n) for n in j.outlets],
                               values(j), j.by_vessel_ids) for j in network.junctions]
        chambers += [Chamber(rename(c.name), c.type, values(c), c.activation) for c in network.chambers]
        valves += [Valve(rename(v.name), v.type, values(v), rename(v.upstream), rename(v.downstream))
                   for v in network.valves]
        ic.update({_variable(n, rename): x for n, x in network.initial_condition.items()})
        icd.update({_variable(n, rename): x for n, x in network.initial_condition_d.items()})
    return Network(network.simulation_parameters, bcs, vessels, junctions, chambers, valves,
                   initial_condition=ic, initial_condition_d=icd)


def row_network(network: Network, row: dict[ParameterRef, float]) -> Network:
    """The network of one row alone, block names unchanged (to rerun or export one sample)."""
    changes = _changes(row)

    def values(block):
        return apply(block.type, block.values, changes[block.name]) if block.name in changes else block.values

    return dataclasses.replace(
        network,
        vessels=[dataclasses.replace(v, values=values(v)) for v in network.vessels],
        boundary_conditions=[dataclasses.replace(b, values=values(b)) for b in network.boundary_conditions],
        junctions=[dataclasses.replace(j, values=values(j)) for j in network.junctions],
        chambers=[dataclasses.replace(c, values=values(c)) for c in network.chambers],
        valves=[dataclasses.replace(v, values=values(v)) for v in network.valves])


@dataclasses.dataclass
class ChunkResult:
    """Summaries of a chunk's rows ((rows, columns), NaN where a row failed) and the reasons
    (None where a row succeeded); ``waveforms``: (rows, time points, 2 * caps) pressures then
    flows over the last cycle, when asked for."""

    summaries: np.ndarray
    errors: list[str | None]
    waveforms: np.ndarray | None = None


def last_cycle(sim: Simulator, columns: np.ndarray) -> np.ndarray:
    """Simulate the simulator's network (cycles fixed) and return the unknowns ``columns`` (any
    shape of indices) at the time points of the last cycle: (points, *columns.shape). Steps as
    ``solver.simulate.run`` does (its steady start, its clock), keeping only these unknowns."""
    sp = sim.network.simulation_parameters
    pts = sp.number_of_time_pts_per_cardiac_cycle
    num_steps = (pts - 1) * sp.number_of_cardiac_cycles + 1
    start_last = num_steps - pts
    kept = np.empty((pts,) + columns.shape)
    sim.initialize()
    if start_last == 0:
        kept[0] = sim.y[columns]
    for i in range(1, num_steps):
        sim.t = sim.dt * (i - 1)  # the reference passes its own clock to each step
        sim.step()
        if i >= start_last:
            kept[i - start_last] = sim.y[columns]
    return kept


def _solve(network: Network, rows: list[dict[ParameterRef, float]], waveforms: bool):
    """Run the copies together; summaries (and waveforms) of every row. Raises on failure."""
    combined = replicate(network, rows)
    sim = Simulator(combined)
    share_series(sim, network, [{r.block: v for r, v in row.items() if r.key == SCALE_KEY} for row in rows], COPY_SEPARATOR)
    cols = np.array([[[sim.index(c.pressure), sim.index(c.flow)] for c in caps(network, lambda n, k=k: _copy_name(n, k))]
                     for k in range(len(rows))], dtype=np.int64)  # rows, caps, (P, Q)
    with np.errstate(all="ignore"):
        kept = last_cycle(sim, cols)
    pressure, flow = kept[..., 0], kept[..., 1]  # (time points, rows, caps)
    if not np.isfinite(kept).all():
        raise ArithmeticError("non-finite pressure or flow")
    wave = np.concatenate([pressure, flow], axis=2).transpose(1, 0, 2) if waveforms else None
    return summarise(pressure, flow), wave


def run_chunk(network: Network, rows: list[dict[ParameterRef, float]], waveforms: bool = False) -> ChunkResult:
    """Solve ``rows`` of ``network`` (cycles fixed by ``fixed_cycles``): on the compiled path
    (``compiled_rows``) when it can run them, else together as copies, a failure splitting
    the chunk in halves until the failing rows are alone (see the module docstring)."""
    try:
        summaries, errors, wave = solve_rows(network, rows, waveforms)
        return ChunkResult(summaries, errors, wave)
    except Unavailable as why:
        log.debug("ensemble: a chunk of %d rows runs as copies: %s", len(rows), why)
    return _run_copies(network, rows, waveforms)


def _run_copies(network: Network, rows: list[dict[ParameterRef, float]], waveforms: bool) -> ChunkResult:
    """``run_chunk`` on the replicated path."""
    cap_list = caps(network)
    try:
        summaries, wave = _solve(network, rows, waveforms)
        return ChunkResult(summaries, [None] * len(rows), wave)
    except _FAILURES as err:
        if len(rows) == 1:
            n_cols = 2 * 3 * len(cap_list)
            pts = network.simulation_parameters.number_of_time_pts_per_cardiac_cycle
            wave = np.full((1, pts, 2 * len(cap_list)), np.nan) if waveforms else None
            return ChunkResult(np.full((1, n_cols), np.nan), [_reason(err)], wave)
    half = len(rows) // 2
    first, second = _run_copies(network, rows[:half], waveforms), _run_copies(network, rows[half:], waveforms)
    wave = None if not waveforms else np.concatenate([first.waveforms, second.waveforms])
    return ChunkResult(np.concatenate([first.summaries, second.summaries]), first.errors + second.errors, wave)


def _reason(err: BaseException) -> str:
    """A failing row's reason, with the copy suffix taken out of block names."""
    text = str(err) or type(err).__name__
    return re.sub(rf"{re.escape(COPY_SEPARATOR)}\d+\b", "", text)
