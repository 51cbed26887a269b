"""The network FMU under fmpy: equals the solver, instances, state, tuning, misuse."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from testkit.demo_network import demo_network
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.fmpy_host import inflow_signal, input_signal, open_slave, simulate
from rom2fmu.network.svzerod_json import load_network, network_from_dict, network_to_dict
from rom2fmu.solver.simulate import run
from rom2fmu.solver.simulator import Simulator

CAPS = ["INFLOW", "RCR_left_iliac", "RCR_right_iliac"]
OUTPUTS = ["P_INFLOW", "P_RCR_left_iliac", "P_RCR_right_iliac", "Q_RCR_left_iliac", "Q_RCR_right_iliac"]


def demo_variant(points: int = 201, cycles: int = 1, **changes: float):
    data = network_to_dict(demo_network(points_per_cycle=points, cycles=cycles))
    for bc in data["boundary_conditions"]:
        for key, value in changes.items():
            if key in bc["bc_values"]:
                bc["bc_values"][key] = value
    return network_from_dict(data)


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    path = tmp_path_factory.mktemp("fmu") / "demo.fmu"
    build_fmu(demo_variant(), path)
    return path


def reference_columns(sim: Simulator, ys: np.ndarray) -> np.ndarray:
    cols = [sim.bc_node(c)[0] for c in CAPS] + [sim.bc_node(c)[1] for c in CAPS[1:]]
    return ys[:, cols]


def held_mean_inflow(net, n: int, **parameters: float) -> np.ndarray:
    """The outputs' columns of the solver itself over n internal steps from the steady state,
    with the inflow held at its table's mean (an FMU input left at its start value) and the
    outlet parameters ``{"bc.key": value}`` set first."""
    sim = Simulator(net)
    for name, value in parameters.items():
        sim.set_parameter(*name.split("."), value)
    q = net.boundary_condition("INFLOW").values["Q"]
    sim.set_input("INFLOW", sum(q) / len(q))
    sim.initialize()
    rows = [sim.y.copy()]
    for _ in range(n):
        sim.step()
        rows.append(sim.y.copy())
    return reference_columns(sim, np.array(rows))


def run_slave(slave, n: int, h: float, q_table=None) -> np.ndarray:
    """n steps of h; the input from ``q_table`` (value, slope) per step, else held at its start."""
    rows = [slave.get(OUTPUTS)]
    for k in range(n):
        if q_table is not None:
            slave.set(Q_in=q_table[k][0])
            slave.set_derivative("Q_in", q_table[k][1])
        slave.fmu.doStep(k * h, h)
        rows.append(slave.get(OUTPUTS))
    return np.array(rows)


def test_fmpy_simulate_equals_rom2fmu_simulate(demo):
    """fmpy.simulate_fmu with the inflow as input (derivatives set, communication step = internal
    step) reproduces the project's solver run of the same network to 1e-9 relative."""
    net = demo_variant()
    net.simulation_parameters.output_all_cycles = True
    sim, t, ys, _ = run(net)
    ref = reference_columns(sim, ys)
    bc = net.boundary_condition("INFLOW")
    result = simulate(demo, inflow_signal(bc.values["t"], bc.values["Q"], 1), stop_time=t[-1], step=sim.dt,
                      output=OUTPUTS)
    got = np.column_stack([result[name] for name in OUTPUTS])
    assert got.shape == ref.shape == (201, 5)
    np.testing.assert_allclose(result["time"], t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=0)
    assert np.ptp(got[:, 0]) > 1e4  # a real pulse, not a constant


def test_svzerodsolver_case_through_the_fmu(shared_data, tmp_path):
    """svZeroDSolver's pulsatileFlow_R_RCR case, unchanged (its inflow samples lie on the step
    grid), through the FMU: equals the project's solver to 1e-9 and svZeroDSolver's own result to
    the reference's tolerance 1e-7 (1 + |y|), over all ten cycles."""
    case = shared_data / "svzerod_cases" / "pulsatileFlow_R_RCR.json"
    net = load_network(case)
    build_fmu(net, tmp_path / "case.fmu", source=case.name)
    sim, t, ys, _ = run(net)
    bc = net.boundary_condition("INFLOW")
    cycles = net.simulation_parameters.number_of_cardiac_cycles
    result = simulate(tmp_path / "case.fmu", inflow_signal(bc.values["t"], bc.values["Q"], cycles),
                      stop_time=t[-1], step=sim.dt, output=["P_INFLOW", "P_OUT", "Q_OUT"])
    p_in, q_out = sim.bc_node("INFLOW")[0], sim.bc_node("OUT")[1]
    np.testing.assert_allclose(result["P_INFLOW"], ys[:, p_in], rtol=1e-9)
    np.testing.assert_allclose(result["Q_OUT"], ys[:, q_out], rtol=1e-9)
    peer = pd.DataFrame(json.loads((shared_data / "svzerod_cases" / "results" /
                                    "result_pulsatileFlow_R_RCR.json").read_text()))
    assert len(peer) == len(result)
    for ours, theirs in ((result["P_INFLOW"], peer["pressure_in"]), (result["P_OUT"], peer["pressure_out"]),
                         (result["Q_OUT"], peer["flow_out"])):
        assert np.all(np.abs(ours - theirs.to_numpy()) <= 1e-7 * (1 + np.abs(theirs.to_numpy())))


@pytest.fixture(scope="module")
def flow_run(demo):
    """The flow-driven demo over 120 steps: times, outputs by name."""
    bc = demo_variant().boundary_condition("INFLOW")
    result = simulate(demo, inflow_signal(bc.values["t"], bc.values["Q"], 1), stop_time=0.6, step=0.005,
                      output=["P_in"] + OUTPUTS)
    return result


def test_pressure_inlet_fmu_recovers_the_inflow(flow_run, tmp_path):
    """--inlet-pressure: driven by the inlet pressure the flow FMU computed, the pressure FMU
    gives back the inflow (and the same outlet pressures)."""
    path = tmp_path / "pressure.fmu"
    build_fmu(demo_variant(), path, inlet_pressure=True)
    t = flow_run["time"]
    result = simulate(path, input_signal(t, {"P_in": flow_run["P_in"]}), stop_time=t[-1], step=0.005,
                      output=["Q_in", "P_RCR_left_iliac"])
    bc = demo_variant().boundary_condition("INFLOW")
    q_table = np.interp(t, bc.values["t"], bc.values["Q"])
    # the steady starts differ a little (pressure- vs flow-driven), then the runs coincide
    assert np.max(np.abs(result["Q_in"][10:] - q_table[10:])) < 1e-3 * np.max(q_table)
    np.testing.assert_allclose(result["P_RCR_left_iliac"][10:], flow_run["P_RCR_left_iliac"][10:], rtol=1e-5)


def test_external_outlets_closed_by_the_master_reproduce_the_internal_rcr(tmp_path):
    """--outlets external: a master closes each port with the same RCR (implicit Euler on Pc,
    P = Pc + Rp Q, Jacobi coupling at 5 ms); by the third cycle the outlet pressure follows the
    FMU with internal RCRs within 1.5 % of the pulse pressure (co-simulation error)."""
    net = demo_variant(cycles=3)
    inner, ports = tmp_path / "inner.fmu", tmp_path / "ports.fmu"
    build_fmu(net, inner)
    build_fmu(net, ports, outlets_external=True)
    bc = net.boundary_condition("INFLOW")
    tq, qq = np.array(bc.values["t"]), np.array(bc.values["Q"])
    h, n = 0.005, 600
    internal = simulate(inner, inflow_signal(tq, qq, 3), stop_time=n * h, step=h,
                        output=["P_RCR_left_iliac"])["P_RCR_left_iliac"][1:]
    rcr = net.boundary_condition("RCR_left_iliac").values
    caps = ["Q_RCR_left_iliac", "Q_RCR_right_iliac"]
    s = open_slave(ports)
    s.initialize()
    q = s.get(caps)
    pc = internal[0] - rcr["Rp"] * q  # the distal capacitor's steady pressure
    coupled = []
    for k in range(n):
        p = pc + rcr["Rp"] * q
        q0, q1 = np.interp(k * h % 1.0, tq, qq), np.interp((k * h % 1.0) + h, tq, qq)
        s.set(Q_in=q0, P_RCR_left_iliac=p[0], P_RCR_right_iliac=p[1])
        s.set_derivative("Q_in", (q1 - q0) / h)
        s.fmu.doStep(k * h, h)
        q = s.get(caps)
        pc = (pc + h * q / rcr["C"]) / (1.0 + h / (rcr["Rd"] * rcr["C"]))
        coupled.append(pc[0] + rcr["Rp"] * q[0])
    s.free()
    last = slice(400, 600)
    pulse = np.ptp(internal[last])
    assert pulse > 5e4
    assert np.max(np.abs(np.array(coupled)[last] - internal[last])) < 0.015 * pulse


def test_tunable_parameter_and_time_step_match_the_solver(demo):
    s = open_slave(demo)
    s.set(input_extrapolation=0.0)  # inputs held over each step, as the solver's reference holds them
    s.initialize()
    s.set(dt=0.002)
    got = []
    for k in range(25):  # 3 ms communication steps over a 2 ms internal step: sub-steps
        if k == 10:
            s.set(**{"RCR_right_iliac.Rp": 900.0})
        s.set(Q_in=70.0 + k)
        s.fmu.doStep(k * 0.003, 0.003)
        got.append(s.get(OUTPUTS))
    s.free()
    sim = Simulator(demo_variant(), dt=0.002)
    q = demo_variant().boundary_condition("INFLOW").values["Q"]
    sim.set_input("INFLOW", sum(q) / len(q))
    sim.initialize()
    rows = []
    for k in range(25):
        if k == 10:
            sim.set_parameter("RCR_right_iliac", "Rp", 900.0)
        sim.set_input("INFLOW", 70.0 + k)
        sim.advance_to((k + 1) * 0.003)
        rows.append(sim.y.copy())
    np.testing.assert_allclose(np.array(got), reference_columns(sim, np.array(rows)), rtol=1e-9)


def test_q_init_sets_the_steady_start(demo):
    s = open_slave(demo)
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.set(Q_init=50.0)
    s.fmu.exitInitializationMode()
    got = s.get(OUTPUTS)
    s.free()
    assert got[3] + got[4] == pytest.approx(50.0, rel=1e-5)
    sim = Simulator(demo_variant())
    sim.set_input("INFLOW", 50.0)
    sim.initialize()
    np.testing.assert_allclose(got, reference_columns(sim, sim.y[None, :])[0], rtol=1e-13)


@pytest.mark.parametrize("case", ["0104_0001", "0140_2001", "0080_0001"])
def test_calibrated_vmr_networks_through_the_fmu(shared_data, tmp_path, case):
    """SimVascular's calibrated VMR networks (18, 40 and 215 vessels) as FMUs: 30 steps with
    the inflow held at its first table value equal the solver driven the same way."""
    net = load_network(shared_data / "vmr_calibrated_0d" / f"{case}_optimal_from_0d.json")
    path = tmp_path / f"{case}.fmu"
    build_fmu(net, path, source=case)
    s = open_slave(path)
    q0 = float(net.boundary_condition("INFLOW").values["Q"][0])
    s.initialize()
    s.set(Q_in=q0)
    outlets = [v.outlet_bc for v in net.vessels if v.outlet_bc]
    names = [f"P_{outlets[0]}", f"Q_{outlets[-1]}", "P_in"]
    sim = Simulator(net)
    q = net.boundary_condition("INFLOW").values["Q"]
    sim.set_input("INFLOW", sum(q) / len(q))
    sim.initialize()
    sim.set_input("INFLOW", q0)
    for k in range(30):
        s.fmu.doStep(k * sim.dt, sim.dt)
        sim.step()
    got = s.get(names)
    s.free()
    ref = [sim.y[sim.bc_node(outlets[0])[0]], sim.y[sim.bc_node(outlets[-1])[1]], sim.y[sim.bc_node("INFLOW")[0]]]
    np.testing.assert_allclose(got, ref, rtol=1e-9)


def test_parameter_set_before_initialisation_shapes_the_steady_start(demo):
    s = open_slave(demo)
    s.initialize(**{"RCR_left_iliac.Rd": 4000.0})
    got = run_slave(s, 5, 0.005)
    s.free()
    np.testing.assert_allclose(got, held_mean_inflow(demo_variant(), 5, **{"RCR_left_iliac.Rd": 4000.0}), rtol=1e-12)
    assert got[0, 3] < got[0, 4]  # the higher distal resistance takes less of the steady flow


@pytest.mark.parametrize("ratio", [0.4, 2.5])
def test_communication_steps_finer_or_coarser_than_the_internal_one(demo, ratio, monkeypatch):
    """A master stepping at 0.4 or 2.5 internal steps: the FMU takes full internal steps and
    one shorter step to land on each communication point (the communication step less the
    full steps: the same step size at every doStep), as the solver does advancing to the
    same times with the same inflow ramps."""
    monkeypatch.setenv("ROM2FMU_SOLVER", "numpy")
    net = demo_variant()
    sim = Simulator(net)
    h, n = ratio * sim.dt, 40
    q_table = [(60.0 + 40.0 * np.sin(k / 5.0), 40.0 / (5.0 * h) * np.cos(k / 5.0)) for k in range(n)]
    q = net.boundary_condition("INFLOW").values["Q"]
    sim.set_input("INFLOW", sum(q) / len(q))  # the steady start at the FMU's start value of Q_in
    sim.initialize()
    rows = [sim.y.copy()]
    for k in range(n):
        sim.set_input("INFLOW", *q_table[k])
        sim.advance_to((k + 1) * h)
        rows.append(sim.y.copy())
    reference = reference_columns(sim, np.array(rows))
    slave = open_slave(demo)
    slave.initialize()
    got = run_slave(slave, n, h, q_table)
    slave.free()
    assert np.ptp(got[:, 0]) > 1e3  # the pressure follows the inflow
    assert np.max(np.abs(got - reference) / (1.0 + np.abs(reference))) <= 1e-10


@pytest.mark.parametrize("master_clock", ["k h", "sum of h"])
def test_a_long_run_at_the_internal_step_takes_only_full_steps(tmp_path, monkeypatch, master_clock):
    """12,000 doSteps at the internal step, the master's time on fmpy's grid (t = k h) or a sum
    of h (as masters that add their step do): the FMU lands its clock on each communication
    point, so it takes exactly one full step per doStep. Before, the solver added up its own dt,
    which parted from the master's time by more than the step tolerance after about 10,000
    steps: the FMU then took steps of 1e-12 s every few doSteps, which moved the outputs (1e-2 on
    a stenosed tree) or failed Newton (here: a discard at t = 9.8 s). The outputs equal the
    solver's own steps to 1e-10."""
    monkeypatch.setenv("ROM2FMU_SOLVER", "numpy")
    net = demo_variant(points=1001)  # dt 1 ms
    build_fmu(net, tmp_path / "demo_1ms.fmu")
    sim = Simulator(net)
    h, n = sim.dt, 12_000
    q_table = [(60.0 + 40.0 * np.sin(k / 25.0), 40.0 / (25.0 * h) * np.cos(k / 25.0)) for k in range(n)]
    q = net.boundary_condition("INFLOW").values["Q"]
    sim.set_input("INFLOW", sum(q) / len(q))
    sim.initialize()
    rows = [sim.y.copy()]
    for k in range(n):
        sim.set_input("INFLOW", *q_table[k])
        sim.step()
        rows.append(sim.y.copy())
    reference = reference_columns(sim, np.array(rows))
    slave = open_slave(tmp_path / "demo_1ms.fmu")
    slave.initialize()
    got = [slave.get(OUTPUTS)]
    time = 0.0
    for k in range(n):
        slave.set(Q_in=q_table[k][0])
        slave.set_derivative("Q_in", q_table[k][1])
        following = (k + 1) * h if master_clock == "k h" else time + h
        slave.fmu.doStep(time, following - time)
        time = following
        got.append(slave.get(OUTPUTS))
    slave.free()
    got = np.array(got)
    assert (master_clock == "k h") == (time == n * h)  # the sum of h is off the grid
    assert np.ptp(got[-1000:, 0]) > 1e3  # the pressure still follows the inflow at the end
    assert np.max(np.abs(got - reference) / (1.0 + np.abs(reference))) <= 1e-10
