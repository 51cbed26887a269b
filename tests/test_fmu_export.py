"""FMU export: interface, model description, names, GUID, self-containment, CLI."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import fmpy
import pytest

from rom2fmu.cli import main
from rom2fmu.errors import InputError
from testkit.demo_network import demo_network
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.fmpy_host import simulate
from rom2fmu.fmu.interface import build_interface
from rom2fmu.fmu.packaging import carried_sources
from fmpy.validation import validate_fmu
from rom2fmu.network.svzerod_json import network_from_dict, network_to_dict
from rom2fmu.solver.simulator import Simulator


@pytest.fixture(scope="module")
def demo_fmu(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("fmu") / "demo.fmu"
    build_fmu(demo_network(points_per_cycle=201, cycles=1), path, source="built-in demo")
    return path


def _model_description(path: Path) -> ET.Element:
    with zipfile.ZipFile(path) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


def test_interface_names_causalities_and_units(demo_fmu):
    md = fmpy.read_model_description(str(demo_fmu))
    by = {v.name: v for v in md.modelVariables}
    assert [v.name for v in md.modelVariables if v.causality == "input"] == ["Q_in"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert outputs == ["P_in", "P_INFLOW", "P_RCR_left_iliac", "Q_RCR_left_iliac", "P_RCR_right_iliac",
                       "Q_RCR_right_iliac"]
    assert by["Q_in"].unit == "mL/s" and by["P_RCR_left_iliac"].unit == "dyn/cm2"
    assert by["RCR_left_iliac.Rp"].unit == "dyn.s/cm5" and by["RCR_left_iliac.C"].unit == "cm5/dyn"
    for key in ("Rp", "C", "Rd", "Pd"):
        assert by[f"RCR_right_iliac.{key}"].variability == "tunable"
    assert by["dt"].variability == "tunable" and by["dt"].unit == "s"
    assert float(by["dt"].start) == pytest.approx(1.0 / 200)
    assert by["Q_init"].variability == "fixed"
    # Q_init defaults to the reference's steady inflow: the plain mean of the table's samples
    q = demo_network(points_per_cycle=201, cycles=1).boundary_condition("INFLOW").values["Q"]
    assert float(by["Q_init"].start) == pytest.approx(sum(q) / len(q), rel=1e-14)
    assert md.unitDefinitions and {u.name for u in md.unitDefinitions} >= {"mL/s", "dyn/cm2", "s"}
    units = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert units["dyn/cm2"].factor == pytest.approx(0.1) and units["dyn/cm2"].kg == 1


def test_model_description_structure_and_flags(demo_fmu):
    assert validate_fmu(str(demo_fmu)) == []
    root = _model_description(demo_fmu)
    cs = root.find("CoSimulation").attrib
    assert cs["canInterpolateInputs"] == "true"  # the loader was compiled (gcc is on CI)
    assert cs["canGetAndSetFMUstate"] == "true" and cs["canSerializeFMUstate"] == "true"
    assert cs["canHandleVariableCommunicationStepSize"] == "true"
    assert cs["needsExecutionTool"] == "false" and cs["providesDirectionalDerivative"] == "false"
    variables = root.find("ModelVariables").findall("ScalarVariable")
    initial = {sv.get("causality"): sv.get("initial") for sv in variables}
    # outputs follow the parameters at initialisation: their start is an approximation
    assert initial == {"input": None, "output": "approx", "parameter": "exact"}
    minimum = {sv.get("name"): sv.find("Real").get("min") for sv in variables}
    assert minimum["RCR_left_iliac.Rp"] == minimum["RCR_left_iliac.C"] == minimum["dt"] == "0.0"
    assert minimum["Q_in"] is None and minimum["RCR_left_iliac.Pd"] is None  # pressures and flows may be negative
    unknowns = root.find("ModelStructure").find("Outputs").findall("Unknown")
    assert len(unknowns) == 6
    assert all(u.get("dependencies") == "" for u in unknowns)  # no direct feedthrough
    initial_unknowns = root.find("ModelStructure").find("InitialUnknowns").findall("Unknown")
    assert [u.get("index") for u in initial_unknowns] == [u.get("index") for u in unknowns]
    assert "built-in demo" in root.get("description") and "rom2fmu" in root.get("generationTool")


def test_output_start_values_are_the_steady_state(demo_fmu):
    md = fmpy.read_model_description(str(demo_fmu))
    start = {v.name: float(v.start) for v in md.modelVariables}
    sim = Simulator(demo_network(points_per_cycle=201, cycles=1))
    sim.initialize()
    p, q = sim.bc_node("RCR_left_iliac")
    assert start["P_RCR_left_iliac"] == sim.y[p] and start["Q_RCR_left_iliac"] == sim.y[q]
    assert start["P_in"] == start["P_INFLOW"] == sim.y[sim.bc_node("INFLOW")[0]]
    # steady: what the mean inflow brings in leaves through the outlets (to the reference's
    # 31 steps of T/10, which leave the vessels' own capacitance a little short of settled)
    assert start["Q_RCR_left_iliac"] + start["Q_RCR_right_iliac"] == pytest.approx(start["Q_init"], rel=1e-5)


def test_guid_and_names_follow_content(tmp_path):
    net = demo_network(points_per_cycle=101, cycles=1)
    a = build_fmu(net, tmp_path / "a.fmu", with_loader=False)
    b = build_fmu(net, tmp_path / "b.fmu", with_loader=False, model_name="a")
    data = network_to_dict(net)
    data["boundary_conditions"][1]["bc_values"]["Rp"] *= 1.01
    c = build_fmu(network_from_dict(data), tmp_path / "c.fmu", with_loader=False, model_name="a")
    assert a.guid == b.guid and a.slave_module == b.slave_module  # same content, same identity
    assert c.guid != a.guid and c.slave_module != a.slave_module and c.package != a.package
    assert not a.loader_compiled
    cs = _model_description(tmp_path / "a.fmu").find("CoSimulation").attrib
    assert cs["canInterpolateInputs"] == "false"  # no loader, no input derivatives: say so


def test_carried_solver_needs_only_numpy_and_scipy(demo_fmu, tmp_path):
    """Run the FMU's slave in an interpreter that sees only its resources, numpy and scipy."""
    with zipfile.ZipFile(demo_fmu) as zf:
        zf.extractall(tmp_path)
    resources = tmp_path / "resources"
    slave = (resources / "slavemodule.txt").read_text()
    shadow = tmp_path / "site"  # numpy and scipy only, nothing else of the venv
    shadow.mkdir()
    site = Path(sysconfig.get_paths()["purelib"])
    for name in os.listdir(site):
        if name.split("-")[0].split(".")[0] in ("numpy", "scipy", "numpy.libs", "scipy.libs"):
            os.symlink(site / name, shadow / name)
    code = f"""
import sys
sys.path[:0] = [{str(resources)!r}, {str(shadow)!r}]
import {slave} as m
s = m.Rom2fmuNetworkSlave(instance_name="x", resources={str(resources)!r})
s.setup_experiment(0.0); s.enter_initialization_mode(); s.exit_initialization_mode()
assert s.do_step(0.0, 0.005)
for banned in ("rom2fmu", "vtk", "vmtk", "pandas", "fmpy"):
    assert not any(k == banned or k.startswith(banned + ".") for k in sys.modules), banned
print(s.get_real([2])[0])
"""
    out = subprocess.run([sys.executable, "-S", "-I", "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert float(out.stdout) > 1e4  # an inlet pressure in dyn/cm2


def test_carried_sources_list():
    carried = {p.as_posix() for p in carried_sources()}
    assert {"errors.py", "network/model.py", "network/svzerod_json.py", "solver/simulator.py"} <= carried
    assert not any(p.startswith("geometry/") or p.startswith("fmu/") for p in carried)


def test_inlet_pressure_and_external_outlets_interfaces():
    net = demo_network(points_per_cycle=101, cycles=1)
    ip = build_interface(net, inlet_pressure=True)
    assert [v.name for v in ip.of_causality("input")] == ["P_in"]
    assert "Q_in" in [v.name for v in ip.of_causality("output")]
    assert ip.network.boundary_condition("INFLOW").type == "PRESSURE"
    assert net.boundary_condition("INFLOW").type == "FLOW"  # the source network is untouched
    ext = build_interface(net, outlets_external=True)
    assert [v.name for v in ext.of_causality("input")] == ["Q_in", "P_RCR_left_iliac", "P_RCR_right_iliac"]
    assert [v.name for v in ext.of_causality("output")] == ["P_in", "P_INFLOW", "Q_RCR_left_iliac",
                                                             "Q_RCR_right_iliac"]
    assert not [v for v in ext.of_causality("parameter") if v.name.startswith("RCR_")]


def test_network_without_flow_inlet_is_refused():
    data = network_to_dict(demo_network(points_per_cycle=101, cycles=1))
    data["boundary_conditions"][0] = {"bc_name": "INFLOW", "bc_type": "RESISTANCE",
                                      "bc_values": {"R": 100.0, "Pd": 0.0}}
    with pytest.raises(InputError, match="net.json: boundary_conditions: the FMU needs exactly one inlet"):
        build_interface(network_from_dict(data), source="net.json")


def test_cli_build_info_and_bad_suffix(tmp_path, capsys):
    net_json = tmp_path / "net.json"
    net_json.write_text(json.dumps(network_to_dict(demo_network(points_per_cycle=101, cycles=1))))
    assert main(["build", str(net_json), "-o", str(tmp_path / "net.fmu"), "--quiet"]) == 0
    assert validate_fmu(str(tmp_path / "net.fmu")) == []
    capsys.readouterr()
    assert main(["info", str(tmp_path / "net.fmu")]) == 0
    text = capsys.readouterr().out
    assert "Q_in" in text and "P_RCR_left_iliac" in text and "RCR_right_iliac.Rd" in text and "mL/s" in text
    assert main(["info", str(net_json)]) == 0  # a network: its size and the solver that runs it
    assert "3 vessels, 1 junctions, 3 boundary conditions" in capsys.readouterr().out
    (tmp_path / "fake.fmu").write_text("{}")
    assert main(["info", str(tmp_path / "fake.fmu")]) == 2
    assert "not a readable FMU" in capsys.readouterr().err
    assert main(["build", str(net_json), "-o", str(tmp_path / "ext.fmu"), "--outlets", "external",
                 "--inlet-pressure", "--quiet"]) == 0
    md = fmpy.read_model_description(str(tmp_path / "ext.fmu"))
    assert [v.name for v in md.modelVariables if v.causality == "input"] == [
        "P_in", "P_RCR_left_iliac", "P_RCR_right_iliac"]


def test_cli_demo_builds_the_builtin_geometry(tmp_path):
    """`rom2fmu demo`: the built-in stenosed bifurcation through the whole surface pipeline; the
    FMU validates, names the caps by face, and its stenosed daughter carries less flow."""
    out = tmp_path / "demo.fmu"
    assert main(["demo", "-o", str(out), "--quiet"]) == 0
    assert validate_fmu(str(out)) == []
    assert not list(tmp_path.glob(".*part"))  # atomic: no temporary left behind
    md = fmpy.read_model_description(str(out))
    names = {v.name for v in md.modelVariables}
    assert {"Q_in", "P_inlet", "P_outlet_1", "Q_outlet_1", "P_outlet_2", "Q_outlet_2", "outlet_1.Rp"} <= names
    result = simulate(out, None, stop_time=1.0, step=float(md.defaultExperiment.stepSize) * 10,
                      output=["Q_outlet_1", "Q_outlet_2"])
    assert 0.5 < result["Q_outlet_1"][-1] / result["Q_outlet_2"][-1] < 1.0


def test_surface_to_fmu_names_caps_by_face(shared_data, tmp_path):
    """`rom2fmu SURFACE ... -o net.fmu` on SimVascular's demo aorta: caps named by their faces,
    the inlet included; the FMU validates and its outlet parameters are the rcrt.dat values."""
    d = shared_data / "sv_demo_aorta_iliac"
    out = tmp_path / "aorta.fmu"
    assert main([str(d / "model_surface.vtp"), "--faces", str(d / "Models_demo.mdl"), "--inlet", "cap_aorta",
                 "--inflow", str(d / "inflow.flow"), "--rcrt", str(d / "rcrt.dat"), "--resistance",
                 str(d / "resistance.dat"), "-o", str(out), "--quiet"]) == 0
    assert validate_fmu(str(out)) == []
    md = fmpy.read_model_description(str(out))
    by = {v.name: v for v in md.modelVariables}
    assert {"P_cap_aorta", "P_in", "P_cap_right_iliac", "Q_cap_right_iliac", "P_cap_aorta_2",
            "Q_cap_aorta_2"} <= set(by)
    assert float(by["cap_right_iliac.Rp"].start) == 90.0 and float(by["cap_right_iliac.Rd"].start) == 1200.0
    assert float(by["cap_aorta_2.R"].start) == 10.0
    assert "model_surface.vtp" in md.description
