"""Shared fixtures: the real data folder (``../shared/data``) and the heavy-test switch."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = PROJECT_ROOT.parent / "shared" / "data"


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--run-heavy", action="store_true", help="also run tests marked benchmark_heavy")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--run-heavy"):
        return
    skip = pytest.mark.skip(reason="heavy benchmark-style test: pass --run-heavy to run it")
    for item in items:
        if "benchmark_heavy" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The folder of real data beside the project; tests using it skip when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data folder {SHARED_DATA} is absent (CI has it; a user's clone may not)")
    return SHARED_DATA


@pytest.fixture(scope="session", autouse=True)
def fmu_kernel_cache(tmp_path_factory):
    """An empty per-user cache of FMUs' compiled kernels (solver/kernel_cache.py) for the run:
    every FMU then chooses its Newton step as on a machine that never started it (numpy for
    runs shorter than a compile), whatever earlier runs left in ~/.cache."""
    previous = os.environ.get("ROM2FMU_CACHE_DIR")
    os.environ["ROM2FMU_CACHE_DIR"] = str(tmp_path_factory.mktemp("fmu_kernels"))
    yield
    if previous is None:
        del os.environ["ROM2FMU_CACHE_DIR"]
    else:
        os.environ["ROM2FMU_CACHE_DIR"] = previous
