"""Chunks as tasks of a process pool: the same rows give the same results wherever their chunks
run (a Dask cluster: test_ensemble_dask.py)."""
from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pandas as pd
import pytest

import rom2fmu.ensemble as ens
from testkit.trees import binary_tree


def rows() -> tuple[dict, pd.DataFrame]:
    config = binary_tree(2, pts_per_cycle=51, cycles=1, stenosis=0.02)
    rng = np.random.default_rng(3)
    return config, pd.DataFrame({"RCR_0.Rd": 5000.0 * rng.lognormal(0, 0.2, 5), "INFLOW.scale": rng.uniform(0.8, 1.2, 5)})


@pytest.mark.filterwarnings("ignore:This process .* is multi-threaded, use of fork:DeprecationWarning")
def test_a_process_pool_gives_the_same_rows():
    config, table = rows()
    table.loc[2, "RCR_0.Rd"] = np.nan
    here = ens.ensemble(config, table, chunk_size=2)
    with ProcessPoolExecutor(2) as pool:
        there = ens.ensemble(config, table, chunk_size=2, executor=pool)
    np.testing.assert_array_equal(here.summaries, there.summaries)
    assert here.errors == there.errors and there.failed == [2]

