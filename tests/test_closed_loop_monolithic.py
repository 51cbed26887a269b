"""The monolithic coupled FMU (``couple(..., mode="monolithic")``, the default for rom2fmu's own
parts): heart, network and outlet models merged into one network FMU. Run by fmpy for 10 beats
at 1 ms on real patient networks (VMR), the demo surface's network and the built-in
bifurcation, its cap pressures are the monolithic reference run's (the same network solved by
rom2fmu's solver in the test) and physiological."""
from __future__ import annotations

import logging
import json
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

from rom2fmu.closed_loop.compose import closed_loop_network, cosimulation_start
from rom2fmu.closed_loop.heart import HeartParameters
from rom2fmu.closed_loop.reference import run_monolithic
from rom2fmu.errors import InputError
from rom2fmu.fmu.couple import couple
from testkit.demo_network import demo_network
from testkit.outlet_parts import external_outlet_parts
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.heart import build_heart_fmu
from rom2fmu.fmu.monolithic import monolithic_fmu
from rom2fmu.fmu.outlet import rcr_network
from rom2fmu.network.svzerod_json import load_network, network_from_dict
from rom2fmu.physics import MMHG

BEATS = 10
NETWORKS = {"0075_1001": "vmr_0075_1001/0075_1001_standard_0d.json",
            "0104_0001": "vmr_calibrated_0d/0104_0001_optimal_from_0d.json"}


@pytest.fixture(scope="module")
def heart(tmp_path_factory):
    path = tmp_path_factory.mktemp("heart") / "heart.fmu"
    build_heart_fmu(path)
    return path


def _cap_nodes(network) -> dict[str, str]:
    """FMU output name -> the unknown of the reference run at that cap."""
    return {f"network.P_{v.outlet_bc}": f"pressure:{v.name}:{v.outlet_bc}" for v in network.vessels if v.outlet_bc}


def _network(name, shared_data, tmp_path):
    """(source network, its FMU)."""
    if name == "builtin":
        network = demo_network()
    elif name == "demo":
        from rom2fmu.cli import main

        assert main(["demo", "-o", str(tmp_path / "demo.fmu"), "--quiet"]) == 0
        network = network_from_dict(json.loads(zipfile.ZipFile(tmp_path / "demo.fmu").read("resources/network.json")))
        return network, tmp_path / "demo.fmu"
    else:
        network = load_network(shared_data / NETWORKS[name])
    build_fmu(network, tmp_path / "net.fmu")
    return network, tmp_path / "net.fmu"


@pytest.mark.parametrize("name", ["builtin", "demo", "0075_1001", "0104_0001"])
def test_monolithic_loop_fmu_is_the_reference_and_physiological(name, heart, shared_data, tmp_path):
    network, net_fmu = _network(name, shared_data, tmp_path)
    loop = couple(heart, net_fmu, tmp_path / "loop.fmu")  # the default: every part is rom2fmu's
    md = fmpy.read_model_description(str(loop))
    assert not [v for v in md.modelVariables if v.causality == "input"]
    p = HeartParameters()
    t_end = BEATS * p.period
    nodes = _cap_nodes(network)
    result = fmpy.simulate_fmu(str(loop), stop_time=t_end, output_interval=1e-3, output=list(nodes) + ["heart.Q_ao"])
    mono = closed_loop_network(network, p, initial_condition=cosimulation_start(network, p))
    tm, ref = run_monolithic(mono, t_end, 1e-3, list(nodes.values()))
    assert len(result["time"]) == len(tm)
    last = result["time"] > t_end - p.period - 1e-9
    for out, node in nodes.items():
        # the same equations solved at once: the reference's values to round-off
        assert np.max(np.abs(result[out] - ref[node])) / MMHG < 1e-6, out
        P = result[out][last] / MMHG
        assert 90.0 < P.max() < 150.0 and 50.0 < P.min() < 100.0, (out, P.max(), P.min())
    assert 3.5 < result["heart.Q_ao"][last].mean() * 0.06 < 6.0  # cardiac output, L/min


def test_outlet_models_and_tuned_parameters(heart, tmp_path):
    """External outlets closed by outlet FMUs of the network's own RCRs are the network with its
    RCRs; a tuned heart parameter and a new period are the reference with that heart."""
    network = demo_network()
    netx, outlets = external_outlet_parts(network, tmp_path)
    caps = list(outlets)
    loop = couple(heart, netx, tmp_path / "loop.fmu", outlets=outlets)
    names = {v.name for v in fmpy.read_model_description(str(loop)).modelVariables}
    assert {f"network.Q_{caps[0]}", f"{caps[0]}.P_in", f"{caps[0]}.RCR.Rp", "heart.LV.Emax", "heart.period"} <= names
    p = HeartParameters(period=1.0, points_per_cycle=1001, Emax=1.3 * HeartParameters().Emax)
    t_end = 2.0
    result = fmpy.simulate_fmu(str(loop), stop_time=t_end, output_interval=1e-3,
                               start_values={"heart.period": p.period, "heart.LV.Emax": p.Emax},
                               output=[f"{cap}.P_in" for cap in caps] + [f"network.Q_{cap}" for cap in caps])
    mono = closed_loop_network(network, p, initial_condition=cosimulation_start(network, HeartParameters()))
    nodes = {f"{cap}.P_in": f"pressure:{v.name}:{cap}" for v in network.vessels for cap in caps if v.outlet_bc == cap}
    tm, ref = run_monolithic(mono, t_end, 1e-3, list(nodes.values()))
    for out, node in nodes.items():
        assert np.max(np.abs(result[out] - ref[node])) / MMHG < 1e-3, out
    base = run_monolithic(closed_loop_network(network), t_end, 1e-3, list(nodes.values()))[1]
    assert max(np.max(np.abs(ref[n] - base[n])) for n in nodes.values()) / MMHG > 10.0  # the tuning took effect


def test_monolithic_refuses_what_it_cannot_merge(heart, tmp_path):
    build_fmu(demo_network(), tmp_path / "netx.fmu", outlets_external=True)
    with pytest.raises(InputError, match="RCR_left_iliac, RCR_right_iliac are external"):
        monolithic_fmu(heart, tmp_path / "netx.fmu", tmp_path / "loop.fmu")
    (tmp_path / "other.fmu").write_bytes(b"not a zip")
    with pytest.raises(InputError, match="other.fmu: network FMU: not written by rom2fmu"):
        monolithic_fmu(heart, tmp_path / "other.fmu", tmp_path / "loop.fmu")
    with pytest.raises(InputError, match="nowhere is not an outlet"):
        monolithic_fmu(heart, demo_network(), tmp_path / "loop.fmu", outlets={"nowhere": rcr_network()})
    assert not (tmp_path / "loop.fmu").exists()


FMU_CHECK = Path(__file__).resolve().parents[2] / "shared" / "tools" / "fmuCheck.linux64"


def test_coupled_fmu_declares_what_it_does(heart, tmp_path):
    """fmpy's validation, the FMI Compliance Checker at 0.5, 1 and 2.5 ms (the FMU takes any
    step: at 0.5 ms it is the reference run at 0.5 ms), units kept, linux64 binaries only."""
    from fmpy.validation import validate_fmu

    network = demo_network()
    build_fmu(network, tmp_path / "net.fmu")
    loop = couple(heart, tmp_path / "net.fmu", tmp_path / "loop.fmu")
    assert validate_fmu(str(loop)) == []
    names = zipfile.ZipFile(loop).namelist()
    assert {n.split("/")[1] for n in names if n.startswith("binaries/")} == {"linux64"}
    assert not [n for n in names if n.lower().endswith("container.zip")]
    units = {v.name: v.unit for v in fmpy.read_model_description(str(loop)).modelVariables}
    assert units["heart.Q_ao"] == "mL/s" and units["network.P_RCR_left_iliac"] == "dyn/cm2" and units["dt"] == "s"
    if not FMU_CHECK.is_file():
        pytest.skip(f"{FMU_CHECK} is absent")
    p = HeartParameters()
    mono = closed_loop_network(network, p, initial_condition=cosimulation_start(network, p))
    node = "pressure:branch1_seg0:RCR_left_iliac"
    for h in (5e-4, 1e-3, 2.5e-3):
        csv = tmp_path / f"check_{h}.csv"
        run = subprocess.run([str(FMU_CHECK), "-h", repr(h), "-s", "0.8", "-n", "0", "-o", str(csv), str(loop)],
                             capture_output=True, text=True, timeout=600)
        assert run.returncode == 0 and "[ERROR]" not in run.stderr and "[FATAL]" not in run.stderr, run.stderr[-2000:]
        header = csv.read_text().splitlines()[0].replace('"', "").split(",")
        rows = np.loadtxt(csv, delimiter=",", skiprows=1)
        got = rows[:, header.index("network.P_RCR_left_iliac")]
        tm, ref = run_monolithic(mono, 0.8, min(h, 1e-3), [node])
        expected = np.interp(rows[:, 0], tm, ref[node])
        # 0.5 and 1 ms: the reference at that step; 2.5 ms (internal steps of 1, 1, 0.5 ms): within 1 mmHg
        assert np.max(np.abs(got - expected)) / MMHG < (1e-6 if h <= 1e-3 else 1.0), h


def test_auto_mode_couples_a_foreign_part_implicitly(heart, tmp_path, caplog):
    """A part rom2fmu did not write cannot be merged: ``couple`` falls back to the implicit
    coupling FMU (the part can save its state) and warns, naming the part."""
    build_fmu(demo_network(), tmp_path / "net.fmu")
    foreign = tmp_path / "foreign.fmu"
    with zipfile.ZipFile(tmp_path / "net.fmu") as src, zipfile.ZipFile(foreign, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'generationTool="rom2fmu', b'generationTool="another tool')
            dst.writestr(item, data)
    with caplog.at_level(logging.WARNING, logger="rom2fmu"):
        loop = couple(heart, foreign, tmp_path / "loop.fmu")
    assert "foreign.fmu: not written by rom2fmu, so the loop cannot be one network" in caplog.text
    md = fmpy.read_model_description(str(loop))
    assert md.generationTool == "rom2fmu couple" and md.coSimulation.canGetAndSetFMUstate
    assert "implicit (quasi-Newton from saved states)" in md.description
    with pytest.raises(InputError, match="foreign.fmu: network FMU: not written by rom2fmu"):
        couple(heart, foreign, tmp_path / "whole.fmu", mode="monolithic")
