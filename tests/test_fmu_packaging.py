"""A normal (non-editable) install carries fmu_templates/: the wheel holds them inside the
package, and the package installed from that wheel builds FMUs that run."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from testkit.demo_network import demo_network
from rom2fmu.fmu.fmpy_host import inflow_signal, simulate
from rom2fmu.fmu.packaging import carried_sources
from rom2fmu.solver.simulate import run

REPO = Path(__file__).resolve().parents[1]
TEMPLATE_FILES = ("slave_module.py", "fmu_loader.c", "rom2fmu_protocol.h")
OUTPUTS = ["P_INFLOW", "P_RCR_left_iliac", "P_RCR_right_iliac", "Q_RCR_left_iliac", "Q_RCR_right_iliac"]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built from a copy of the source tree (the build would leave build/ and
    *.egg-info in the working tree), without build isolation: no network needed."""
    work = tmp_path_factory.mktemp("wheel")
    src = work / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for folder in ("rom2fmu", "fmu_templates"):
        shutil.copytree(REPO / folder, src / folder, ignore=ignore)
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy2(REPO / name, src / name)
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                           "--no-index", "-q", "-w", str(work / "dist"), str(src)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (path,) = (work / "dist").glob("rom2fmu-*.whl")
    return path


def test_wheel_carries_the_templates_inside_the_package(wheel):
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        for name in TEMPLATE_FILES:
            assert zf.read(f"rom2fmu/fmu_templates/{name}") == (REPO / "fmu_templates" / name).read_bytes()
    assert not any(n.startswith("fmu_templates/") for n in names)  # nothing at the top level
    for rel in carried_sources():  # and what an FMU carries of the solver
        assert f"rom2fmu/{rel.as_posix()}" in names


def test_installed_package_builds_a_working_fmu(wheel, tmp_path):
    """The package unpacked from the wheel (as pip installs it) finds its templates inside
    itself, compiles the loader, and its FMU reproduces the solver to 1e-9 relative."""
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(site)
    fmu = tmp_path / "demo.fmu"
    network = tmp_path / "demo.json"
    demo_network(points_per_cycle=201, cycles=1).to_json(network)
    code = (
        "import json, sys, rom2fmu\n"
        "from rom2fmu.fmu.export import build_fmu\n"
        "from rom2fmu.fmu.packaging import TEMPLATES\n"
        f"built = build_fmu(rom2fmu.load_network({str(network)!r}), {str(fmu)!r})\n"
        "print(json.dumps({'package': rom2fmu.__file__, 'templates': str(TEMPLATES),"
        " 'loader': built.loader_compiled}))\n")
    # the unpacked wheel comes first on sys.path, ahead of the editable install's finder
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                          env={**os.environ, "PYTHONPATH": str(site)}, timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.splitlines()[-1])
    assert Path(report["package"]).is_relative_to(site)
    assert Path(report["templates"]) == site / "rom2fmu" / "fmu_templates"
    assert report["loader"] == ((shutil.which("cc") or shutil.which("gcc")) is not None)

    net = demo_network(points_per_cycle=201, cycles=1)
    net.simulation_parameters.output_all_cycles = True
    sim, t, ys, _ = run(net)
    caps = ["INFLOW", "RCR_left_iliac", "RCR_right_iliac"]
    ref = ys[:, [sim.bc_node(c)[0] for c in caps] + [sim.bc_node(c)[1] for c in caps[1:]]]
    bc = net.boundary_condition("INFLOW")
    result = simulate(fmu, inflow_signal(bc.values["t"], bc.values["Q"], 1), stop_time=t[-1], step=sim.dt,
                      output=OUTPUTS)
    got = np.column_stack([result[name] for name in OUTPUTS])
    assert got.shape == ref.shape == (201, 5)
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=0)
