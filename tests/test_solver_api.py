"""The stepping API (what the FMU wraps) and analytic checks of blocks the peer cannot run."""
from __future__ import annotations

import numpy as np
import pytest

import rom2fmu
from rom2fmu.network.svzerod_json import network_from_dict
from testkit.trees import binary_tree
from rom2fmu.solver.simulate import simulate_network
from rom2fmu.solver.simulator import Simulator, SimulatorState


def steady_network(junction: dict) -> dict:
    vessel = lambda i, name, R, bc=None: {  # noqa: E731
        "vessel_id": i, "vessel_name": name, "zero_d_element_type": "BloodVessel",
        "zero_d_element_values": {"R_poiseuille": R}, **({"boundary_conditions": bc} if bc else {})}
    return {
        "simulation_parameters": {"number_of_cardiac_cycles": 2, "number_of_time_pts_per_cardiac_cycle": 5},
        "boundary_conditions": [
            {"bc_name": "IN", "bc_type": "FLOW", "bc_values": {"Q": [10.0, 10.0], "t": [0.0, 1.0]}},
            {"bc_name": "OUT1", "bc_type": "RESISTANCE", "bc_values": {"R": 1000.0, "Pd": 0.0}},
            {"bc_name": "OUT2", "bc_type": "RESISTANCE", "bc_values": {"R": 1000.0, "Pd": 100.0}},
        ],
        "vessels": [vessel(0, "v0", 100.0, {"inlet": "IN"}), vessel(1, "v1", 50.0, {"outlet": "OUT1"}),
                    vessel(2, "v2", 50.0, {"outlet": "OUT2"})],
        "junctions": [{"junction_name": "J0", "inlet_vessels": [0], "outlet_vessels": [1, 2], **junction}],
    }


def test_resistive_junction_matches_the_analytic_split():
    """The reference crashes on resistive_junction; here: Kirchhoff by hand."""
    table = rom2fmu.simulate(steady_network({"junction_type": "resistive_junction",
                                             "junction_values": {"R": [1.0, 2.0, 3.0]}}))
    r1, r2, pd2, q = 2.0 + 50.0 + 1000.0, 3.0 + 50.0 + 1000.0, 100.0, 10.0
    pc = (q + pd2 / r2) / (1.0 / r1 + 1.0 / r2)  # node balance at the centre pressure
    q1 = pc / r1
    v1 = table.where("v1")
    assert v1["flow_in"][-1] == pytest.approx(q1, rel=1e-10)
    assert table.where("v2")["flow_in"][-1] == pytest.approx(q - q1, rel=1e-10)
    assert table.where("v0")["pressure_out"][-1] == pytest.approx(pc + 1.0 * q, rel=1e-10)
    assert table.where("v0")["pressure_in"][-1] == pytest.approx(pc + q + 100.0 * q, rel=1e-10)


def test_resistive_junction_single_value_applies_to_every_port():
    single = rom2fmu.simulate(steady_network({"junction_type": "resistive_junction", "junction_values": {"R": [2.0]}}))
    listed = rom2fmu.simulate(steady_network({"junction_type": "resistive_junction",
                                              "junction_values": {"R": [2.0, 2.0, 2.0]}}))
    assert np.array_equal(single["pressure_in"], listed["pressure_in"])


def tree(backend: str | None = None) -> Simulator:
    return Simulator(network_from_dict(binary_tree(3, outlets=["RCR", "CORONARY"], stenosis=True, seed=4,
                                                   pts_per_cycle=101, cycles=2)), backend=backend)


def test_stepping_reproduces_the_full_run():
    net = network_from_dict(binary_tree(3, stenosis=True, seed=4, pts_per_cycle=101, cycles=2))
    table = simulate_network(net)
    sim = Simulator(net)
    sim.initialize()
    for _ in range(100):
        sim.step()
    p_index = sim.index("pressure:INFLOW:branch0_seg0")
    first = table.where("branch0_seg0")
    # the table keeps the last cycle (shifted to start at 0): step 100 is its first row
    assert sim.y[p_index] == pytest.approx(first["pressure_in"][0], rel=1e-12)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_state_round_trip_replays_bit_identically(backend):
    sim = tree(backend)
    sim.initialize()
    for _ in range(17):
        sim.step()
    saved = SimulatorState.from_bytes(sim.get_state().to_bytes())
    outputs = []
    for _ in range(23):
        sim.step()
        outputs.append(sim.y.copy())
    sim.set_state(saved)
    for expected in outputs:
        sim.step()
        assert np.array_equal(sim.y, expected)


def test_input_ramp_equals_the_table_it_interpolates():
    """A FLOW input set with the table's own slope each step gives the table's result."""
    base = tree()
    base.initialize()
    driven = tree()
    driven.initialize()
    table = driven.series_parameters("INFLOW")["Q"]
    for _ in range(50):
        t0, t1 = driven.t, driven.t + driven.dt
        q0, q1 = table.at(t0), table.at(t1)
        driven.set_input("INFLOW", q0, (q1 - q0) / driven.dt)
        driven.step()
        base.step()
    assert np.allclose(driven.y, base.y, rtol=1e-9, atol=1e-9)


def test_advance_to_lands_on_any_time_and_parameters_are_tunable():
    sim = tree()
    sim.initialize()
    sim.advance_to(0.0123)
    assert sim.t == pytest.approx(0.0123, abs=1e-15)
    p, q = sim.bc_node("RCR_0")
    before = sim.y[p]
    sim.set_parameter("RCR_0", "Rp", 2.0 * sim.get_parameter("RCR_0", "Rp"))
    sim.advance_to(0.05)
    assert sim.y[p] != before
    linear = Simulator(network_from_dict(binary_tree(2)))
    with pytest.raises(ValueError, match="not tunable"):
        linear.set_parameter("branch0_seg0", "stenosis_coefficient", 1.0)
