"""The network FMU under masters other than fmpy: libcosimpy (OSP's C++ master) and a C host."""
from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

from testkit.demo_network import demo_network
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.fmpy_host import open_slave
from rom2fmu.fmu.packaging import FMI_HEADERS

OUTPUTS = ["P_INFLOW", "P_RCR_left_iliac", "P_RCR_right_iliac", "Q_RCR_left_iliac", "Q_RCR_right_iliac"]
H = 0.005
HOSTS = Path(__file__).resolve().parents[1] / "testkit" / "hosts"  # C masters for the tests


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    path = tmp_path_factory.mktemp("fmu") / "demo.fmu"
    build_fmu(demo_network(points_per_cycle=201, cycles=1), path)
    return path


def _fmpy_run(fmu, inputs: list[float]) -> np.ndarray:
    """Reference run: input set before each step, no derivatives (what the other masters do)."""
    s = open_slave(fmu)
    s.set(Q_in=inputs[0])
    s.initialize()
    rows = [s.get(OUTPUTS)]
    for k, q in enumerate(inputs):
        s.set(Q_in=q)
        s.fmu.doStep(k * H, H)
        rows.append(s.get(OUTPUTS))
    s.free()
    return np.array(rows)


def test_libcosimpy_runs_the_fmu(demo):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    md = fmpy.read_model_description(str(demo))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    execution = CosimExecution.from_step_size(step_size=int(round(H * 1e9)))  # nanoseconds
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(demo), instance_name="network"))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    assert execution.real_initial_value(index, vr["Q_in"], 60.0)
    assert execution.step(20)
    got = np.array(observer.last_real_values(index, [vr[n] for n in OUTPUTS]))
    ref = _fmpy_run(demo, [60.0] * 20)[-1]
    np.testing.assert_allclose(got, ref, rtol=1e-12)
    assert got[1] > 5e4  # dyn/cm2: a real pressure, not a default


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler: the C host and the FMU's loader need one")
    exe = tmp_path_factory.mktemp("host") / "c_host"
    subprocess.run([compiler, "-O2", "-o", str(exe), str(HOSTS / "c_host.c"), f"-I{FMI_HEADERS}", "-ldl"],
                   check=True, capture_output=True, timeout=120)
    return exe


def _clean_env() -> dict[str, str]:
    """The environment of a plain C program: no Python variables, no preloaded libpython."""
    return {k: v for k, v in os.environ.items()
            if not k.startswith("PYTHON") and k not in ("LD_PRELOAD", "VIRTUAL_ENV", "LD_LIBRARY_PATH")}


def _run_c_host(c_host, fmu, tmp_path, inputs, *extra, env=None, exporting_python_gone=False):
    unzipped = tmp_path / "unzipped"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzipped)
    if exporting_python_gone:  # as on another machine: the recorded libpython is not there
        (unzipped / "resources" / "libpython.txt").write_text(str(tmp_path / "gone" / "libpython3.12.so"))
    md = fmpy.read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    (tmp_path / "inputs.txt").write_text("\n".join(repr(q) for q in inputs) + "\n")
    cmd = [str(c_host), str(unzipped), md.coSimulation.modelIdentifier, md.guid, repr(H), str(len(inputs)),
           str(vr["Q_in"]), str(tmp_path / "inputs.txt"), ",".join(str(vr[n]) for n in OUTPUTS), *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env={**_clean_env(), **(env or {})})


def test_c_host_without_python_matches_fmpy(c_host, demo, tmp_path):
    inputs = [80.0 + 60.0 * math.sin(2 * math.pi * k / 40) for k in range(40)]
    out = _run_c_host(c_host, demo, tmp_path, inputs)
    assert out.returncode == 0, out.stderr
    table = np.loadtxt(out.stdout.splitlines())
    np.testing.assert_allclose(table[:, 0], np.arange(41) * H, atol=1e-12)
    np.testing.assert_allclose(table[:, 1:], _fmpy_run(demo, inputs), rtol=1e-12)


def test_c_host_ignores_a_stray_python_environment(c_host, demo, tmp_path):
    """PYTHONHOME and PYTHONPATH of another Python (and a user site) in a C master's environment:
    the FMU still starts the exporting interpreter with its own paths (a PYTHONHOME used to kill
    the host with "Fatal Python error: init_fs_encoding") and gives the same numbers."""
    stray = tmp_path / "stray"
    (stray / "numpy").mkdir(parents=True)
    (stray / "numpy" / "__init__.py").write_text("raise ImportError('the stray numpy')\n")
    inputs = [80.0 + 60.0 * math.sin(2 * math.pi * k / 40) for k in range(10)]
    out = _run_c_host(c_host, demo, tmp_path, inputs,
                      env={"PYTHONHOME": str(tmp_path / "no-python-here"), "PYTHONPATH": str(stray)})
    assert out.returncode == 0, out.stderr
    np.testing.assert_allclose(np.loadtxt(out.stdout.splitlines())[:, 1:], _fmpy_run(demo, inputs), rtol=1e-12)


def test_c_host_reports_a_refused_step(c_host, demo, tmp_path):
    """A NaN input through the C loader: fmi2SetReal returns fmi2Error and the message reaches
    the C master's logger; no crash, no hang."""
    out = _run_c_host(c_host, demo, tmp_path, [70.0, math.nan, 70.0])
    assert out.returncode == 2
    assert "fmi2SetReal" in out.stderr and "Q_in: input nan is not a finite number" in out.stderr


def test_c_host_finds_another_python_when_the_exporting_one_is_gone(c_host, demo, tmp_path):
    """The exporting environment gone: the loader starts the Python named by ROM2FMU_PYTHON, else
    the first python3 on PATH with numpy and scipy, isolated from the host's PYTHONPATH and
    PYTHONHOME; same numbers as fmpy."""
    inputs = [80.0 + 60.0 * math.sin(2 * math.pi * k / 40) for k in range(10)]
    reference = _fmpy_run(demo, inputs)
    python_bin = str(Path(sys.executable).parent)  # a venv with numpy and scipy (python3 in it)
    stray = {"PYTHONHOME": str(tmp_path / "no-python-here"), "PYTHONPATH": str(tmp_path / "nothing")}
    for env in ({"ROM2FMU_PYTHON": sys.executable, "PATH": "/usr/bin:/bin", **stray},
                {"PATH": f"{python_bin}:/usr/bin:/bin", **stray}):
        out = _run_c_host(c_host, demo, tmp_path, inputs, env=env, exporting_python_gone=True)
        assert out.returncode == 0, (env, out.stderr[-3000:])
        np.testing.assert_allclose(np.loadtxt(out.stdout.splitlines())[:, 1:], reference, rtol=1e-12)


def test_c_host_without_numpy_and_scipy_says_what_to_install(c_host, demo, tmp_path):
    """No Python with numpy and scipy anywhere (the exporting one gone, ROM2FMU_PYTHON a Python
    without them, none on PATH): fmi2Instantiate answers NULL, and its message says what each
    candidate lacked and what to install."""
    bare = tmp_path / "bin" / "python3"  # an interpreter that lacks numpy and scipy
    bare.parent.mkdir()
    bare.write_text("#!/bin/sh\nexec /usr/bin/env -i " + sys.executable + " -I -S \"$@\"\n")
    bare.chmod(0o755)
    out = _run_c_host(c_host, demo, tmp_path, [70.0], exporting_python_gone=True,
                      env={"ROM2FMU_PYTHON": str(bare), "PATH": str(tmp_path / "empty")})
    assert out.returncode == 2 and "fmi2Instantiate failed" in out.stderr, out.stderr[-3000:]
    for expected in ("no Python with numpy and scipy for this FMU", "python3 -m pip install numpy scipy",
                     "ROM2FMU_PYTHON=/path/to/python", "its libpython", "is gone",
                     f"ROM2FMU_PYTHON={bare}: lacks numpy (ModuleNotFoundError", "python3 on PATH: cannot run it"):
        assert expected in out.stderr, (expected, out.stderr[-3000:])
