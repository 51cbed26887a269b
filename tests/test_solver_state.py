"""Block state in explicit places: pure residuals, switches per iterate, initial-state values
saved by block name, and one list of block types shared by the schema and the solver."""
from __future__ import annotations

import copy

import numpy as np
import pytest

from rom2fmu.network import schema
from rom2fmu.network.svzerod_json import load_network, network_from_dict
from testkit.trees import binary_tree
from rom2fmu.solver.block import Context
from rom2fmu.solver.blocks import REGISTRY
from rom2fmu.solver.simulator import Simulator, SimulatorState
from tests.conftest import SHARED_DATA

HEART_CASE = SHARED_DATA / "svzerod_cases" / "closedLoopHeart_withCoronaries.json"


def test_the_solver_has_an_element_for_every_schema_type_and_no_other():
    assert set(REGISTRY) == set(schema.BLOCK_PARAMETERS)


def test_extra_block_values_never_shadow_a_schema_parameter():
    for type_name, kind in REGISTRY.items():
        declared = {p.name for p in schema.BLOCK_PARAMETERS[type_name]}
        extra = set(kind.initial_params) | set(kind.switch_names)
        assert not declared & extra, type_name


def coronary_tree() -> Simulator:
    return Simulator(network_from_dict(binary_tree(3, outlets=["RCR", "CORONARY"], stenosis=True, seed=4,
                                                   pts_per_cycle=101, cycles=2)))


def test_saved_state_is_keyed_by_block_name_and_restores_into_a_fresh_simulator():
    sim = coronary_tree()
    sim.initialize()
    for _ in range(9):
        sim.step()
    state = SimulatorState.from_bytes(sim.get_state().to_bytes())
    coronaries = sorted(bc.name for bc in sim.network.boundary_conditions if bc.type == "CORONARY")
    assert sorted(state.initial) == coronaries
    # the coronary's compliance pressure at the initial state is not zero after a steady start
    assert all(abs(v["P_Cim_0"]) > 1.0 for v in state.initial.values())
    expected = []
    for _ in range(12):
        sim.step()
        expected.append(sim.y.copy())
    fresh = coronary_tree()  # never initialised: its initial-state values are zero until set_state
    fresh.set_state(state)
    for y in expected:
        fresh.step()
        assert np.array_equal(fresh.y, y)


def same(a, b) -> bool:
    """Deep equality over dicts, lists, arrays and plain values (NaN equals NaN)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and np.array_equal(a, b, equal_nan=True)
    if callable(a):
        return callable(b)
    return bool(a == b)


def state(block) -> dict:
    """A block's attributes but its memoised parameter arrays."""
    return {k: v for k, v in vars(block).items() if not k.startswith("_constant")}


@pytest.mark.skipif(not HEART_CASE.is_file(), reason="needs ../shared/data")
def test_residuals_and_jacobians_write_no_block_state():
    sim = Simulator(load_network(HEART_CASE))
    sim.initialize(steady=False)
    for _ in range(5):
        sim.step()
    asm = sim.assembly
    before = [copy.deepcopy(state(g.block)) for g in asm.groups]
    rng = np.random.default_rng(0)
    ctx = Context(0.3, False, sim.period)
    y, ydot = sim.y * (1.0 + 0.1 * rng.standard_normal(sim.y.size)), sim.ydot.copy()
    r1 = asm.residual(y, ydot, ctx)
    jac = asm.jacobian(-y, ydot, ctx, 1.0, 1e-3)  # another point, whose valves differ
    r2 = asm.residual(y, ydot, ctx)
    assert np.array_equal(r1, r2) and np.isfinite(jac).all()
    for g, old in zip(asm.groups, before):
        assert same(old, state(g.block)), g.block.names
    a, b = asm.switches(y, ydot, ctx)[0], asm.switches(-y, ydot, ctx)[0]
    assert set(a) == {"open_RA", "open_RV", "open_LA", "open_LV"}
    assert any(float(a[k]) != float(b[k]) for k in a)  # the two points do differ in valve positions
