"""An FMU on another machine: exported from a venv that is then hidden, run in fresh venvs and
from a C host. Creating the venvs installs fmpy, numpy and scipy with pip (a minute or more),
so the test is heavy (``--run-heavy``); tests/test_fmu_hosts.py covers the C host's choice of
Python quickly, by making the recorded libpython disappear.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
import scipy

from rom2fmu.fmu.packaging import FMI_HEADERS

ROOT = Path(__file__).resolve().parents[1]
HOSTS = ROOT / "testkit" / "hosts"
BASE_PYTHON = getattr(sys, "_base_executable", sys.executable)  # the interpreter venvs are made from

_EXPORT = textwrap.dedent("""
    import sys
    from rom2fmu.fmu.export import build_fmu
    from testkit.demo_network import demo_network
    import numpy
    assert numpy.__file__.startswith(sys.prefix), numpy.__file__  # the venv's own copy
    build_fmu(demo_network(points_per_cycle=201, cycles=1), sys.argv[1])
""")

_SIMULATE = textwrap.dedent("""
    import json, sys
    import fmpy
    try:
        result = fmpy.simulate_fmu(sys.argv[1], start_values={"inflow_source": 1}, output=["P_in"])
    except Exception as err:
        print(json.dumps({"error": str(err)}))
    else:
        print(json.dumps({"P_in": result["P_in"].tolist()}))
""")


def _run(command: list[str], **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(command, capture_output=True, text=True, timeout=900, **kwargs)


def _clean_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON") and k != "VIRTUAL_ENV"}
    return {**env, **extra}


def _exporting_venv(folder: Path) -> Path:
    """A venv with its own numpy and scipy (copied in) and the rest of rom2fmu's dependencies
    through a .pth file: hiding it takes numpy and scipy away."""
    _run([BASE_PYTHON, "-m", "venv", "--without-pip", str(folder)]).check_returncode()
    site = Path(_run([str(folder / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
                .stdout.strip())
    ours = Path(sysconfig.get_paths()["purelib"])
    for module in (np, scipy):
        package = Path(module.__file__).parent
        for name in (package.name, f"{package.name}.libs"):
            if (package.parent / name).is_dir():
                shutil.copytree(package.parent / name, site / name, symlinks=True)
    (site / "rom2fmu_deps.pth").write_text(f"import site; site.addsitedir({str(ours)!r})\n")
    return folder / "bin" / "python"


def _host_venv(folder: Path, *packages: str) -> Path:
    _run([BASE_PYTHON, "-m", "venv", str(folder)]).check_returncode()
    python = folder / "bin" / "python"
    proc = _run([str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", *packages],
                env=_clean_env())
    if proc.returncode != 0:
        pytest.skip(f"pip install {' '.join(packages)} failed (no registry?): {proc.stderr[-500:]}")
    return python


def _simulate(python: Path, fmu: Path, tmp_path: Path) -> dict:
    script = tmp_path / "simulate.py"
    script.write_text(_SIMULATE)
    proc = _run([str(python), str(script), str(fmu)], env=_clean_env(), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return {**json.loads(proc.stdout.strip().splitlines()[-1]), "log": proc.stdout + proc.stderr}


@pytest.mark.benchmark_heavy
def test_fmu_runs_after_its_venv_is_gone(tmp_path):
    """Export from a venv; hide it; then a fresh venv with fmpy and numpy only is told what to
    install (and borrows scipy while the exporting venv is back); one with fmpy, numpy and scipy
    runs the FMU, as does a C host given that venv's python (ROM2FMU_PYTHON or PATH) or none."""
    exporting = _exporting_venv(tmp_path / "export-venv")
    fmu = tmp_path / "demo.fmu"
    proc = _run([str(exporting), "-c", _EXPORT, str(fmu)], env=_clean_env(PYTHONPATH=str(ROOT)), cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    reference = np.array(fmpy.simulate_fmu(str(fmu), start_values={"inflow_source": 1}, output=["P_in"])["P_in"])

    host = _host_venv(tmp_path / "host-venv", "fmpy")  # fmpy brings numpy, not scipy
    assert _run([str(host), "-c", "import scipy"]).returncode != 0
    borrowed = _simulate(host, fmu, tmp_path)  # the exporting venv is still there: its scipy
    np.testing.assert_allclose(borrowed["P_in"], reference, rtol=1e-9)

    hidden = tmp_path / "export-venv-hidden"
    (tmp_path / "export-venv").rename(hidden)
    refused = _simulate(host, fmu, tmp_path)
    assert "error" in refused, refused
    assert f"install them: {host} -m pip install numpy scipy" in refused["log"], refused["log"][-3000:]

    proc = _run([str(host), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", "scipy"],
                env=_clean_env())
    assert proc.returncode == 0, proc.stderr[-2000:]
    own = _simulate(host, fmu, tmp_path)
    np.testing.assert_allclose(own["P_in"], reference, rtol=1e-9)

    exe = tmp_path / "c_host"
    _run(["cc", "-O2", "-o", str(exe), str(HOSTS / "c_host.c"), f"-I{FMI_HEADERS}", "-ldl"]).check_returncode()
    unzipped = tmp_path / "unzipped"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzipped)
    md = fmpy.read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    (tmp_path / "inputs.txt").write_text("70.0\n" * 20)
    command = [str(exe), str(unzipped), md.coSimulation.modelIdentifier, md.guid, "0.005", "20", str(vr["Q_in"]),
               str(tmp_path / "inputs.txt"), str(vr["P_in"])]
    stray = {"PYTHONHOME": str(hidden), "PYTHONPATH": str(hidden)}
    rows = {}
    for label, env in (("ROM2FMU_PYTHON", {"ROM2FMU_PYTHON": str(host), "PATH": "/usr/bin:/bin"}),
                       ("PATH", {"PATH": f"{host.parent}:/usr/bin:/bin"}), ("none", {"PATH": str(tmp_path / "no-bin")})):
        proc = _run(command, env={**_clean_env(), **stray, **env})
        if label == "none":
            assert proc.returncode == 2 and "python3 -m pip install numpy scipy" in proc.stderr, proc.stderr[-3000:]
        else:
            assert proc.returncode == 0, (label, proc.stderr[-3000:])
            rows[label] = np.loadtxt(proc.stdout.splitlines())
    np.testing.assert_array_equal(rows["ROM2FMU_PYTHON"], rows["PATH"])
    hidden.rename(tmp_path / "export-venv")  # back in place: the exporting venv's Python, the same numbers
    held = _run(command, env=_clean_env())
    assert held.returncode == 0, held.stderr[-3000:]
    np.testing.assert_allclose(rows["PATH"], np.loadtxt(held.stdout.splitlines()), rtol=1e-9)
