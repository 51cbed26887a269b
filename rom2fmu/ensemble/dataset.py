"""A streamed ensemble: a folder of Parquet part files, one per finished chunk, that a rerun resumes.

    DIR/_ensemble.json                   the record (``output.describe``), with ``identity`` and ``complete``
    DIR/part-<first row:09d>.parquet     the rows of one chunk, columns as in the one-file table
    DIR/_waveforms/part-<first row>.npz  their waveforms (with waveforms), written before the part

``pandas.read_parquet(DIR)`` (or ``pyarrow.dataset``) reads the whole table: names starting with
``_`` or ``.`` (the record, the waveforms, the hidden temporaries of ``rom2fmu.atomic``) are not
data. A part is written atomically as its chunk comes back, so a run stopped anywhere (a killed
client, a lost cluster) leaves only whole parts, and a rerun with ``resume`` reads them back and
runs only the rows no part holds. Resuming checks the ``identity`` (the network's hash, the
sample table's hash, cycles, time points, waveforms) and refuses a folder made by another run.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..atomic import write_text_atomic
from ..errors import InputError
from .output import describe, network_hash, write_waveforms

if TYPE_CHECKING:
    from .run import EnsembleResult

log = logging.getLogger("rom2fmu")

RECORD = "_ensemble.json"


def _read_record(folder: Path) -> dict[str, Any] | None:
    """The ``RECORD`` of the run in ``folder`` (None: missing, unreadable, or not a JSON object)."""
    try:
        record = json.loads((folder / RECORD).read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None
WAVEFORMS = "_waveforms"


def part_name(first_row: int) -> str:
    """The part file of the chunk whose first row is ``first_row`` (names sort in row order)."""
    return f"part-{first_row:09d}"


def identity(result: EnsembleResult) -> dict[str, Any]:
    """What makes two runs the same run: the network, the sample table and the run's settings."""
    values = np.ascontiguousarray(result.samples.values, dtype=np.float64)
    digest = hashlib.sha256(json.dumps(result.samples.columns).encode() + values.tobytes()).hexdigest()
    sp = result.network.simulation_parameters
    return {"network_sha256": network_hash(result.network), "samples_sha256": digest, "rows": len(values),
            "cycles": sp.number_of_cardiac_cycles, "time_pts_per_cycle": sp.number_of_time_pts_per_cardiac_cycle,
            "waveforms": result.waveforms is not None}


class Dataset:
    """The part files of one run in ``folder``; ``open`` starts or resumes it."""

    def __init__(self, folder: Path, ident: dict[str, Any]) -> None:
        self.folder = folder
        self.identity = ident

    @classmethod
    def open(cls, folder: str | os.PathLike[str], result: EnsembleResult, resume: bool) -> tuple[Dataset, set[int]]:
        """The dataset of ``result``'s run in ``folder`` and the rows its parts already hold
        (filled into ``result``); nothing is written until ``start``. ``InputError`` for a folder
        holding something else, or an ensemble's folder without ``resume``."""
        folder = Path(folder)
        ident = identity(result)
        if folder.exists() and not folder.is_dir():
            raise InputError(f"{folder}: a file; a streamed ensemble writes a folder of part files (give a folder "
                             "name, or a name ending in .parquet for one file)", option="output")
        existing = [p for p in folder.iterdir() if not p.name.startswith(".")] if folder.is_dir() else []
        dataset = cls(folder, ident)
        if not existing:
            return dataset, set()
        record_path = folder / RECORD
        if not record_path.is_file():
            raise InputError(f"{folder}: the folder holds files but no {RECORD}, so it is not an ensemble's; "
                             "choose an empty or new folder", option="output")
        if not resume:
            raise InputError(f"{folder}: holds an ensemble already; resume=True to continue it (its finished "
                             "chunks are kept), or choose another folder", option="resume")
        record = _read_record(folder)
        theirs = record.get("identity") if record else None
        if theirs != ident:
            differ = sorted(k for k in ident if not isinstance(theirs, dict) or theirs.get(k) != ident[k])
            raise InputError(f"{folder}: made by another run (its {', '.join(differ)} differ); resume only the "
                             "same network, samples and settings, or choose another folder", option="resume")
        done = dataset.read_parts(result)
        log.info("ensemble: resuming %s: %d of %d rows already done", folder, len(done), len(result.errors))
        return dataset, done

    def start(self, result: EnsembleResult, refused: list[int]) -> None:
        """Make the folder, write its record and the part of the rows refused before running."""
        self.folder.mkdir(parents=True, exist_ok=True)
        self.write_record(result, complete=False)
        if refused:
            self.write_part(result, refused)

    def parts(self) -> list[Path]:
        return sorted(self.folder.glob("part-*.parquet"))

    def read_parts(self, result: EnsembleResult) -> set[int]:
        """Fill ``result`` with the rows of the finished parts; the rows they hold."""
        import pyarrow.parquet as pq  # noqa: PLC0415 - a dependency, loaded when reading

        done: set[int] = set()
        for part in self.parts():
            table = pq.read_table(part, columns=["row", *result.columns, "error"]).to_pandas()
            ids = table["row"].to_numpy(dtype=np.int64)
            result.summaries[ids] = table[result.columns].to_numpy(dtype=float)
            for i, why in zip(ids, table["error"]):
                result.errors[i] = why or None
            if result.waveforms is not None:
                self._read_waveforms(result, part)
            done.update(int(i) for i in ids)
        return done

    def _read_waveforms(self, result: EnsembleResult, part: Path) -> None:
        with np.load(self.folder / WAVEFORMS / f"{part.stem}.npz") as npz:
            ids = npz["rows"]
            for k, cap in enumerate(result.cap_names):
                result.waveforms[ids, :, k] = npz[f"P_{cap}"]
                result.waveforms[ids, :, len(result.cap_names) + k] = npz[f"Q_{cap}"]

    def write_part(self, result: EnsembleResult, ids: list[int]) -> Path:
        """Write rows ``ids`` of ``result`` (one chunk) as a part file (its waveforms first)."""
        import pyarrow as pa  # noqa: PLC0415
        import pyarrow.parquet as pq  # noqa: PLC0415

        from ..atomic import atomic_path  # noqa: PLC0415

        name = part_name(min(ids))
        if result.waveforms is not None:
            write_waveforms(result, self.folder / WAVEFORMS / f"{name}.npz", sorted(ids))
        target = self.folder / f"{name}.parquet"
        with atomic_path(target) as tmp:
            pq.write_table(pa.Table.from_pandas(result.frame(sorted(ids)), preserve_index=False), tmp)
        return target

    @staticmethod
    def recorded_seed(folder: str | os.PathLike[str]) -> int | None:
        """The design seed the run in ``folder`` recorded (None: no record, or no drawn design),
        so that a resumed run without ``seed`` draws that run's rows again."""
        design = (_read_record(Path(folder)) or {}).get("design")
        seed = design.get("seed") if isinstance(design, dict) else None
        return seed if isinstance(seed, int) and not isinstance(seed, bool) else None

    def write_record(self, result: EnsembleResult, complete: bool) -> Path:
        """The folder's ``_ensemble.json``: the result's record, its identity, whether every row is done."""
        record = {**describe(result), "identity": self.identity, "complete": complete,
                  "layout": "part-*.parquet: the rows of one chunk each; pandas.read_parquet(folder) reads them all"}
        path = self.folder / RECORD
        write_text_atomic(path, json.dumps(record, indent=2) + "\n")
        return path
