"""Implausible results are never silent: rom2fmu.simulate warns with the number and the cause,
the command line shows it, and --strict makes it an error with nothing written."""
from __future__ import annotations

import logging

import numpy as np
import pytest

import rom2fmu
from rom2fmu.cli import main
from rom2fmu.geometry.idealized import demo_surface


@pytest.fixture(scope="module")
def tree():
    return rom2fmu.build_tree(demo_surface())


@pytest.fixture(scope="module")
def networks(tree, tmp_path_factory):
    """The demo with its inflow sized to the inlet, and with an aorta's 5 L/min ten times over."""
    d = tmp_path_factory.mktemp("nets")
    for name, output in (("sized", None), ("flooded", 50.0)):
        rom2fmu.build_network(tree, default_outlets="RCR", cardiac_output_l_min=output, cycles=2,
                              steps_per_cycle=200).to_json(d / f"{name}.json")
    return d


def test_a_sized_default_model_is_plausible(networks, caplog):
    with caplog.at_level(logging.WARNING, logger="rom2fmu"):
        table = rom2fmu.simulate(networks / "sized.json")
    assert not caplog.records
    p = table.where("branch0_seg0")["pressure_in"] / 1333.22387415
    assert 60.0 < p.mean() < 130.0  # the default outlets are sized for 90 mmHg mean


def test_fifty_litres_a_minute_is_flagged_with_its_numbers(networks, caplog):
    with caplog.at_level(logging.WARNING, logger="rom2fmu"):
        rom2fmu.simulate(networks / "flooded.json")
    text = " ".join(r.getMessage() for r in caplog.records)
    assert "implausible result: mean inlet velocity" in text and "cm/s" in text
    assert "likely cause: the inflow is too large for this inlet" in text


def test_the_cli_warns_and_strict_refuses_writing_nothing(networks, tmp_path, capsys):
    out = tmp_path / "r.csv"
    assert main(["simulate", str(networks / "flooded.json"), "-o", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "rom2fmu: warning: implausible result: mean inlet velocity" in err and "--cardiac-output" in err
    assert out.is_file()
    strict = tmp_path / "strict.csv"
    assert main(["simulate", str(networks / "flooded.json"), "-o", str(strict), "--quiet", "--strict"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rom2fmu: error: implausible result: mean inlet velocity")
    assert err[0].endswith("(--strict: warnings are errors)")
    assert not strict.exists() and not list(tmp_path.glob(".strict.csv*"))


def test_a_mm_model_with_its_own_inflow_file_gets_its_true_flow(shared_data, tmp_path, capsys):
    """SimVascular's idealized bifurcation (mm, legacy .facenames) with its inflow.flow (mm^3/s):
    through the command line with no --units, the unit is inferred once and the flow file read
    in it, so the mean inflow is its true 10.3 mL/s (not 10.3 L/s) and the result is plausible."""
    case = shared_data / "sv_simple_bifurcation"
    net = tmp_path / "net.json"
    assert main([str(case / "bifurcation.vtp"), "--inflow", str(case / "inflow.flow"), "--default-outlets",
                 "-o", str(net), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "units: mm, inferred" in out and "bifurcation.vtp.facenames" in out
    inflow = rom2fmu.load_network(net).boundary_condition("INFLOW").values
    t, q = np.array(inflow["t"]), np.array(inflow["Q"])
    assert np.trapezoid(q, t) / (t[-1] - t[0]) == pytest.approx(10.3214, rel=1e-4)
    assert main(["simulate", str(net), "-o", str(tmp_path / "r.csv"), "--quiet", "--strict"]) == 0


def test_work_past_the_limit_is_refused_before_it_starts(networks, tmp_path, capsys):
    """1e9 cycles of the demo: refused at once with the estimate and the fix (no hour-long run)."""
    net = rom2fmu.load_network(networks / "sized.json")
    net.simulation_parameters.number_of_cardiac_cycles = 10**9
    net.to_json(tmp_path / "long.json")
    assert main(["simulate", str(tmp_path / "long.json"), "-o", str(tmp_path / "r.csv"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "time steps of" in err and "would take about" in err and "or give --force to run it anyway" in err
    assert not (tmp_path / "r.csv").exists()
    with pytest.raises(rom2fmu.InputError, match="segments=100000: must be 1 to 50"):
        rom2fmu.build_network(rom2fmu.build_centerline(demo_surface()), segments=100000)
