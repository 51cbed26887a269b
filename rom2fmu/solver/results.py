"""The result table of a 0D run and its files: svZeroDSolver's CSV, Parquet, NumPy .npz.

The CSV has the format of svZeroDSolver's ``svzerodsolver`` command: a header
``name,time,<value columns>``, one row per (vessel or variable, saved time), every number as
C's ``%.16e``, and an empty time field in mean-only rows. Two cases differ on purpose: a name
that would break the CSV (a comma, a double quote, a line break) is quoted as RFC 4180 says,
so every CSV reader gets it back whole (svZeroDSolver writes it raw, which no reader can split
correctly), and a NaN is ``nan`` whatever its sign bit (glibc's printf may write ``-nan``).

The numbers are formatted by :func:`float_text.format_e16`, whole columns at a time, and the
rows assembled as byte arrays, so no Python code runs per number or per row (what made the
old row-by-row writer take 8 of the 16 s of a 255-vessel run).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Callable, Iterator

import numpy as np

from ..errors import InputError
from .float_text import WIDTH, format_e16

#: output suffixes :meth:`ResultTable.write` knows, with what they hold
SUFFIXES = {".csv": "svZeroDSolver's CSV", ".parquet": "Apache Parquet (needs pyarrow)",
            ".npz": "NumPy archive, one array per column"}
_ROWS_PER_BLOCK = 32768
_CSV_SPECIAL = (",", '"', "\n", "\r")


@dataclass
class ResultTable:
    """Columns of equal length: ``name`` (str), ``time`` [s] (NaN in mean-only rows), values
    (flows mL/s, pressures barye, or the unknowns ``y``; ``d_*`` / ``ydot`` their rates per s)."""

    columns: dict[str, np.ndarray]

    @property
    def names(self) -> list[str]:
        return list(self.columns)

    def __len__(self) -> int:
        return len(self.columns["name"])

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]

    def where(self, name: str) -> dict[str, np.ndarray]:
        """The rows of one vessel or variable, as columns."""
        mask = self.columns["name"] == name
        return {k: v[mask] for k, v in self.columns.items() if k != "name"}

    def to_pandas(self):
        """A pandas DataFrame (needs pandas)."""
        import pandas as pd  # noqa: PLC0415 - optional dependency

        return pd.DataFrame(self.columns)

    def to_csv(self) -> str:
        """The CSV text svZeroDSolver writes (see the module docstring)."""
        return b"".join(_csv_blocks(self.columns)).decode()

    def write_csv(self, path: str | os.PathLike[str]) -> None:
        """Write the CSV to ``path`` atomically, whatever its suffix."""
        _write_atomic(Path(path), lambda f: f.writelines(_csv_blocks(self.columns)))

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write the table atomically in the format its suffix names (:data:`SUFFIXES`)."""
        from ..atomic import output_path  # noqa: PLC0415 - not part of an FMU's solver copy

        path = output_path(path)
        suffix = path.suffix.lower()
        _refuse_folder(path)
        if suffix == ".csv":
            self.write_csv(path)
        elif suffix == ".npz":
            _write_atomic(path, lambda f: np.savez(f, **_plain_columns(self.columns)))
        elif suffix == ".parquet":
            table = _arrow_table(self.columns, path)
            import pyarrow.parquet as pq  # noqa: PLC0415 - only this format needs it

            _write_atomic(path, lambda f: pq.write_table(table, f))
        else:
            known = ", ".join(f"{s} ({what})" for s, what in SUFFIXES.items())
            raise InputError(f"{path}: unknown result suffix {path.suffix!r}; name the file with one of {known}")
        return path


def read_results(path: str | os.PathLike[str]) -> ResultTable:
    """Read a table :meth:`ResultTable.write` wrote (.csv, .parquet or .npz)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        with np.load(path, allow_pickle=False) as data:
            columns = {k: data[k] for k in data.files}
    elif suffix in (".csv", ".parquet"):
        import pandas as pd  # noqa: PLC0415 - reading is for users and tests, not the solver

        if suffix == ".csv":   # NaN is "nan" (an empty time in mean-only rows); a name is always text
            header = pd.read_csv(path, nrows=0).columns
            df = pd.read_csv(path, dtype={"name": str}, keep_default_na=False,
                             na_values={k: ["nan", "-nan", ""] for k in header if k != "name"})
        else:
            df = pd.read_parquet(path)
        columns = {k: df[k].to_numpy() for k in df.columns}
    else:
        raise InputError(f"{path}: unknown result suffix {path.suffix!r}; read a .csv, .parquet or .npz file")
    columns["name"] = np.asarray(columns["name"], dtype=object)
    return ResultTable(columns)


def csv_field(text: str) -> str:
    """``text`` as one CSV field: as it is, or quoted (RFC 4180) when it holds , " or a line break."""
    if any(c in text for c in _CSV_SPECIAL):
        return '"' + text.replace('"', '""') + '"'
    return text


def _csv_blocks(columns: dict[str, np.ndarray]) -> Iterator[bytes]:
    """The CSV as UTF-8 pieces: the header, then blocks of :data:`_ROWS_PER_BLOCK` rows.

    Each block is one uint8 array of fixed-width rows (name, then ``,`` and the text of each
    number), NUL bytes where a field is shorter; dropping them leaves the CSV rows."""
    keys = [k for k in columns if k != "name"]
    yield (",".join(csv_field(k) for k in ["name", *keys]) + "\n").encode()
    codes, name_bytes = _name_matrix(columns["name"])
    values = np.column_stack([np.asarray(columns[k], dtype=float) for k in keys]) if keys \
        else np.zeros((codes.size, 0))
    blank_time = np.isnan(values[:, keys.index("time")]) if "time" in keys else None
    wn, nk, field = name_bytes.shape[1], len(keys), 1 + WIDTH
    for start in range(0, codes.size, _ROWS_PER_BLOCK):
        stop = min(start + _ROWS_PER_BLOCK, codes.size)
        rows = np.zeros((stop - start, wn + nk * field + 1), dtype=np.uint8)
        rows[:, :wn] = name_bytes[codes[start:stop]]
        fields = rows[:, wn:wn + nk * field].reshape(stop - start, nk, field)
        fields[:, :, 0] = ord(",")
        fields[:, :, 1:] = format_e16(values[start:stop].ravel()).reshape(stop - start, nk, WIDTH)
        if blank_time is not None:                       # mean-only rows: an empty time field
            fields[blank_time[start:stop], keys.index("time"), 1:] = 0
        rows[:, -1] = ord("\n")
        yield rows[rows != 0].tobytes()


def _name_matrix(names: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(code per row, one NUL-padded row of CSV field bytes per distinct name)."""
    names = np.asarray(names, dtype=object)
    # rows come in runs of one name: look up the first of each run only
    starts = np.flatnonzero(np.concatenate([[True], names[1:] != names[:-1]])) if names.size else np.zeros(0, int)
    lookup: dict[str, int] = {}
    run_codes = [lookup.setdefault(n, len(lookup)) for n in names[starts]]
    codes = np.repeat(np.array(run_codes, dtype=np.int64), np.diff(np.append(starts, names.size)))
    fields = []
    for name in lookup:
        if "\0" in str(name):
            raise InputError(f"result name {str(name)!r}: holds a NUL character, which no CSV reader keeps; "
                             "rename the vessel or block in the network")
        fields.append(csv_field(str(name)).encode())
    width = max((len(f) for f in fields), default=1)
    matrix = np.frombuffer(b"".join(f.ljust(width, b"\0") for f in fields), dtype=np.uint8).reshape(-1, width) \
        if fields else np.zeros((0, width), dtype=np.uint8)
    return codes, matrix


def _plain_columns(columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Columns as arrays without Python objects (names as unicode), for .npz."""
    out = {k: np.asarray(v, dtype=float) for k, v in columns.items() if k != "name"}
    return {"name": np.asarray(columns["name"], dtype=str), **out}


def _arrow_table(columns: dict[str, np.ndarray], path: Path):
    try:
        import pyarrow as pa  # noqa: PLC0415 - only Parquet output needs it
    except ImportError:
        raise InputError(f"{path}: writing Parquet needs pyarrow; install it (pip install pyarrow) "
                         "or name the file .csv or .npz") from None
    arrays = {k: pa.array(np.asarray(v, dtype=float)) for k, v in columns.items() if k != "name"}
    return pa.table({"name": pa.array([str(n) for n in columns["name"]], pa.string()), **arrays})


def _refuse_folder(path: Path) -> None:
    if path.is_dir():
        raise InputError(f"{path}: is a folder; name a result file inside it, e.g. {path / 'results.csv'}")


def _write_atomic(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    """Open a temporary file beside ``path``, let ``write`` fill it, rename it onto ``path``;
    a target that cannot be written (a folder, no permission, a full disk) is one ``InputError``
    (``rom2fmu.atomic``)."""
    from ..atomic import atomic_path  # noqa: PLC0415 - not part of an FMU's solver copy

    _refuse_folder(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        write(f)
