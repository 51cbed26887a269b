"""The compiled Newton step inside a network FMU: the numpy FMU's results to 1e-11 on a stenosed
network through fmpy, numba's cache in one per-user folder (not beside the unpacked copy), the
numpy path in a Python without numba, and ``rom2fmu info`` stating which path runs."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.inspect import describe_fmu
from rom2fmu.network.svzerod_json import network_from_dict
from testkit.trees import binary_tree

pytest.importorskip("numba")

ROOT = Path(__file__).resolve().parents[1]
#: run by a fresh Python: simulate the FMU (argv 1) to argv 2 s at 1 ms; print the outputs and
#: whether the FMU's compiled kernels were imported; argv 3 "hide": a Python without numba
RUN = """
import json, sys
if sys.argv[3] == "hide":
    sys.modules["numba"] = None  # import numba raises ImportError, as where it is not installed
import fmpy
result = fmpy.simulate_fmu(sys.argv[1], stop_time=float(sys.argv[2]), output_interval=1e-3,
                           start_values={"inflow_source": 1})
print(json.dumps({"kernels": any(m.endswith(".solver.kernels") for m in sys.modules),
                  "built": any("._aot_" in m for m in sys.modules),
                  "outputs": [list(map(float, row)) for row in result]}))
"""


def outputs(result) -> np.ndarray:
    return np.array([[float(v) for v in row] for row in result])


def worst(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / (1.0 + np.abs(b))))


@pytest.fixture(scope="module")
def stenosed(tmp_path_factory, request):
    """A stenosed tree's FMU and the folder its kernels are cached in (kept across test runs in
    pytest's cache: the first run compiles them, about 20 s)."""
    path = tmp_path_factory.mktemp("fmu") / "stenosed.fmu"  # time step 1 ms
    build_fmu(network_from_dict(binary_tree(2, stenosis=True, seed=1, pts_per_cycle=1001, cycles=1)), path)
    cache = getattr(request.config, "cache", None)  # None with -p no:cacheprovider: compile this run
    return path, cache.mkdir("rom2fmu_numba") if cache else tmp_path_factory.mktemp("rom2fmu_numba")


def run(fmu: Path, stop: float, cache: Path, solver: str | None = None, hide: bool = False,
        built: bool = False) -> dict:
    """The FMU run by a fresh Python; ``built``: with the Newton step it carries built ahead of
    time, if any (else ROM2FMU_AOT=0: numba's JIT, whose per-user cache these tests check)."""
    env = {k: v for k, v in os.environ.items() if k not in ("ROM2FMU_SOLVER", "ROM2FMU_AOT")}
    env.update(ROM2FMU_CACHE_DIR=str(cache), PYTHONPATH=os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]))
    if not built:
        env["ROM2FMU_AOT"] = "0"
    if solver:
        env["ROM2FMU_SOLVER"] = solver
    proc = subprocess.run([sys.executable, "-c", RUN, str(fmu), repr(stop), "hide" if hide else "show"],
                          capture_output=True, text=True, env=env, timeout=600, check=True)
    answer = json.loads(proc.stdout.strip().splitlines()[-1])
    answer["outputs"] = np.array(answer["outputs"])
    return answer


def test_compiled_fmu_gives_the_numpy_fmus_results_and_caches_per_user(stenosed, monkeypatch):
    fmu, cache = stenosed
    package = json.loads(zipfile.ZipFile(fmu).read("resources/interface.json"))["package"]
    compiled = run(fmu, 2.0, cache, solver="numba")
    numpy_ = run(fmu, 2.0, cache, solver="numpy")
    assert compiled["kernels"] and not numpy_["kernels"]
    assert compiled["outputs"].shape == numpy_["outputs"].shape == (2001, numpy_["outputs"].shape[1])
    assert np.ptp(numpy_["outputs"][:, 1]) > 1e3  # a pulsatile pressure, not a constant
    # the two eliminations round differently (LAPACK's FMA kernels on numpy's path); where a
    # step's last residual sits at Newton's tolerance, one path takes one more iteration and
    # they part by what it changes: 4.5e-13 on an AVX2 machine, 5.6e-12 on an AVX-512 one
    assert worst(compiled["outputs"], numpy_["outputs"]) <= 1e-11
    # the kernels are cached under the FMU's package name, not in the unpacked folder fmpy removed
    assert any((cache / package).glob("kernels.newton_step-*.nbi"))
    monkeypatch.setenv("ROM2FMU_AOT", "0")  # as run() ran it
    assert "its kernels are cached on this machine" in newton_line(fmu, cache, monkeypatch)


def test_fmu_without_numba_runs_numpy(stenosed):
    """A run long enough for the compiled path (its kernels cached) takes it where numba
    imports, and the numpy path, with the same results, where it does not."""
    fmu, cache = stenosed
    run(fmu, 0.01, cache, solver="numba")  # the kernels cached (compiled if this is the first run)
    shown, hidden = run(fmu, 10.0, cache), run(fmu, 10.0, cache, hide=True)
    assert shown["kernels"] and not hidden["kernels"]
    # 10,000 steps: as above, accumulated (3.0e-12 on the AVX2 machine)
    assert worst(shown["outputs"], hidden["outputs"]) <= 5e-11


def newton_line(fmu: Path, cache: Path, monkeypatch) -> str:
    """``rom2fmu info``'s Newton step line for ``fmu`` with its kernels cached in ``cache``."""
    monkeypatch.setenv("ROM2FMU_CACHE_DIR", str(cache))
    return "\n".join(line for line in describe_fmu(fmu).splitlines() if "Newton step" in line)


def test_info_states_the_path(tmp_path, monkeypatch):
    monkeypatch.setenv("ROM2FMU_AOT", "0")  # an FMU without the Newton step built ahead of time
    stenosed = tmp_path / "stenosed.fmu"
    build_fmu(network_from_dict(binary_tree(2, stenosis=True, seed=1, pts_per_cycle=101, cycles=1)), stenosed,
              with_loader=False)
    line = newton_line(stenosed, tmp_path / "empty cache", monkeypatch)
    assert line.startswith("  Newton step: compiled (numba) for runs of more than about ")
    assert "the first such start on this machine compiles its kernels, about 20 s" in line
    linear = tmp_path / "linear.fmu"
    build_fmu(network_from_dict(binary_tree(2, pts_per_cycle=101, cycles=1)), linear, with_loader=False)
    assert newton_line(linear, tmp_path, monkeypatch) == ("  Newton step: numpy (a network of linear blocks: factorised "
                                                   "once, one solve per step)")


def test_an_fmu_carries_the_step_built_here_and_runs_it_without_numba(stenosed, monkeypatch):
    """Where the install built the Newton step ahead of time, an FMU carries it: a host with
    the same CPU and Python runs it without numba (and without compiling or loading numba's
    cache), the JIT's bits; ``rom2fmu info`` says so."""
    from rom2fmu.solver import ahead_of_time

    built = ahead_of_time.built_path()
    if built is None:
        pytest.skip("the Newton step is not built here (python -m rom2fmu.solver.warm_up builds it)")
    fmu, cache = stenosed
    package = json.loads(zipfile.ZipFile(fmu).read("resources/interface.json"))["package"]
    assert f"resources/{package}/solver/{built.name}" in zipfile.ZipFile(fmu).namelist()
    carried = run(fmu, 2.0, cache, solver="numba", hide=True, built=True)  # numba cannot import
    jit = run(fmu, 2.0, cache, solver="numba")
    assert carried["built"] and not carried["kernels"] and jit["kernels"] and not jit["built"]
    assert np.array_equal(carried["outputs"], jit["outputs"])
    monkeypatch.delenv("ROM2FMU_AOT", raising=False)
    line = newton_line(fmu, cache, monkeypatch)
    assert line.startswith("  Newton step: compiled, built ahead of time for this machine's CPU and Python")
    assert built.name in line


def test_a_compiled_step_that_fails_hands_over_to_numpy(monkeypatch, caplog):
    """What an FMU does where numba imports but cannot compile or load the kernels."""
    from rom2fmu.solver import compiled
    from rom2fmu.solver.simulator import Simulator

    def fails(*args, **kwargs):
        raise RuntimeError("no LLVM here")

    net = network_from_dict(binary_tree(2, stenosis=True, seed=1, pts_per_cycle=101, cycles=1))
    runs = {}
    for backend in ("numba", "numpy"):
        sim = Simulator(net, backend=backend)
        if backend == "numba":
            monkeypatch.setattr(compiled.CompiledNetwork, "step", fails)
        sim.initialize()
        runs[backend] = [sim.y.copy()] + [sim.step() or sim.y.copy() for _ in range(100)]
        assert sim.backend == "numpy"
    assert "the compiled Newton step failed (RuntimeError: no LLVM here); running the numpy path" in caplog.text
    assert np.array_equal(np.array(runs["numba"]), np.array(runs["numpy"]))
    assert np.ptp(np.array(runs["numpy"])[:, 0]) > 0.0


def test_inputs_set_at_every_step_give_the_numpy_results(stenosed, monkeypatch):
    """A master setting the inflow at every communication step (the FMU extrapolates it: a new
    ramp each step, which the compiled path takes into its tables without repacking the
    network) gets the numpy path's outputs to 1e-12, and the input reaches the solver."""
    from rom2fmu.fmu.fmpy_host import open_slave

    fmu, cache = stenosed
    monkeypatch.setenv("ROM2FMU_CACHE_DIR", str(cache))
    runs = {}
    for solver in ("numba", "numpy"):
        monkeypatch.setenv("ROM2FMU_SOLVER", solver)
        slave = open_slave(fmu, logging=True)
        slave.initialize()
        rows = []
        for k in range(400):
            slave.set(Q_in=5.0 + 4.0 * np.sin(2 * np.pi * k / 250))
            slave.fmu.doStep(k * 1e-3, 1e-3)
            rows.append(slave.get(["P_in", "Q_in"]))
        runs[solver] = np.array(rows)
        assert any(f"Newton step: {solver}" in text for _, text in slave.messages)
        slave.free()
    assert np.ptp(runs["numpy"][:, 0]) > 1e3  # the pressure follows the inflow set
    assert worst(runs["numba"], runs["numpy"]) <= 1e-12


def test_the_choice_follows_the_numpy_step_estimate(stenosed, monkeypatch):
    """The heart's default experiment (8 s at 1 ms) is long enough for the compiled path once
    its kernels are cached (the old estimate, 80 us + 1.5 us per unknown, kept it on numpy);
    a short FMU run stays on numpy and logs why. (An FMU carries no Newton step built ahead
    of time, so the estimate is checked here without rom2fmu's own.)"""
    from rom2fmu.closed_loop.heart import heart_network
    from rom2fmu.fmu.fmpy_host import open_slave
    from rom2fmu.solver import compiled
    from rom2fmu.solver.simulator import STEADY_STEPS, Simulator

    monkeypatch.setattr(compiled, "is_warm", lambda package: True)
    monkeypatch.setenv("ROM2FMU_AOT", "0")
    heart = Simulator(heart_network(), open_ended=True).assembly
    assert compiled.short_run(heart, 8000 + STEADY_STEPS) is None
    assert "a short run (831 steps: about 0.35 s on numpy at about 424 us a step" in compiled.short_run(heart, 831)
    fmu, cache = stenosed
    monkeypatch.setenv("ROM2FMU_CACHE_DIR", str(cache))
    monkeypatch.delenv("ROM2FMU_SOLVER", raising=False)
    slave = open_slave(fmu, logging=True)
    slave.fmu.setupExperiment(startTime=0.0, stopTime=0.05)
    slave.fmu.enterInitializationMode()
    slave.fmu.exitInitializationMode()
    slave.free()
    assert any("Newton step: numpy (a short run (81 steps: about" in text for _, text in slave.messages)


def test_own_kernels_count_as_cached_only_with_an_index_newer_than_the_source(tmp_path, monkeypatch):
    """A fresh installation's first compiled run compiles (about a minute): rom2fmu's own
    package is not taken as cached until numba's index of the Newton step is newer than
    kernels.py (an edit of the source invalidates numba's cache)."""
    import os

    from rom2fmu.solver.kernel_cache import numba_index_is_fresh

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    source = tmp_path / "kernels.py"
    source.write_text("# kernels\n")
    assert not numba_index_is_fresh(source)
    index = tmp_path / "__pycache__" / "kernels.newton_steps-534.py312.nbi"
    index.parent.mkdir()
    index.write_bytes(b"")
    os.utime(index, (1e9, 1e9))  # written before the source's last change
    assert not numba_index_is_fresh(source)
    os.utime(index, None)
    os.utime(source, (1e9, 1e9))
    assert numba_index_is_fresh(source)
    elsewhere = tmp_path / "numba_cache"
    (elsewhere / "deep").mkdir(parents=True)
    index.rename(elsewhere / "deep" / index.name)
    assert not numba_index_is_fresh(source)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(elsewhere))
    assert numba_index_is_fresh(source)
