"""A master's defaults give the right answer: the default experiment runs at the model's own
step, and an input file without derivatives stays within 1 % (inputs are extrapolated from their
last two communication points unless ``input_extrapolation`` is 0)."""
from __future__ import annotations

import subprocess
import sys

import fmpy
import fmpy.util
import numpy as np
import pytest

from rom2fmu.fmu.export import MASTER_MAX_STEPS, build_fmu
from rom2fmu.network.svzerod_json import load_network, network_from_dict
from testkit.trees import binary_tree
from rom2fmu.solver.simulate import run


def _narrow_bifurcation():
    """Carotid-like: a 0.25 cm root, two short branches, 1 ms steps, three cycles."""
    return network_from_dict(binary_tree(2, root_radius=0.25, mean_flow=6.0, pts_per_cycle=1000, cycles=3))


def _input_file(network) -> np.ndarray:
    """The network's inflow table over all its cycles, as a CSV input file gives it to fmpy."""
    bc = network.boundary_condition("INFLOW")
    t, q = np.asarray(bc.values["t"], float), np.asarray(bc.values["Q"], float)
    cycles, period = network.simulation_parameters.number_of_cardiac_cycles, t[-1] - t[0]
    signal = np.zeros(cycles * (len(t) - 1) + 1, dtype=[("time", float), ("Q_in", float)])
    signal["time"] = np.concatenate([t[:-1] + k * period for k in range(cycles)] + [[t[-1] + (cycles - 1) * period]])
    signal["Q_in"] = np.concatenate([q[:-1]] * cycles + [[q[-1]]])
    return signal


@pytest.mark.parametrize("case", ["narrow", "0104_0001"])
def test_fmpy_defaults_with_an_input_file_match_the_solver(case, shared_data, tmp_path):
    """An FMU exported with the defaults, ``fmpy simulate net.fmu --input-file in.csv`` with everything
    else at fmpy's defaults (no input derivatives, its step from the default experiment): P_in
    within 1 % of its range of the solver's run over the default experiment; holding the input
    instead (``input_extrapolation`` 0) is several times off (with 16 ms steps from the former
    8-cycle default experiment: 56 % on 0104)."""
    net = _narrow_bifurcation() if case == "narrow" else load_network(
        shared_data / "vmr_calibrated_0d" / f"{case}_optimal_from_0d.json")
    path = tmp_path / "net.fmu"
    build_fmu(net, path)
    experiment = fmpy.read_model_description(str(path)).defaultExperiment
    net.simulation_parameters.output_all_cycles = True
    sim, t, ys, _ = run(net)
    assert float(experiment.stepSize) == pytest.approx(sim.dt, rel=1e-12)
    assert float(experiment.stopTime) <= MASTER_MAX_STEPS * sim.dt * (1 + 1e-9)  # fmpy keeps that step
    keep = t <= float(experiment.stopTime) + 1e-9
    reference = ys[keep, sim.bc_node("INFLOW")[0]]
    inflow = tmp_path / "in.csv"
    np.savetxt(inflow, _input_file(net).tolist(), delimiter=",", header="time,Q_in", comments="", fmt="%.17g")
    errors = {}
    for extrapolate in ("default", "0"):
        out = tmp_path / f"out_{extrapolate}.csv"
        # the command a user types: fmpy simulate net.fmu --input-file in.csv --output-file out.csv
        command = [sys.executable, "-m", "fmpy", "simulate", str(path), "--input-file", str(inflow),
                   "--output-file", str(out), "--output-variables", "P_in"]
        if extrapolate != "default":
            command += ["--start-values", "input_extrapolation", extrapolate]
        subprocess.run(command, check=True, capture_output=True, timeout=300)
        result = fmpy.util.read_csv(str(out))
        assert result["time"][1] - result["time"][0] == pytest.approx(sim.dt, rel=1e-9)
        p_in = np.interp(t[keep], result["time"], result["P_in"])
        errors[extrapolate] = np.abs(p_in - reference).max() / np.ptp(reference)
    assert errors["default"] < 0.01, errors
    assert errors["0"] > 3 * errors["default"], errors


def test_inflow_source_builtin_runs_the_source_inflow_alone(tmp_path):
    """``fmpy simulate net.fmu --start-values inflow_source 1``, no input at all: the physiological
    cycle of the source's own inflow table, equal to ``rom2fmu simulate`` over the default
    experiment; with the default (inflow_source 0) the input is held at its start: a flat line.
    ``rom2fmu info`` shows both commands."""
    from testkit.demo_network import demo_network
    from rom2fmu.fmu.inspect import describe_fmu

    net = demo_network(points_per_cycle=201, cycles=2)
    path = tmp_path / "net.fmu"
    build_fmu(net, path)
    net.simulation_parameters.output_all_cycles = True
    sim, t, ys, _ = run(net)
    own = fmpy.simulate_fmu(str(path), start_values={"inflow_source": 1}, output=["P_in", "Q_RCR_left_iliac"])
    np.testing.assert_allclose(own["time"], t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(own["P_in"], ys[:, sim.bc_node("INFLOW")[0]], rtol=1e-9)
    np.testing.assert_allclose(own["Q_RCR_left_iliac"], ys[:, sim.bc_node("RCR_left_iliac")[1]], rtol=1e-9)
    held = fmpy.simulate_fmu(str(path), output=["P_in"])
    assert np.ptp(held["P_in"]) < 1e-4 * np.ptp(own["P_in"])
    text = describe_fmu(path)
    assert "fmpy simulate net.fmu --start-values inflow_source 1 --show-plot" in text
    assert "fmpy simulate net.fmu --input-file in.csv --output-file out.csv --show-plot" in text


def test_extrapolated_inputs_replay_bit_identically_from_a_saved_state(tmp_path):
    """Inputs set without derivatives (extrapolated by default): a replay from a saved state is
    bit-identical in the same instance and, through serialized bytes, in another one (the last
    communication point is part of the state); holding them gives other numbers."""
    from rom2fmu.fmu.fmpy_host import open_slave
    from testkit.demo_network import demo_network

    path = tmp_path / "net.fmu"
    build_fmu(demo_network(points_per_cycle=201, cycles=1), path)
    q = [80.0 + 40.0 * np.sin(k / 3.0) for k in range(40)]

    def steps(s, k0, k1):
        rows = []
        for k in range(k0, k1):
            s.set(Q_in=q[k])
            s.fmu.doStep(k * 0.005, 0.005)
            rows.append(s.get(["P_in"]))
        return np.array(rows)

    a = open_slave(path, instance_name="a")
    a.initialize()
    steps(a, 0, 20)
    saved = a.fmu.getFMUstate()
    first = steps(a, 20, 40)
    a.fmu.setFMUstate(saved)
    assert np.array_equal(steps(a, 20, 40), first)
    serialized = a.fmu.serializeFMUstate(saved)
    a.fmu.freeFMUstate(saved)
    a.free()
    b = open_slave(path, instance_name="b")
    b.initialize()
    restored = b.fmu.deSerializeFMUstate(serialized)
    b.fmu.setFMUstate(restored)
    b.fmu.freeFMUstate(restored)
    assert np.array_equal(steps(b, 20, 40), first)
    b.free()
    held = open_slave(path, instance_name="held")
    held.set(input_extrapolation=0.0)
    held.initialize()
    assert np.abs(steps(held, 0, 40)[20:] - first).max() > 1e-3 * np.ptp(first)
    held.free()
