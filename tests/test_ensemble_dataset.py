"""A streamed ensemble: one Parquet part per chunk as it finishes, a rerun with resume runs only
the rows no part holds, and the same rows give the same results whatever the chunking (1e-12)."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import rom2fmu.ensemble as ens
from rom2fmu.ensemble.run import network_of
from rom2fmu.errors import InputError
from testkit.trees import binary_tree

SAME = 1e-12


def config() -> dict:
    return binary_tree(3, outlets="mixed", stenosis=0.02, seed=5, pts_per_cycle=101, cycles=2)


def rows(n: int = 7, seed: int = 4) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    return pd.DataFrame({"RCR_*.Rd": 6000.0 * rng.lognormal(0, 0.3, n), "INFLOW.scale": rng.uniform(0.8, 1.2, n)})


def same(a: np.ndarray, b: np.ndarray) -> float:
    """The largest difference relative to 1 + |b| (svZeroDSolver's rule), NaN where both are NaN."""
    assert np.array_equal(np.isnan(a), np.isnan(b))
    ok = ~np.isnan(b)
    return float(np.max(np.abs(a[ok] - b[ok]) / (1.0 + np.abs(b[ok]))))


def test_parts_stream_and_read_back_as_one_table(tmp_path):
    table = rows()
    table.loc[3, "INFLOW.scale"] = -1.0  # refused before running: its own part
    folder = tmp_path / "run"
    result = ens.ensemble(config(), table, chunk_size=2, dataset=folder, waveforms=True)
    parts = sorted(p.name for p in folder.glob("part-*.parquet"))
    # rows 0-2, 4-6 run two at a time: chunks (0,1), (2,4), (5,6); row 3 refused
    assert parts == ["part-000000000.parquet", "part-000000002.parquet", "part-000000003.parquet",
                     "part-000000005.parquet"]
    back = pd.read_parquet(folder).sort_values("row").reset_index(drop=True)
    pd.testing.assert_frame_equal(back, result.frame(), check_dtype=False)
    assert "negative" in back["error"][3] and (back["error"].drop(3) == "").all()
    record = json.loads((folder / "_ensemble.json").read_text())
    assert record["complete"] is True and record["failed_rows"] == [3]
    assert record["identity"]["network_sha256"] == ens.network_hash(result.network)
    with np.load(folder / "_waveforms" / "part-000000002.npz") as npz:
        assert list(npz["rows"]) == [2, 4]
        np.testing.assert_array_equal(npz["P_RCR_0"], result.waveforms[[2, 4], :, result.cap_names.index("RCR_0")])


def test_resume_runs_only_the_rows_no_part_holds(tmp_path):
    folder = tmp_path / "run"
    first = ens.ensemble(config(), rows(), chunk_size=3, dataset=folder)
    (folder / "part-000000003.parquet").unlink()  # as if the run had stopped before this chunk came back
    with pytest.raises(InputError, match="resume=True to continue it"):
        ens.ensemble(config(), rows(), chunk_size=3, dataset=folder)
    again = ens.ensemble(config(), rows(), chunk_size=2, dataset=folder, resume=True)
    assert again.settings["rows_run"] == 3 and again.settings["rows_resumed"] == 4
    assert same(again.summaries, first.summaries) <= SAME
    assert sorted(pd.read_parquet(folder)["row"]) == list(range(7))
    with pytest.raises(InputError, match="made by another run .*samples_sha256"):
        ens.ensemble(config(), rows(seed=5), dataset=folder, resume=True)


def test_a_folder_that_is_not_an_ensemble_is_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="not an ensemble's"):
        ens.ensemble(config(), rows(2), dataset=tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
    with pytest.raises(InputError, match="give its folder as dataset="):
        ens.ensemble(config(), rows(2), resume=True)


def test_the_same_rows_give_the_same_results_whatever_the_chunking():
    table = rows(6)
    reference = ens.ensemble(config(), table, chunk_size=1).summaries
    for size in (2, 4, 6):
        assert same(ens.ensemble(config(), table, chunk_size=size).summaries, reference) <= SAME, size
    # a row's result does not depend on which rows share its chunk
    shuffled = ens.ensemble(config(), table.iloc[[5, 2, 0, 4, 1, 3]].reset_index(drop=True), chunk_size=3).summaries
    assert same(shuffled, reference[[5, 2, 0, 4, 1, 3]]) <= SAME


def test_a_design_without_a_seed_records_the_one_it_drew_and_resume_draws_it_again(tmp_path, caplog):
    """No seed: a fresh one from the OS, logged and in the record, so the design can be repeated;
    a resumed run without seed draws the recorded run's rows, not new ones."""
    vary = ["RCR_*.Rd=lognormal(0,0.3)", "INFLOW.scale=uniform(0.8,1.2)"]
    folder = tmp_path / "run"
    with caplog.at_level("INFO", logger="rom2fmu"):
        first = ens.ensemble(config(), vary=vary, n=6, chunk_size=3, dataset=folder)
    seed = json.loads((folder / "_ensemble.json").read_text())["design"]["seed"]
    assert isinstance(seed, int) and f"random seed {seed}" in caplog.text
    net = network_of(config())
    assert ens.make_design(net, vary, 6).seed != seed  # each run without a seed draws its own
    pd.testing.assert_frame_equal(ens.make_design(net, vary, 6, seed=seed).samples, first.design.samples)
    (folder / "part-000000003.parquet").unlink()
    again = ens.ensemble(config(), vary=vary, n=6, chunk_size=3, dataset=folder, resume=True)
    assert again.settings["rows_run"] == 3 and again.settings["rows_resumed"] == 3
    assert same(again.summaries, first.summaries) <= SAME
