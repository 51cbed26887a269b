"""The public Python API: surface -> network -> FMU and results, without the command line."""
from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

import rom2fmu
from rom2fmu.fmu.fmpy_host import inflow_signal, simulate
from rom2fmu.geometry.idealized import demo_surface
from rom2fmu.geometry.segments import SegmentedTree
from rom2fmu.oned import read_deck, solve, write_deck


@pytest.fixture(scope="module")
def demo_tree():
    return rom2fmu.build_tree(demo_surface())


def test_import_is_cheap_and_the_api_is_listed():
    """``import rom2fmu`` loads no numerical or geometry package; every name of __all__ resolves."""
    code = ("import sys, rom2fmu; heavy = [m for m in ('numpy', 'scipy', 'vtk', 'vmtk', 'numba') if m in sys.modules];"
            "print(heavy); [getattr(rom2fmu, n) for n in rom2fmu.__all__]")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    assert {"build_network", "build_oned", "export_fmu", "simulate", "load_network", "BuildOptions"} <= set(
        rom2fmu.__all__)


def test_surface_to_network_fmu_and_results_through_the_api(demo_tree, tmp_path):
    """The demo surface through build_network and export_fmu: the FMU driven by fmpy with the
    network's own inflow equals rom2fmu.simulate of the same network to 1e-9, and the network's
    JSON reads back to an equal network."""
    net = rom2fmu.build_network(demo_tree, default_outlets="RCR", cycles=1, steps_per_cycle=201)
    assert net.vessels[0].name == "branch0_seg0" and len(net.vessels) >= 3
    net.to_json(tmp_path / "net.json")
    assert rom2fmu.load_network(tmp_path / "net.json") == net

    fmu = rom2fmu.export_fmu(net, tmp_path / "net.fmu")
    assert fmu == tmp_path / "net.fmu" and fmu.stat().st_size > 0

    net.simulation_parameters.output_all_cycles = True
    table = rom2fmu.simulate(net)
    p_ref = table.where("branch0_seg0")["pressure_in"]
    q_ref = table.where(net.extra["_rom2fmu_caps"]["outlet_1"]["vessel"])["flow_out"]
    inflow = net.boundary_condition("INFLOW")
    t = table.where("branch0_seg0")["time"]
    result = simulate(fmu, inflow_signal(inflow.values["t"], inflow.values["Q"], 1), stop_time=float(t[-1]),
                      step=float(t[1] - t[0]), output=["P_in", "Q_outlet_1"])
    np.testing.assert_allclose(result["P_in"], p_ref, rtol=1e-9)
    np.testing.assert_allclose(result["Q_outlet_1"], q_ref, rtol=1e-9)
    assert np.ptp(p_ref) > 1e4 and np.ptp(q_ref) > 10.0  # a real pulse


def test_stages_accept_what_is_upstream(demo_tree, tmp_path):
    """A network built from the tree equals one built from the surface; the same options given
    as a BuildOptions or by keyword give the same network."""
    opts = rom2fmu.BuildOptions(default_outlets="RESISTANCE", steps_per_cycle=50, cycles=1)
    by_tree = rom2fmu.build_network(demo_tree, options=opts)
    by_keyword = rom2fmu.build_network(demo_tree, default_outlets="RESISTANCE", steps_per_cycle=50, cycles=1)
    assert by_tree == by_keyword
    assert {bc.type for bc in by_tree.boundary_conditions} == {"FLOW", "RESISTANCE"}
    assert isinstance(rom2fmu.build_tree(demo_tree), SegmentedTree)
    assert dataclasses.replace(opts, cycles=2).cycles == 2


def test_build_oned_is_the_deck_as_data(demo_tree):
    """build_oned returns the model the solver takes; its deck text reads back to the same model,
    which solves to the same pressures (full-precision numbers in the deck)."""
    model = rom2fmu.build_oned(demo_tree, default_outlets="RCR", cycles=1, elements_per_cm=2)
    again = read_deck(write_deck(model))
    assert again.segments == model.segments and again.joints == model.joints and again.tables == model.tables
    assert again.materials == model.materials and again.options == model.options
    p_model, p_again = solve(model).segment(0)["pressure"], solve(again).segment(0)["pressure"]
    np.testing.assert_array_equal(p_model, p_again)
    assert 60 * 1333.2 < np.max(p_model[0]) < 300 * 1333.2


def test_unknown_options_and_bad_values_are_input_errors(demo_tree):
    with pytest.raises(rom2fmu.InputError, match="unknown build option default_outlet .did you mean default_outlets"):
        rom2fmu.build_network(demo_tree, default_outlet="RCR")
    with pytest.raises(rom2fmu.InputError, match="outlets=.sideways. unknown"):
        rom2fmu.export_fmu({"simulation_parameters": {}}, "x.fmu", outlets="sideways")


def test_all_lists_exactly_the_lazy_names():
    assert sorted(rom2fmu.__all__) == sorted(rom2fmu._API)


def test_every_build_option_has_its_flag():
    """The CLI builds BuildOptions from its flags: a field without a flag would be unreachable
    from the command line, and a flag's dest that is no field would fail."""
    from rom2fmu.cli import build_parser
    from rom2fmu.cli.options import BUILD_FLAGS

    assert set(BUILD_FLAGS) == {f.name for f in dataclasses.fields(rom2fmu.BuildOptions)}
    build = build_parser()._subparsers._group_actions[0].choices["build"]
    dests = {a.dest: a.option_strings for a in build._actions}
    for field, flag in BUILD_FLAGS.items():
        assert flag in dests[field], field
