"""An ensemble's files: the Parquet table (one row per sample), the JSON beside it (network
hash, design, versions) and the optional waveforms, read back."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

import rom2fmu.ensemble as ens
from rom2fmu.pipeline import as_network
from testkit.trees import binary_tree


def config(rd_scale: float = 1.0) -> dict:
    c = binary_tree(2, pts_per_cycle=51, cycles=1)
    c["boundary_conditions"][1]["bc_values"]["Rd"] *= rd_scale
    return c


def test_parquet_and_json_of_a_design(tmp_path):
    net = as_network(config())
    design = ens.make_design(net, ["RCR_*.Rd=lognormal(0,0.2)", "INFLOW.scale=uniform(0.8,1.2)"], n=4, kind="sobol",
                             seed=2)
    result = ens.ensemble(net, design)
    written = result.write(tmp_path / "out.parquet")
    assert [p.name for p in written] == ["out.parquet", "out.json"]
    table = pq.read_table(tmp_path / "out.parquet").to_pandas()
    assert len(table) == 4 and list(table["row"]) == [0, 1, 2, 3]
    for column in ("RCR_0.Rd", "RCR_1.Rd", "factor:RCR_*.Rd", "factor:INFLOW.scale", "P_RCR_0_mean", "Q_INFLOW_max",
                   "P_INFLOW_min", "error"):
        assert column in table.columns
    np.testing.assert_array_equal(table[result.columns].to_numpy(), result.summaries)
    np.testing.assert_array_equal(table["RCR_1.Rd"], design.samples["RCR_1.Rd"])
    assert (table["error"] == "").all()
    record = json.loads((tmp_path / "out.json").read_text())
    assert record["network_sha256"] == ens.network_hash(net) and len(record["network_sha256"]) == 64
    assert record["design"]["vary"] == ["RCR_*.Rd=lognormal(0,0.2)", "INFLOW.scale=uniform(0.8,1.2)"]
    assert record["design"]["kind"] == "sobol" and record["design"]["seed"] == 2
    assert record["samples"]["parameters"]["RCR_0.Rd"] == ["RCR_0.Rd"]
    assert record["settings"]["cycles"] == 1 and record["failed_rows"] == []
    assert set(record["versions"]) >= {"rom2fmu", "numpy", "scipy", "pyarrow", "python"}
    assert not list(tmp_path.glob(".*part"))


def test_the_hash_names_the_network():
    assert ens.network_hash(as_network(config())) == ens.network_hash(as_network(config()))
    assert ens.network_hash(as_network(config())) != ens.network_hash(as_network(config(1.0 + 1e-12)))


def test_waveforms_file_and_failed_rows(tmp_path):
    rows = pd.DataFrame({"RCR_0.Rd": [5000.0, -1.0, 7000.0]})
    result = ens.ensemble(config(), rows, waveforms=True)
    written = result.write(tmp_path / "w.parquet")
    assert [p.name for p in written] == ["w.waveforms.npz", "w.parquet", "w.json"]
    with np.load(tmp_path / "w.waveforms.npz") as npz:
        assert npz["time"].shape == (51,) and npz["time"][-1] == 1.0
        p = npz["P_RCR_0"]
        assert p.shape == (3, 51) and np.isnan(p[1]).all()
        np.testing.assert_array_equal(p.min(axis=1)[[0, 2]], result.frame()["P_RCR_0_min"].to_numpy()[[0, 2]])
    table = pq.read_table(tmp_path / "w.parquet").to_pandas()
    assert "negative" in table["error"][1] and table["error"][0] == ""
    assert json.loads((tmp_path / "w.json").read_text())["failed_rows"] == [1]


def test_progress_shows_rows_per_second_on_a_terminal_only():
    import io

    from rom2fmu.progress import Progress

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    rows = pd.DataFrame({"RCR_0.Rd": [5000.0, 6000.0, 7000.0]})
    shown, piped = Terminal(), io.StringIO()
    ens.ensemble(config(), rows, chunk_size=1, progress=Progress(stream=shown))
    ens.ensemble(config(), rows, chunk_size=1, progress=Progress(stream=piped))
    text = shown.getvalue()
    assert "ensemble: 3 rows in chunks of 1" in text and "3/3 rows (100.0 %)" in text and "rows/s" in text
    assert "done (" in text.splitlines()[-1]
    assert piped.getvalue() == ""
