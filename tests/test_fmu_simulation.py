"""The network FMU under fmpy: equals the solver, instances, state, tuning, misuse."""
from __future__ import annotations

import gc
import json
import math
import sys

import numpy as np
import pandas as pd
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

from testkit.demo_network import demo_network
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.fmpy_host import inflow_signal, input_signal, open_slave, simulate
from rom2fmu.network.svzerod_json import load_network, network_from_dict, network_to_dict
from rom2fmu.solver.simulate import run
from rom2fmu.solver.simulator import Simulator

CAPS = ["INFLOW", "RCR_left_iliac", "RCR_right_iliac"]
OUTPUTS = ["P_INFLOW", "P_RCR_left_iliac", "P_RCR_right_iliac", "Q_RCR_left_iliac", "Q_RCR_right_iliac"]


def _demo(points: int = 201, cycles: int = 1, **changes: float):
    data = network_to_dict(demo_network(points_per_cycle=points, cycles=cycles))
    for bc in data["boundary_conditions"]:
        for key, value in changes.items():
            if key in bc["bc_values"]:
                bc["bc_values"][key] = value
    return network_from_dict(data)


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    path = tmp_path_factory.mktemp("fmu") / "demo.fmu"
    build_fmu(_demo(), path)
    return path


def _reference_columns(sim: Simulator, ys: np.ndarray) -> np.ndarray:
    cols = [sim.bc_node(c)[0] for c in CAPS] + [sim.bc_node(c)[1] for c in CAPS[1:]]
    return ys[:, cols]


def _held_mean_inflow(net, n: int, **parameters: float) -> np.ndarray:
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
    return _reference_columns(sim, np.array(rows))


def _run_slave(slave, n: int, h: float, q_table=None) -> np.ndarray:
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
    net = _demo()
    net.simulation_parameters.output_all_cycles = True
    sim, t, ys, _ = run(net)
    ref = _reference_columns(sim, ys)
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
    bc = _demo().boundary_condition("INFLOW")
    result = simulate(demo, inflow_signal(bc.values["t"], bc.values["Q"], 1), stop_time=0.6, step=0.005,
                      output=["P_in"] + OUTPUTS)
    return result


def test_pressure_inlet_fmu_recovers_the_inflow(flow_run, tmp_path):
    """--inlet-pressure: driven by the inlet pressure the flow FMU computed, the pressure FMU
    gives back the inflow (and the same outlet pressures)."""
    path = tmp_path / "pressure.fmu"
    build_fmu(_demo(), path, inlet_pressure=True)
    t = flow_run["time"]
    result = simulate(path, input_signal(t, {"P_in": flow_run["P_in"]}), stop_time=t[-1], step=0.005,
                      output=["Q_in", "P_RCR_left_iliac"])
    bc = _demo().boundary_condition("INFLOW")
    q_table = np.interp(t, bc.values["t"], bc.values["Q"])
    # the steady starts differ a little (pressure- vs flow-driven), then the runs coincide
    assert np.max(np.abs(result["Q_in"][10:] - q_table[10:])) < 1e-3 * np.max(q_table)
    np.testing.assert_allclose(result["P_RCR_left_iliac"][10:], flow_run["P_RCR_left_iliac"][10:], rtol=1e-5)


def test_external_outlets_closed_by_the_master_reproduce_the_internal_rcr(tmp_path):
    """--outlets external: a master closes each port with the same RCR (implicit Euler on Pc,
    P = Pc + Rp Q, Jacobi coupling at 5 ms); by the third cycle the outlet pressure follows the
    FMU with internal RCRs within 1.5 % of the pulse pressure (co-simulation error)."""
    net = _demo(cycles=3)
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


def test_two_instances_in_one_process(demo):
    a, b = open_slave(demo, instance_name="a"), open_slave(demo, instance_name="b")
    a.initialize()
    b.initialize(Q_init=40.0)
    ra, rb = [], []
    for k in range(20):  # interleaved, different inputs
        a.set(Q_in=60.0)
        b.set(Q_in=150.0)
        a.fmu.doStep(k * 0.005, 0.005)
        b.fmu.doStep(k * 0.005, 0.005)
        ra.append(a.get(OUTPUTS))
        rb.append(b.get(OUTPUTS))
    for s in (a, b):
        s.free()
    alone = open_slave(demo, instance_name="alone")
    alone.initialize()
    rows = []
    for k in range(20):
        alone.set(Q_in=60.0)
        alone.fmu.doStep(k * 0.005, 0.005)
        rows.append(alone.get(OUTPUTS))
    alone.free()
    assert np.array_equal(np.array(ra), np.array(rows))
    assert not np.allclose(np.array(ra), np.array(rb), rtol=1e-3)


def test_load_free_load_gives_the_same_result(demo):
    runs = []
    for _ in range(3):
        result = simulate(demo, None, stop_time=0.1, step=0.005, output=OUTPUTS)
        runs.append(np.column_stack([result[n] for n in OUTPUTS]))
    assert np.array_equal(runs[0], runs[1]) and np.array_equal(runs[1], runs[2])


def test_two_different_fmus_in_one_process_run_their_own_networks(demo, tmp_path):
    other = tmp_path / "other.fmu"
    build_fmu(_demo(Rd=1500.0), other)
    a, b = open_slave(demo, instance_name="a"), open_slave(other, instance_name="b")
    a.initialize()
    b.initialize()
    out_a, out_b = _run_slave(a, 30, 0.005), _run_slave(b, 30, 0.005)
    # each FMU's slave runs from its own module (pitfall: sys.modules is shared by all FMUs;
    # an FMU of identical content loaded earlier in the process shares its identical module)
    names = [open(f"{x.unzipdir}/resources/slavemodule.txt").read() for x in (a, b)]
    for s in (a, b):
        s.free()
    assert names[0] != names[1] and sys.modules[names[0]] is not sys.modules[names[1]]
    packages = {n for n in sys.modules if n.startswith("rom2fmu_core_") and "." not in n}
    assert len(packages) >= 2
    for net, got in ((_demo(), out_a), (_demo(Rd=1500.0), out_b)):
        np.testing.assert_allclose(got, _held_mean_inflow(net, 30), rtol=1e-12)
    assert out_b[-1, 1] < 0.8 * out_a[-1, 1]  # the lower Rd network has the lower pressure


def test_rollback_and_replay_are_bit_identical(demo):
    s = open_slave(demo)
    s.initialize()
    q = [(80.0 + 40.0 * math.sin(k / 5.0), 3.0 * math.cos(k / 5.0)) for k in range(60)]

    def steps(k0, k1):
        rows = []
        for k in range(k0, k1):
            s.set(Q_in=q[k][0])
            s.set_derivative("Q_in", q[k][1])
            s.fmu.doStep(k * 0.005, 0.005)
            rows.append(s.get(OUTPUTS))
        return np.array(rows)

    steps(0, 20)
    saved = s.fmu.getFMUstate()
    first = steps(20, 40)
    s.set(**{"RCR_left_iliac.Rd": 2000.0})  # a tuned parameter is part of the state too
    tuned = steps(40, 60)
    s.fmu.setFMUstate(saved)
    again = steps(20, 40)
    assert np.array_equal(first, again)
    serialized = s.fmu.serializeFMUstate(saved)
    s.fmu.freeFMUstate(saved)
    s.free()

    fresh = open_slave(demo, instance_name="fresh")
    fresh.initialize()
    restored = fresh.fmu.deSerializeFMUstate(serialized)
    fresh.fmu.setFMUstate(restored)
    fresh.fmu.freeFMUstate(restored)
    s = fresh
    assert np.array_equal(steps(20, 40), first)
    s.set(**{"RCR_left_iliac.Rd": 2000.0})
    assert np.array_equal(steps(40, 60), tuned)
    fresh.free()


def test_tunable_parameter_and_time_step_match_the_solver(demo):
    s = open_slave(demo)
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
    sim = Simulator(_demo(), dt=0.002)
    q = _demo().boundary_condition("INFLOW").values["Q"]
    sim.set_input("INFLOW", sum(q) / len(q))
    sim.initialize()
    rows = []
    for k in range(25):
        if k == 10:
            sim.set_parameter("RCR_right_iliac", "Rp", 900.0)
        sim.set_input("INFLOW", 70.0 + k)
        sim.advance_to((k + 1) * 0.003)
        rows.append(sim.y.copy())
    np.testing.assert_allclose(np.array(got), _reference_columns(sim, np.array(rows)), rtol=1e-9)


def test_q_init_sets_the_steady_start(demo):
    s = open_slave(demo)
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.set(Q_init=50.0)
    s.fmu.exitInitializationMode()
    got = s.get(OUTPUTS)
    s.free()
    assert got[3] + got[4] == pytest.approx(50.0, rel=1e-5)
    sim = Simulator(_demo())
    sim.set_input("INFLOW", 50.0)
    sim.initialize()
    np.testing.assert_allclose(got, _reference_columns(sim, sim.y[None, :])[0], rtol=1e-13)


def _status(call):
    try:
        call()
    except FMICallException as err:
        return err.status
    return 0


def test_misuse_is_refused_with_a_logged_message(demo):
    s = open_slave(demo)
    assert _status(lambda: s.fmu.doStep(0.0, 0.005)) == 3  # before initialisation
    s.initialize()
    before = s.get(OUTPUTS)
    assert _status(lambda: s.fmu.doStep(0.0, 0.0)) == 3
    assert _status(lambda: s.fmu.doStep(0.0, -0.005)) == 3
    assert _status(lambda: s.fmu.doStep(0.0, math.nan)) == 3
    assert _status(lambda: s.fmu.doStep(1.0, 0.005)) == 3  # not the FMU's time
    assert _status(lambda: s.set(Q_init=10.0)) == 3  # fixed, after initialisation
    assert _status(lambda: s.set(P_in=1.0)) == 3  # an output
    assert _status(lambda: s.set(**{"RCR_left_iliac.C": math.inf})) == 3
    assert _status(lambda: s.set(dt=-1.0)) == 3
    assert _status(lambda: s.set_derivative("P_in", 1.0)) == 3
    assert _status(lambda: s.fmu.enterInitializationMode()) == 3
    assert np.array_equal(s.get(OUTPUTS), before)  # nothing happened
    assert _status(lambda: s.set(Q_in=math.nan)) == 3
    assert _status(lambda: s.fmu.doStep(0.0, 0.005)) == 2  # refused until the input is valid again
    # after a discarded step the FMU asks to stop (so fmpy does not retry it for ever), at t = 0
    assert s.fmu.getBooleanStatus(fmi2Terminated) and s.fmu.getRealStatus(fmi2LastSuccessfulTime) == 0.0
    s.set(Q_in=75.0)
    assert _status(lambda: s.fmu.doStep(0.0, 0.005)) == 0  # and then it goes on normally
    assert not s.fmu.getBooleanStatus(fmi2Terminated) and s.fmu.getRealStatus(fmi2LastSuccessfulTime) == 0.005
    texts = [m for st, m in s.messages if st >= 2]
    for expected in ("call fmi2ExitInitializationMode first", "communication step 0.0 must be > 0",
                     "is not the FMU's time", "Q_init: fixed parameter", "P_in is an output",
                     "RCR_left_iliac.C: parameter inf is not a finite number",
                         "time step -1.0 is below its minimum 0.0",
                     "order 1: not an input", "Q_in: input nan", "was set to a non-finite value"):
        assert any(expected in t for t in texts), expected
    s.fmu.terminate()
    assert _status(lambda: s.fmu.doStep(0.005, 0.005)) == 3  # after terminate
    s.fmu.freeInstance()


def test_a_failing_step_is_discarded_and_the_fmu_stays_where_it_was(demo):
    """A sub-step that raises (as a diverging Newton iteration does) inside the loader's direct
    doStep call: the step is discarded once (not retried through pythonfmu), logged, earlier
    sub-steps are undone, and the same step succeeds afterwards with the same result."""
    s = open_slave(demo, instance_name="failing")  # a name no other test's (maybe uncollected) slave has
    s.initialize()
    s.set(Q_in=90.0)
    s.fmu.doStep(0.0, 0.005)
    before = s.get(OUTPUTS)
    module = sys.modules[open(f"{s.unzipdir}/resources/slavemodule.txt").read()]
    (slave,) = [o for o in gc.get_objects() if isinstance(o, module.Rom2fmuNetworkSlave)
                and o.instance_name == "failing"]
    real_step, calls = slave.sim.step, []

    def failing_second_step(dt=None):
        calls.append(dt)
        if len(calls) == 2:
            raise RuntimeError("Newton did not converge (injected)")
        real_step(dt)

    slave.sim.step = failing_second_step
    assert _status(lambda: s.fmu.doStep(0.005, 0.015)) == 2  # three internal steps; the second fails
    assert len(calls) == 2  # the failing step ran once
    assert s.fmu.getRealStatus(fmi2LastSuccessfulTime) == 0.005
    assert np.array_equal(s.get(OUTPUTS), before)
    assert any("failed: Newton did not converge (injected); the FMU stays at t=0.005" in m
               for st, m in s.messages if st == 2)
    del slave.sim.step
    s.fmu.doStep(0.005, 0.015)
    got = s.get(OUTPUTS)
    s.free()
    ref = open_slave(demo, instance_name="reference")
    ref.initialize()
    ref.set(Q_in=90.0)
    ref.fmu.doStep(0.0, 0.005)
    ref.fmu.doStep(0.005, 0.015)
    assert np.array_equal(got, ref.get(OUTPUTS))
    ref.free()


def test_without_loader_inputs_are_held_and_nan_discards_the_step(tmp_path):
    path = tmp_path / "plain.fmu"
    build_fmu(_demo(), path, with_loader=False)
    s = open_slave(path, logging=True)
    s.initialize()
    held = _run_slave(s, 5, 0.005)
    s.set(Q_in=math.nan)  # pythonfmu's own binary cannot return an error here ...
    assert _status(lambda: s.fmu.doStep(0.025, 0.005)) == 2  # ... so the next step is refused
    s.free()
    # Q_in keeps its start value (the mean) over every step
    np.testing.assert_allclose(held, _held_mean_inflow(_demo(), 5), rtol=1e-12)


def test_reset_starts_over(demo):
    s = open_slave(demo)
    s.initialize()
    first = _run_slave(s, 10, 0.005)
    s.fmu.reset()  # a fresh slave object: the loader fetches its new arrays
    s.initialize()
    assert np.array_equal(_run_slave(s, 10, 0.005), first)
    s.free()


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
    got = _run_slave(s, 5, 0.005)
    s.free()
    np.testing.assert_allclose(got, _held_mean_inflow(_demo(), 5, **{"RCR_left_iliac.Rd": 4000.0}), rtol=1e-12)
    assert got[0, 3] < got[0, 4]  # the higher distal resistance takes less of the steady flow


def test_a_freed_instance_is_released_at_once(demo):
    """fmi2FreeInstance drops the slave and with it the solver's arrays, without waiting for
    the garbage collector (no reference cycles through the slave's setter table)."""
    import weakref

    s = open_slave(demo, instance_name="released")
    s.initialize()
    s.set(Q_in=90.0)
    s.fmu.doStep(0.0, 0.001)
    module = sys.modules[open(f"{s.unzipdir}/resources/slavemodule.txt").read()]
    gc.disable()
    try:
        (slave,) = [o for o in gc.get_objects() if isinstance(o, module.Rom2fmuNetworkSlave)
                    and o.instance_name == "released"]
        alive = weakref.ref(slave)
        del slave
        s.free()
        assert alive() is None
    finally:
        gc.enable()
