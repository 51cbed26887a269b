"""``ensemble(network, samples)``: every row of a sample table simulated, in chunks of copies.

Rows that cannot run (a NaN, a negative resistance) are marked without running; the others are
solved ``chunk_size`` at a time by ``batch.run_chunk``, here or as tasks of an executor (a Dask
client: each chunk one task, whose result does not depend on where it ran) (memory stays bounded: a chunk keeps its
copies' cap pressures and flows over the last cycle only). Every row runs the same fixed number of cycles
(``batch.fixed_cycles``): svZeroDSolver's cycle-to-cycle stopping would give each row its own.
"""
from __future__ import annotations

import contextlib
import os
import time
from dataclasses import dataclass, field
from typing import Any, Union

import numpy as np
import pandas as pd

from ..errors import InputError
from ..network.model import Network
from ..progress import Progress
from .cluster import executor_for
from .batch import check_replicable, fixed_cycles, run_chunk
from .dataset import Dataset
from .design import Design, make_design
from .samples import SampleInput, Samples, resolve_samples
from .summaries import caps, summary_columns

NetworkInput = Union[Network, dict, str, "os.PathLike[str]"]
#: rows solved together by default; at most as many as ``MEMORY_BYTES`` of kept states allow
CHUNK_SIZE = 128
MEMORY_BYTES = 512 * 2**20


@dataclass
class EnsembleResult:
    """What an ensemble gives: per row its parameters (``samples``), its cap summaries
    (``summaries``: (rows, len(columns)), NaN where the row failed) and why a row failed
    (``errors``: None where it ran); ``waveforms``: (rows, time points, caps) pressure and flow
    over the last cycle at ``times`` [s], when asked for."""

    network: Network
    samples: Samples
    columns: list[str]
    summaries: np.ndarray
    errors: list[str | None]
    settings: dict[str, Any] = field(default_factory=dict)
    design: Design | None = None
    waveforms: np.ndarray | None = None
    cap_names: list[str] = field(default_factory=list)

    def frame(self, ids: list[int] | None = None) -> pd.DataFrame:
        """One row per sample (of rows ``ids``, default all): ``row``, the sample's columns, the
        design's factors, the summaries and ``error`` ("" when it ran)."""
        rows = np.arange(len(self.errors), dtype=np.int64) if ids is None else np.asarray(ids, dtype=np.int64)
        parts = [pd.DataFrame({"row": rows}), pd.DataFrame(self.samples.values[rows], columns=self.samples.columns)]
        if self.design is not None:
            parts.append(self.design.factors.iloc[rows].reset_index(drop=True).add_prefix("factor:"))
        parts.append(pd.DataFrame(self.summaries[rows], columns=self.columns))
        parts.append(pd.DataFrame({"error": [self.errors[i] or "" for i in rows]}))
        return pd.concat(parts, axis=1)

    @property
    def failed(self) -> list[int]:
        return [i for i, e in enumerate(self.errors) if e is not None]

    def write(self, path: str | os.PathLike[str], waveforms: bool | None = None):
        """Write the Parquet table and its JSON beside it (``output.write_ensemble``)."""
        from .output import write_ensemble  # noqa: PLC0415

        return write_ensemble(self, path, waveforms=self.waveforms is not None if waveforms is None else waveforms)


def network_of(network: NetworkInput) -> Network:
    """The ``Network`` of a network, a svZeroDSolver dict or a JSON path."""
    from ..pipeline import as_network  # noqa: PLC0415 - the pipeline imports geometry lazily

    return as_network(network)


def chunk_rows(network: Network, chunk_size: int) -> int:
    """Rows per chunk: ``chunk_size``, fewer when the cap states of that many copies over the
    last cycle (what a chunk keeps) would exceed ``MEMORY_BYTES``."""
    if chunk_size < 1:
        raise InputError(f"chunk_size={chunk_size}: give at least 1 row per chunk", option="chunk_size")
    pts = network.simulation_parameters.number_of_time_pts_per_cardiac_cycle or 1
    per_row = 8 * pts * 2 * max(len(caps(network)), 1)
    return int(max(1, min(chunk_size, MEMORY_BYTES // per_row)))


def _chunk_results(net: Network, table: Samples, chunks: list[list[int]], waveforms: bool, executor: Any):
    """(row ids, ``ChunkResult``) of each chunk as it finishes: run here one after the other, or
    all submitted to ``executor`` at once (each chunk one task) and collected as they complete."""
    if executor is None:
        for ids in chunks:
            yield ids, run_chunk(net, [table.row(i) for i in ids], waveforms)
        return
    # Dask's submit hashes a pure task's arguments to name it, and took 0.14 s of this
    # process a chunk to hash the network (a 31-vessel tree; 2,048 rows on 2 workers: 2.2 s of
    # the main process's 3.5 s wall). Chunks are never shared between runs: no names needed.
    options = {"pure": False} if _is_dask(executor) else {}
    futures = {executor.submit(run_chunk, net, [table.row(i) for i in ids], waveforms, **options): ids
               for ids in chunks}
    for future in _as_completed(list(futures)):
        yield futures[future], future.result()


def _is_dask(thing: Any) -> bool:
    """Whether ``thing`` (an executor or a future) is Dask's."""
    return type(thing).__module__.startswith("distributed")


def _as_completed(futures: list[Any]):
    """The futures in the order they complete: Dask's ``as_completed`` for a Dask client's,
    ``concurrent.futures``' for the standard library's."""
    if futures and _is_dask(futures[0]):
        from distributed import as_completed  # noqa: PLC0415 - only with a Dask executor
    else:
        from concurrent.futures import as_completed  # noqa: PLC0415
    return as_completed(futures)


def ensemble(network: NetworkInput, samples: SampleInput | Design | None = None, *, vary: list[str] | None = None,
             n: int | None = None, design: str = "random", seed: int | None = None, cycles: int | None = None,
             chunk_size: int = CHUNK_SIZE, waveforms: bool = False, executor: Any = None,
             scheduler: str | None = None, scheduler_file: str | os.PathLike[str] | None = None,
             workers: int | None = None, dataset: str | os.PathLike[str] | None = None, resume: bool = False,
             progress: Progress | None = None) -> EnsembleResult:
    """Simulate ``network`` once per row of ``samples``, rows solved together in chunks.

    ``samples``: a DataFrame, a CSV path (columns: parameter paths, ``rom2fmu.ensemble.paths``;
    values in the network's units) or a ``Design``; or instead ``vary`` specs
    (``'RCR_*.Rd=lognormal(0,0.2)'``, factors of the network's values) drawn ``n`` times by
    ``design`` (random, lhs, sobol) with ``seed`` (``rom2fmu.ensemble.design``). ``cycles``:
    cardiac cycles every row runs (default the network's ``number_of_cardiac_cycles``).
    ``waveforms``: also keep the last cycle's cap pressures and flows. ``executor``: where the
    chunks run, anything with ``submit(fn, *args)`` returning a future with ``result()`` (a
    ``dask.distributed.Client`` for a Dask cluster, ``cluster.dask_client``; a
    ``concurrent.futures.ProcessPoolExecutor``); default this process, one chunk after the other.
    Or, instead of ``executor``, ``scheduler`` (``"local"``: a local Dask cluster of ``workers``
    processes, default the cores; ``"none"``; ``tcp://HOST:8786``) or ``scheduler_file``, opened
    for this run and closed after it (``cluster.executor_for``).
    ``dataset``: a folder the rows stream to, one Parquet part per chunk as it finishes
    (``rom2fmu.ensemble.dataset``); with ``resume`` a rerun keeps the folder's finished parts and
    runs only the other rows. A row that fails is marked in ``errors`` with its reason; the
    others go on. Bad input (a column or spec naming nothing, both or neither of samples and
    vary, a folder of another run) raises ``InputError`` before anything runs.
    """
    net = network_of(network)
    check_replicable(net)
    net = fixed_cycles(net, cycles)
    if (samples is None) == (not vary):
        raise InputError("give either samples= (a table) or vary= specs with n=, not both or neither", option="samples")
    if executor is not None and (scheduler is not None or scheduler_file is not None):
        raise InputError("give executor= or scheduler=/scheduler_file=, not both", option="scheduler")
    if resume and dataset is None:
        raise InputError("resume=True continues a streamed run: give its folder as dataset=", option="resume")
    if vary:
        if n is None:
            raise InputError("vary= needs n=, the number of samples to draw", option="n")
        if seed is None and resume:
            seed = Dataset.recorded_seed(dataset)
        samples = make_design(net, list(vary), n, design, seed)
    drawn = samples if isinstance(samples, Design) else None
    table = resolve_samples(net, drawn.samples if drawn is not None else samples)
    per_chunk = chunk_rows(net, chunk_size)
    cap_list = caps(net)
    columns = summary_columns(cap_list)
    n = len(table)
    pts = net.simulation_parameters.number_of_time_pts_per_cardiac_cycle
    result = EnsembleResult(net, table, columns, np.full((n, len(columns)), np.nan),
                            [table.problem(i) for i in range(n)], {}, drawn,
                            np.full((n, pts, 2 * len(cap_list)), np.nan) if waveforms else None,
                            [c.name for c in cap_list])
    stream, finished = (None, set()) if dataset is None else Dataset.open(dataset, result, resume)
    todo = [i for i in range(n) if result.errors[i] is None and i not in finished]
    progress = progress or Progress.silent()
    chunks = [todo[b:b + per_chunk] for b in range(0, len(todo), per_chunk)]
    done = 0
    opened = contextlib.nullcontext(executor) if executor is not None or (scheduler is None and scheduler_file is None) \
        else executor_for(scheduler, scheduler_file, workers, len(chunks))
    with opened as where:
        progress.stage(f"ensemble: {len(todo)} rows in chunks of {per_chunk}")
        start = time.perf_counter()  # the rate leaves out a cluster's start
        if stream is not None:
            stream.start(result, [i for i in range(n) if result.errors[i] is not None and i not in finished])
        for ids, chunk in _chunk_results(net, table, chunks, waveforms, where):
            result.summaries[ids] = chunk.summaries
            for i, why in zip(ids, chunk.errors):
                result.errors[i] = why
            if waveforms:
                result.waveforms[ids] = chunk.waveforms
            if stream is not None:
                stream.write_part(result, ids)
            done += len(ids)
            progress.rate(done, len(todo), "rows")
        elapsed = time.perf_counter() - start  # nor its closing
        progress.done()
    result.settings.update({"cycles": net.simulation_parameters.number_of_cardiac_cycles, "rows_per_chunk": per_chunk,
                            "time_pts_per_cycle": pts, "rows_run": len(todo), "rows_resumed": len(finished),
                            "seconds": elapsed, "rows_per_second": len(todo) / elapsed if elapsed > 0 else None})
    if stream is not None:
        stream.write_record(result, complete=True)
    return result
