"""Conformance with svZeroDSolver's own test suite: every case, its reference result, its rule.

Rule (theirs): abs(y - y_ref) <= 1e-7 (1 + abs(y_ref)) for every value, row by row; their
suite loosens it to 0.2 for coupledBlock_closedLoopHeart_withCoronaries alone. Each case runs
on both paths of the Newton step (compiled and numpy).
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from rom2fmu.errors import InputError
from rom2fmu.network.svzerod_json import load_network
from rom2fmu.solver.simulate import simulate_network
from tests.conftest import SHARED_DATA

CASES_DIR = SHARED_DATA / "svzerod_cases"
ALL = sorted(p.stem for p in CASES_DIR.glob("*.json")) if CASES_DIR.is_dir() else []
MISMATCHED = [c for c in ALL if "ismatchPeriod" in c or "istmatchPeriod" in c]
#: 100 cycles of a closed-loop heart with coronaries (100 000 steps): run with --run-heavy
HEAVY = {"coupledBlock_closedLoopHeart_withCoronaries"}
TOLERANCE = {"coupledBlock_closedLoopHeart_withCoronaries": 0.2}
CASES = [
    pytest.param(c, marks=pytest.mark.benchmark_heavy) if c in HEAVY else c
    for c in ALL if c not in MISMATCHED and c != "steadyFlow_calibration"
]


def reference(case: str) -> dict[str, np.ndarray]:
    raw = json.loads((CASES_DIR / "results" / f"result_{case}.json").read_text())
    n = len(raw["name"])
    out = {"name": np.array([raw["name"][str(i)] for i in range(n)], dtype=object)}
    for key, column in raw.items():
        if key not in ("name", "time"):
            out[key] = np.array([np.nan if column[str(i)] is None else column[str(i)] for i in range(n)], dtype=float)
    return out


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("case", CASES)
def test_case_matches_reference(shared_data, case, backend):
    table = simulate_network(load_network(CASES_DIR / f"{case}.json"), backend=backend)
    ref = reference(case)
    assert len(table) == len(ref["name"])
    assert list(table["name"]) == list(ref["name"])
    tol = TOLERANCE.get(case, 1e-7)
    for key, expected in ref.items():
        if key == "name":
            continue
        got = table[key]
        bad = np.abs(got - expected) > tol * (1.0 + np.abs(expected))
        assert not bad.any(), (
            f"{case}: {key} differs in {bad.sum()} rows, first at row {np.argmax(bad)}: "
            f"{got[np.argmax(bad)]!r} vs {expected[np.argmax(bad)]!r}"
        )


@pytest.mark.parametrize("case", MISMATCHED)
def test_mismatched_period_is_a_clear_error(shared_data, case):
    with pytest.raises(InputError, match="inconsistent cardiac cycle period"):
        load_network(CASES_DIR / f"{case}.json")
