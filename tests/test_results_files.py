"""Result files of a 0D run: svZeroDSolver's CSV byte for byte, .npz and .parquet, names
that would break a CSV, unwritable targets, and the vectorised %.16e behind the CSV."""
from __future__ import annotations

import errno
import json
import re
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import rom2fmu
from rom2fmu.errors import InputError
from testkit.trees import binary_tree
from rom2fmu.solver import results
from rom2fmu.solver.float_text import format_e16
from rom2fmu.solver.results import ResultTable, read_results

NUMBER = r"-?\d\.\d{16}e[+-]\d{2,3}"


def _texts(x: np.ndarray) -> list[str]:
    return [bytes(row[row != 0]).decode() for row in format_e16(x)]


def _row_by_row(columns: dict[str, np.ndarray]) -> str:
    """The CSV as svZeroDSolver's writer states it, one printf per field: %.16e, and an
    empty time in mean-only rows (the spec the vectorised writer must meet byte for byte)."""
    keys = [k for k in columns if k != "name"]
    out = ["name," + ",".join(keys) + "\n"]
    for i, name in enumerate(columns["name"]):
        cells = ["" if k == "time" and np.isnan(columns[k][i]) else "%.16e" % columns[k][i] for k in keys]
        out.append(name + "," + ",".join(cells) + "\n")
    return "".join(out)


def _awkward_table(n: int = 20000, seed: int = 3) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    vals = rng.standard_normal((n, 4)) * 10.0 ** rng.integers(-320, 308, (n, 4))
    vals[::97, 0], vals[::101, 1], vals[::103, 2], vals[::89, 3] = np.nan, np.inf, -0.0, 0.0
    vals[5, 3], vals[6, 3], vals[7, 2] = 5e-324, -1.7976931348623157e308, -np.inf
    time = np.linspace(0.0, 1.0, n)
    time[::7] = np.nan                                     # mean-only rows among the others
    columns = {"name": np.array([f"branch{i % 37}_seg{i % 3}" for i in range(n)], dtype=object), "time": time}
    columns.update(zip(("flow_in", "flow_out", "pressure_in", "pressure_out"), vals.T))
    return columns


def test_format_e16_is_python_printf_for_every_kind_of_double():
    rng = np.random.default_rng(11)
    bits = rng.integers(0, 2 ** 63, 200_000, dtype=np.int64).view(np.float64)
    bits = bits[np.isfinite(bits)] * rng.choice([-1.0, 1.0], np.isfinite(bits).sum())
    p10 = 10.0 ** np.arange(-323, 309)
    edges = np.concatenate([p10, np.nextafter(p10, 0.0), np.nextafter(p10, np.inf),
                            np.arange(1.0, 20001.0), np.arange(1.0, 20001.0) + 0.5, 2.0 ** np.arange(-1074, 1024),
                            [0.0, -0.0, np.nan, -np.nan, np.inf, -np.inf, 0.1, 1e23, 99999999999999999.0]])
    for x in (bits, edges, rng.standard_normal(50_000) * 1e5):
        assert _texts(x) == ["%.16e" % v for v in x]


def test_csv_is_byte_identical_to_the_row_by_row_writer():
    columns = _awkward_table()
    assert ResultTable(columns).to_csv() == _row_by_row(columns)
    columns["time"] = np.full(columns["time"].size, np.nan)
    assert ResultTable(columns).to_csv() == _row_by_row(columns)


@pytest.mark.parametrize("options", [{}, {"output_mean_only": True}, {"output_variable_based": True},
                                     {"output_derivative": True, "output_all_cycles": True}])
def test_csv_has_svzerodsolvers_format(tmp_path, options):
    """Header, names, row order and the text of every field as svzerodsolver writes them,
    and the same numbers to 1e-7, for each output option."""
    config = binary_tree(3, pts_per_cycle=40, cycles=2)
    config["simulation_parameters"].update(options)
    net = tmp_path / "net.json"
    net.write_text(json.dumps(config))
    peer = shutil.which("svzerodsolver") or str(__import__("pathlib").Path(sys.executable).with_name("svzerodsolver"))
    subprocess.run([peer, str(net), str(tmp_path / "peer.csv")], check=True, capture_output=True)
    rom2fmu.simulate(str(net)).write(tmp_path / "ours.csv")
    theirs = (tmp_path / "peer.csv").read_text().splitlines()
    ours = (tmp_path / "ours.csv").read_text().splitlines()
    assert ours[0] == theirs[0] and len(ours) == len(theirs)
    shape = re.compile(r"[^,]+," + ("" if options.get("output_mean_only") else NUMBER) + rf"(,{NUMBER})+")
    for a, b in zip(ours[1:], theirs[1:]):
        assert shape.fullmatch(a) and shape.fullmatch(b), (a, b)
        assert a.split(",")[0] == b.split(",")[0]
    x = pd.read_csv(tmp_path / "ours.csv").iloc[:, 2:].to_numpy()
    y = pd.read_csv(tmp_path / "peer.csv").iloc[:, 2:].to_numpy()
    assert np.allclose(x, y, rtol=1e-7, atol=1e-7 * np.abs(y).max())


def test_names_that_would_break_a_csv_are_quoted(tmp_path):
    names = ["plain", "a,b", 'say "hi"', "two\nlines", "cr\rhere", "  spaced  "]
    columns = {"name": np.array(names * 3, dtype=object), "time": np.arange(18.0), "y": np.arange(18.0) * 0.5}
    ResultTable(columns).write(tmp_path / "r.csv")
    back = pd.read_csv(tmp_path / "r.csv", keep_default_na=False)
    assert back.shape == (18, 3) and list(back["name"]) == names * 3
    assert np.array_equal(back["y"].to_numpy(), columns["y"])
    assert (tmp_path / "r.csv").read_text().splitlines()[1] == "plain,0.0000000000000000e+00,0.0000000000000000e+00"


def test_a_name_with_nul_is_refused_and_nothing_is_written(tmp_path):
    columns = {"name": np.array(["ok", "bad\0name"], dtype=object), "time": np.zeros(2), "y": np.ones(2)}
    with pytest.raises(InputError, match="NUL"):
        ResultTable(columns).write(tmp_path / "r.csv")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".parquet"])
def test_every_format_reads_back_the_same_table(tmp_path, suffix):
    columns = _awkward_table(n=3000)
    columns["name"][:3] = ["a,b", 'q"uote', "new\nline"]
    path = ResultTable(columns).write(tmp_path / f"r{suffix.upper()}")
    back = read_results(path)
    assert list(back.columns) == list(columns)
    assert list(back["name"]) == list(columns["name"])
    for k in columns:
        if k != "name":
            assert np.array_equal(back[k], columns[k], equal_nan=True), k
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


def test_unwritable_targets_are_one_input_error(tmp_path):
    table = ResultTable({"name": np.array(["v"], dtype=object), "time": np.zeros(1), "y": np.ones(1)})
    with pytest.raises(InputError, match=r"unknown result suffix '\.txt'.*\.csv.*\.parquet.*\.npz"):
        table.write(tmp_path / "r.txt")
    with pytest.raises(InputError, match="is a folder"):
        table.write(tmp_path)
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match=r"r\.csv: cannot write \(.*file is a file, not a folder\)"):
        table.write(tmp_path / "file" / "r.csv")
    assert [p.name for p in tmp_path.iterdir()] == ["file"]


def test_a_full_disk_is_one_input_error_and_leaves_no_file(tmp_path, monkeypatch):
    def full(x):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(results, "format_e16", full)
    with pytest.raises(InputError, match=r"r\.csv: cannot write \(No space left on device\); free some space"):
        ResultTable(_awkward_table(n=10)).write(tmp_path / "r.csv")
    assert list(tmp_path.iterdir()) == []


def test_a_failure_while_writing_leaves_no_file(tmp_path, monkeypatch):
    columns = _awkward_table(n=100_000)
    (tmp_path / "r.csv").write_text("earlier\n")

    def fail(x):
        raise MemoryError("disk of the test")
    monkeypatch.setattr(results, "format_e16", fail)
    with pytest.raises(MemoryError):
        ResultTable(columns).write(tmp_path / "r.csv")
    assert [p.name for p in tmp_path.iterdir()] == ["r.csv"] and (tmp_path / "r.csv").read_text() == "earlier\n"
