"""An ensemble's files: the Parquet table (one row per sample) and a JSON beside it.

``OUT.parquet`` holds per row ``row``, the sample's parameter columns, the design's factors
(``factor:<spec path>``) when there is a design, the cap summaries (``P_<cap>_mean``...) and
``error`` ("" when the row ran). ``OUT.json`` records the network's hash (SHA-256 of its
svZeroDSolver JSON with sorted keys), the sample design, the run's settings, the units and the
versions. With waveforms, ``OUT.waveforms.npz`` holds ``time`` [s] and per cap ``P_<cap>`` /
``Q_<cap>`` arrays (rows, time points) over the last cycle, and ``rows``. Every file is written
atomically. A streamed run writes the same table as a folder of part files (``dataset``).
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import platform
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..atomic import atomic_path, write_text_atomic
from ..network.model import Network
from ..network.svzerod_json import network_to_dict

if TYPE_CHECKING:
    from .run import EnsembleResult

_VERSIONED = ("rom2fmu", "numpy", "scipy", "pandas", "pyarrow")


def network_hash(network: Network) -> str:
    """SHA-256 of the network's svZeroDSolver JSON (sorted keys): the same network, the same hash."""
    text = json.dumps(network_to_dict(network), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in _VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "unknown"
    return out


def describe(result: EnsembleResult) -> dict[str, Any]:
    """The JSON record of a result (everything but the table)."""
    failed = result.failed
    return {
        "network_sha256": network_hash(result.network),
        "rows": len(result.errors),
        "failed_rows": failed,
        "samples": {"columns": result.samples.columns, "parameters": {c: [r.path for r in refs] for c, refs in
                                                                      zip(result.samples.columns, result.samples.refs)}},
        "design": None if result.design is None else result.design.describe(),
        "settings": result.settings,
        "summaries": {"columns": result.columns, "over": "the time points of the last cardiac cycle, both ends included",
                      "units": {"P": "the network's pressure unit (dyn/cm^2 in CGS)", "Q": "its flow unit (mL/s in CGS)"}},
        "versions": versions(),
    }


def sidecar(path: Path, suffix: str) -> Path:
    """``OUT.parquet`` -> ``OUT<suffix>``."""
    return path.with_name(path.name[: -len(path.suffix)] + suffix if path.suffix else path.name + suffix)


def write_ensemble(result: EnsembleResult, path: str | os.PathLike[str], waveforms: bool = False) -> list[Path]:
    """Write ``path`` (.parquet), its ``.json`` and, with ``waveforms``, its ``.waveforms.npz``;
    returns the paths written."""
    import pyarrow as pa  # noqa: PLC0415 - a dependency, loaded when writing
    import pyarrow.parquet as pq  # noqa: PLC0415

    target = Path(path)
    table = pa.Table.from_pandas(result.frame(), preserve_index=False)
    record = sidecar(target, ".json")
    written = []
    if waveforms and result.waveforms is not None:
        written.append(write_waveforms(result, sidecar(target, ".waveforms.npz"), list(range(len(result.errors)))))
    with atomic_path(target) as tmp:
        pq.write_table(table, tmp)
    written.append(target)
    write_text_atomic(record, json.dumps(describe(result), indent=2) + "\n")
    written.append(record)
    return written


def write_waveforms(result: EnsembleResult, path: Path, ids: list[int]) -> Path:
    """The waveforms of rows ``ids`` as ``path`` (.npz): ``time`` [s], ``rows`` and per cap
    ``P_<cap>`` / ``Q_<cap>`` (len(ids), time points)."""
    pts = result.waveforms.shape[1]
    from ..solver.simulator import cardiac_period  # noqa: PLC0415

    arrays = {"time": np.linspace(0.0, cardiac_period(result.network), pts), "rows": np.asarray(ids, dtype=np.int64)}
    n_caps = len(result.cap_names)
    for k, cap in enumerate(result.cap_names):
        arrays[f"P_{cap}"] = result.waveforms[ids, :, k]
        arrays[f"Q_{cap}"] = result.waveforms[ids, :, n_caps + k]
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    with atomic_path(path) as tmp:
        tmp.write_bytes(buffer.getvalue())
    return path
