"""The Newton step built ahead of time (``ahead_of_time.py``): the same bits as numba's JIT of
the same source, found only for that source, and loaded without numba."""
from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest

from rom2fmu.network.svzerod_json import load_network, network_from_dict
from rom2fmu.solver import ahead_of_time, compiled, warm_up
from rom2fmu.solver.simulate import simulate_network
from rom2fmu.solver.warm_up import STENOSED_VESSEL
from tests.conftest import SHARED_DATA
from testkit.trees import binary_tree

pytest.importorskip("numba")
CASES = SHARED_DATA / "svzerod_cases"


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The entry points built into a folder of this test's (as the install builds them beside
    kernels.py), from the types the JIT compiled them for (the install's own steps)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("ROM2FMU_AOT", "0")  # the install's module off: the JIT must run to give the types
        assert warm_up.run_jit()
    path = ahead_of_time.build(warm_up.jit_signatures(), tmp_path_factory.mktemp("aot"))
    spec = importlib.util.spec_from_file_location(ahead_of_time.module_name(), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(network, monkeypatch, module):
    monkeypatch.setattr(ahead_of_time, "load", lambda: module)
    return simulate_network(network, backend="numba")


@pytest.mark.parametrize("case", ["closedLoopHeart_withCoronaries", "piecewise_Chamber_and_Valve",
                                  "pulsatileFlow_R_coronary_cycle_error"])
def test_built_kernels_give_the_jits_bits(case, built, monkeypatch):
    network = load_network(CASES / f"{case}.json")
    from rom2fmu.solver import kernels

    ours, jit = _run(network, monkeypatch, built), _run(network, monkeypatch, None)
    assert set(ours.names) == set(jit.names)
    for name in jit.names:
        if name != "name":
            np.testing.assert_array_equal(ours[name], jit[name], err_msg=f"{case}: {name}")
    assert kernels.newton_steps is not built.newton_steps


def test_built_kernels_run_a_tree_with_stenoses_as_the_jit(built, monkeypatch):
    network = network_from_dict(binary_tree(3, stenosis=True, seed=4, pts_per_cycle=101, cycles=2))
    ours, jit = _run(network, monkeypatch, built), _run(network, monkeypatch, None)
    for name in jit.names:
        if name != "name":
            np.testing.assert_array_equal(ours[name], jit[name])


def test_an_edited_source_finds_no_module_of_its_own(tmp_path):
    source = tmp_path / "kernels.py"
    text = ahead_of_time.KERNELS_SOURCE.read_text()
    source.write_text(text)
    assert ahead_of_time.module_name(source) == ahead_of_time.module_name()
    source.write_text(text + "\n# an edit\n")
    assert ahead_of_time.module_name(source) != ahead_of_time.module_name()


def test_another_cpu_looks_for_another_module(tmp_path):
    ours, other = tmp_path / "ours", tmp_path / "other"
    ours.write_text("processor\t: 0\nflags\t\t: fpu sse2 avx2 fma\n")
    other.write_text("processor\t: 0\nflags\t\t: fpu sse2\n")
    assert ahead_of_time.module_name(cpuinfo=ours) != ahead_of_time.module_name(cpuinfo=other)
    assert ahead_of_time.module_name(cpuinfo=ours) == ahead_of_time.module_name(cpuinfo=ours)
    (tmp_path / "none").write_text("processor\t: 0\n")
    with pytest.raises(OSError):
        ahead_of_time.module_name(cpuinfo=tmp_path / "none")


def test_a_build_removes_the_modules_of_other_sources(tmp_path):
    current = tmp_path / f"{ahead_of_time.module_name()}.cpython-312-x86_64-linux-gnu.so"
    stale = tmp_path / f"{ahead_of_time.MODULE_PREFIX}0123456789abcdef.cpython-312-x86_64-linux-gnu.so"
    other = tmp_path / "kernels.py"
    for path in (current, stale, other):
        path.write_bytes(b"")
    killed = tmp_path / f"{ahead_of_time.SCRATCH_PREFIX}x1y2"  # a build killed mid-way (kill -9)
    killed.mkdir()
    (killed / "half.so").write_bytes(b"\x7fELF")
    assert ahead_of_time.remove_stale(tmp_path) == [stale, killed]
    assert current.exists() and other.exists() and not stale.exists() and not killed.exists()


def test_switched_off_or_not_built_the_jit_runs(monkeypatch):
    monkeypatch.setenv("ROM2FMU_AOT", "0")
    assert ahead_of_time.load() is None
    net = network_from_dict(STENOSED_VESSEL)
    assert not compiled.CompiledNetwork(compiled.Assembly(net, 1.0)).ahead_of_time


def test_short_runs_go_compiled_when_built(monkeypatch):
    monkeypatch.delenv("ROM2FMU_SOLVER", raising=False)
    short = network_from_dict(binary_tree(2, stenosis=True, seed=1, pts_per_cycle=101, cycles=2))
    from rom2fmu.solver.simulator import Simulator, planned_steps

    monkeypatch.setattr(ahead_of_time, "load", lambda: None)
    assert "a short run" in compiled.short_run(Simulator(short, backend="numpy").assembly, planned_steps(short))
    monkeypatch.setattr(ahead_of_time, "load", lambda: object())
    assert compiled.short_run(Simulator(short, backend="numpy").assembly, planned_steps(short)) is None


def test_a_run_with_the_installed_module_imports_neither_numba_nor_scipy(tmp_path):
    if ahead_of_time.load() is None:
        pytest.skip("the Newton step is not built here (python -m rom2fmu.solver.warm_up builds it)")
    net = tmp_path / "net.json"
    net.write_text(json.dumps(STENOSED_VESSEL))
    code = ("import sys; from rom2fmu.cli import main; "
            "assert main(['simulate', sys.argv[1], '-o', sys.argv[2], '--quiet', '--solver', 'numba']) == 0; "
            "print(sorted(m for m in ('numba', 'scipy', 'llvmlite') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code, str(net), str(tmp_path / "r.csv")], capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"
    assert (tmp_path / "r.csv").stat().st_size > 0


def test_a_module_that_does_not_load_leaves_the_jit(monkeypatch):
    """A corrupt file or one built against another numpy raises at import (seen by hand: a
    module overwritten with text); the run goes on with the JIT."""
    def broken(name, package=None):
        raise RuntimeError("module compiled against ABI version 0x2000000")

    monkeypatch.setattr(ahead_of_time.importlib, "import_module", broken)
    assert ahead_of_time.load() is None
    assert not compiled.CompiledNetwork(compiled.Assembly(network_from_dict(STENOSED_VESSEL), 1.0)).ahead_of_time
