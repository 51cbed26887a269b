"""The compiled Newton step (numba) against the numpy path: same steps, chosen automatically,
forced either way, and the numpy path whenever the compiled one cannot run."""
from __future__ import annotations

import json

import numpy as np
import pytest

from rom2fmu.closed_loop.circulation import circulation_network
from rom2fmu.errors import InputError
from rom2fmu.network.svzerod_json import load_network, network_from_dict
from testkit.trees import binary_tree
from rom2fmu.solver import compiled
from rom2fmu.solver.block import Block, Context
from rom2fmu.solver.simulate import simulate_network
from rom2fmu.solver.simulator import Simulator
from rom2fmu.solver.trace import UntraceableError, trace_group
from tests.conftest import SHARED_DATA

CASES = SHARED_DATA / "svzerod_cases"
#: networks whose Newton iterates do not switch: both paths agree to rounding (1e-12)
SMOOTH = ["steadyFlow_stenosis_R", "steadyFlow_blood_vessel_junction", "steadyFlow_R_coronary", "pulsatileFlow_R_RCR",
          "pulsatileFlow_CStenosis_steadyPressure", "pulsatileFlow_R_coronary_varres", "chamber_elastance_inductor",
          "closedLoopHeart_withCoronaries", "closed_loop_two_hill", "valve_tanh"]


def worst_difference(a, b) -> float:
    return max(float(np.nanmax(np.abs(a[k] - b[k]) / (1.0 + np.abs(b[k])))) for k in b.names if k not in ("name", "time"))


@pytest.mark.parametrize("case", SMOOTH)
def test_compiled_and_numpy_paths_agree_to_1e12(shared_data, case):
    net = load_network(CASES / f"{case}.json")
    assert worst_difference(simulate_network(net, backend="numba"), simulate_network(net, backend="numpy")) <= 1e-12


@pytest.mark.parametrize("seed", [5, 6])
def test_random_stenosed_trees_agree_to_1e12(seed):
    config = binary_tree(3, outlets="mixed", stenosis=True, seed=seed, pts_per_cycle=101, cycles=2)
    net = network_from_dict(config)
    assert worst_difference(simulate_network(net, backend="numba"), simulate_network(net, backend="numpy")) <= 1e-12


def test_calibrated_vmr_network_agrees_to_rounding(shared_data):
    """80 unknowns: the numpy path factorises with SuperLU, the compiled one densely."""
    config = json.loads((shared_data / "vmr_calibrated_0d" / "0104_0001_optimal_from_0d.json").read_text())
    config["simulation_parameters"]["number_of_cardiac_cycles"] = 1
    net = network_from_dict(config)
    assert worst_difference(simulate_network(net, backend="numba"), simulate_network(net, backend="numpy")) <= 1e-10


def test_networks_above_400_unknowns_factorise_reordered_and_agree_to_rounding():
    """A 127-vessel stenosed tree (551 unknowns): the compiled step factorises it in reverse
    Cuthill-McKee order (3,529 nonzeros in the factors; 15,270 in the natural order), with the
    numpy path's results."""
    net = network_from_dict(binary_tree(7, outlets="mixed", stenosis=True, seed=2, pts_per_cycle=101, cycles=1))
    sim = Simulator(net)
    assert sim.assembly.size > compiled.ORDERED_FROM and sim.backend == "numba"
    order = compiled.fill_reducing_order(sim.assembly)
    assert sorted(order.tolist()) == list(range(sim.assembly.size))
    assert compiled.fill_reducing_order(Simulator(network_from_dict(binary_tree(3, stenosis=True))).assembly).size == 0
    ours = simulate_network(net, backend="numba")
    assert worst_difference(ours, simulate_network(net, backend="numpy")) <= 1e-11
    sim.initialize()
    sim.step()
    n = sim.assembly.size
    assert 0 < sim.integrator.compiled.pattern[0][n] < 5000  # nonzeros of the reordered factors


def test_networks_with_valves_above_400_unknowns_run_compiled_and_agree_to_rounding():
    """The whole-circulation heart closing a 127-vessel stenosed tree (563 unknowns, valves:
    exact Newton refactorises at every iteration) runs the compiled step, reordered, its
    factorisation workspace kept from step to step; one step at a time gives the bits of a run
    of steps, and the numpy path's results to rounding."""
    tree = binary_tree(7, outlets="RCR", stenosis=True, seed=4, pts_per_cycle=101, cycles=1)
    loop = circulation_network(network_from_dict(tree))
    sim = Simulator(loop)
    assert sim.assembly.size > compiled.ORDERED_FROM and sim.assembly.exact_newton and sim.backend == "numba"
    assert compiled.compiled_unavailable(sim.assembly) is None
    runs = []
    for backend, together in (("numba", True), ("numba", False), ("numpy", True)):
        sim = Simulator(loop, backend=backend)
        sim.initialize()
        starts = sim.dt * np.arange(60, dtype=float)
        if together:
            runs.append(sim.run_steps(starts)[0])
            continue
        ys = []
        for t in starts.tolist():
            sim.t = t
            sim.step()
            ys.append(sim.y.copy())
        runs.append(np.array(ys))
        assert sim.integrator.compiled.pattern[2].size == sim.assembly.size  # factorised reordered
    assert np.array_equal(runs[0], runs[1])
    assert np.max(np.abs(runs[0] - runs[2]) / (1.0 + np.abs(runs[2]))) <= 1e-11


def test_backend_is_chosen_forced_and_reported(monkeypatch):
    net = network_from_dict(binary_tree(2, stenosis=True, seed=1))
    assert Simulator(net).backend == "numba"
    linear = network_from_dict(binary_tree(2))  # factorised once: the numpy path unless asked
    assert Simulator(linear).backend == "numpy"
    assert Simulator(linear, backend="numba").backend == "numba"
    assert Simulator(net, backend="numpy").backend == "numpy"
    monkeypatch.setenv("ROM2FMU_SOLVER", "numpy")
    assert Simulator(net).backend == "numpy"
    with pytest.raises(InputError, match="unknown solver backend"):
        Simulator(net, backend="fortran")


def test_large_networks_run_the_numpy_path(monkeypatch):
    net = network_from_dict(binary_tree(4, stenosis=True, seed=1))
    monkeypatch.setattr(compiled, "COMPILED_MAX_SIZE", 10)
    assert Simulator(net).backend == "numpy"
    assert "more than the compiled path's 10" in compiled.compiled_unavailable(Simulator(net, backend="numpy").assembly)
    with pytest.raises(InputError, match="cannot run this network"):
        Simulator(net, backend="numba")


class _Branching(Block):
    """A block whose equations branch in Python on an unknown: not recordable."""

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 1

    def residuals(self, u, p, ctx):
        return [u.P_in - u.Q_in if u.P_in > 0.0 else u.P_in]


class _Clocked(_Branching):
    """A block whose equations read the time instead of declaring time values: not recordable."""

    def residuals(self, u, p, ctx):
        return [u.P_in - ctx.t]


@pytest.mark.parametrize(("kind", "why"), [(_Branching, "branch"), (_Clocked, "read the time")])
def test_equations_the_tape_cannot_hold_are_refused(kind, why):
    net = network_from_dict(binary_tree(1))
    g = Simulator(net, backend="numpy").assembly.groups[0]
    block = kind(g.block.specs, g.block.n_in, g.block.n_out, 1.0)
    with pytest.raises(UntraceableError, match=why):
        trace_group(block, g.local, block.params(0.0, False), Context(0.0, False, 1.0))


@pytest.mark.parametrize("case", ["vmr", "heart"])
def test_the_residual_over_instances_at_once_has_the_per_instance_passs_bits(shared_data, case):
    """``kernels.evaluate_values`` (each group's tape over all its instances at once) against
    ``kernels.evaluate`` without the Jacobian (instance by instance): the same residual bits and
    the same unknowns zeroed, at a state off the solution (every term nonzero)."""
    kernels = pytest.importorskip("rom2fmu.solver.kernels")
    name = ("vmr_calibrated_0d/0104_0001_optimal_from_0d.json" if case == "vmr"
            else "svzerod_cases/closedLoopHeart_singleVessel.json")
    sim = Simulator(load_network(shared_data / name), backend="numba")
    sim.initialize()
    for _ in range(20):
        sim.step()
    cn = sim.integrator.compiled
    (_, _, _, _, _, _, _, _, meta, tapes, consts, params, cols, eq_rows, outs, zeros, max_regs, max_local,
     *_) = cn.arguments(Context(sim.t, False, sim.period))
    rng = np.random.default_rng(3)
    y, ydot = sim.y * (1 + 0.1 * rng.standard_normal(sim.y.size)), sim.ydot + rng.standard_normal(sim.y.size)
    tw = kernels._scratch(y.size, max_regs, max_local, meta)
    r_each, z_each = np.zeros(y.size), np.zeros(y.size, dtype=np.bool_)
    kernels.evaluate(y, ydot, meta, tapes, consts, params, cols, eq_rows, outs, zeros, r_each, tw[13],
                     np.zeros(0, dtype=np.int64), 0.0, 0.0, False, z_each, 0, tw)
    r_all, z_all = np.zeros(y.size), np.zeros(y.size, dtype=np.bool_)
    kernels.evaluate_values(y, ydot, meta, tapes, consts, params, cols, eq_rows, outs, zeros, r_all, z_all, 0, tw[14])
    assert np.count_nonzero(r_each) > y.size // 3
    np.testing.assert_array_equal(r_all, r_each)
    np.testing.assert_array_equal(z_all, z_each)


def test_an_input_set_again_rewrites_its_ramp_only():
    """An FMU sets its inputs at every step: the compiled path keeps its parameter vector and
    series tables (only the ramp's row changes), and steps as a simulator that got each value
    as a new input would (the numpy path, to 1e-12)."""
    net = network_from_dict(binary_tree(2, outlets="RCR", stenosis=True))
    sims = {backend: Simulator(net, backend=backend, open_ended=True) for backend in ("numba", "numpy")}
    for sim in sims.values():
        sim.set_input("INFLOW", 5.0)
        sim.initialize()
    kept = None
    for k in range(20):
        for sim in sims.values():
            sim.set_input("INFLOW", 5.0 + 0.3 * k, slope=2.0)
            sim.step()
        values = sims["numba"].integrator.compiled._values[False]
        kept = kept or values
        assert values is kept and values.series is kept.series
    ours, theirs = sims["numba"].y, sims["numpy"].y
    assert np.max(np.abs(ours - theirs) / (1.0 + np.abs(theirs))) <= 1e-12
