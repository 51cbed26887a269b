"""The pieces of the fast paths that must not change a result: the compiled kernel's
series and input ramps against ``Series.at``/``Ramp.at`` bit for bit, the choice of the
numpy path for short runs, and the numpy path's dense solve against SuperLU's."""
from __future__ import annotations

import numpy as np
import pytest

from rom2fmu.network.svzerod_json import network_from_dict
from rom2fmu.solver import compiled
from rom2fmu.solver.block import Ramp
from rom2fmu.solver.parameters import Series
from rom2fmu.solver.simulate import simulate_network
from rom2fmu.solver.simulator import Simulator, planned_steps
from testkit.trees import binary_tree, pulsatile_inflow


def test_kernel_series_equal_series_at_bit_for_bit():
    pytest.importorskip("numba")
    from rom2fmu.solver import kernels

    inflow = pulsatile_inflow(80.0)
    periodic = Series(np.array(inflow["t"]), np.array(inflow["Q"]))
    shifted = Series(np.array([0.1, 0.35, 0.7, 1.1]), np.array([3.0, -1.0, 2.5, 3.0]))
    once = Series(np.array([0.0, 0.5, 2.0]), np.array([1.0, 4.0, -2.0]), periodic=False)
    ramp = Ramp(2.5, -0.75, 0.3)
    tables = compiled._SeriesTables()
    for slot, value in enumerate((periodic, shifted, once, ramp, 7.0)):
        tables.add(slot, value)
    index, scalars, data = tables.arrays()
    assert index.shape == (4, 4)  # a constant is not a series
    rng = np.random.default_rng(3)
    times = np.concatenate([rng.uniform(-0.5, 5.0, 500), periodic.times, periodic.times + 2 * periodic.period,
                            shifted.times, once.times, [0.0, 1e-12]])
    for t in times:
        out = np.full(5, -99.0)
        kernels.fill_series(float(t), out, index, scalars, data)
        assert out[0] == periodic.at(t) and out[1] == shifted.at(t) and out[2] == once.at(t)
        assert out[3] == ramp.at(t) and out[4] == -99.0


def test_short_runs_stay_on_the_numpy_path(monkeypatch):
    """Where the Newton step is not built ahead of time (else it loads at once and every
    nonlinear run goes compiled: ``test_ahead_of_time.py``)."""
    monkeypatch.delenv("ROM2FMU_SOLVER", raising=False)
    monkeypatch.setenv("ROM2FMU_AOT", "0")
    pytest.importorskip("numba")
    short = network_from_dict(binary_tree(2, stenosis=True, seed=1, pts_per_cycle=101, cycles=2))
    long = network_from_dict(binary_tree(2, stenosis=True, seed=1, pts_per_cycle=1000, cycles=20))
    assert planned_steps(short) == 2 * 100 + 31
    assert Simulator(short).backend == "numpy"
    assert "a short run (231 steps" in compiled.short_run(Simulator(short).assembly, planned_steps(short))
    assert Simulator(long).backend == "numba"
    assert compiled.short_run(Simulator(long).assembly, None) is None  # an FMU's run: length unknown
    assert Simulator(short, backend="numba").backend == "numba"  # asked for: compiled however short


def test_dense_and_sparse_numpy_solves_agree(monkeypatch):
    """The numpy path's small systems solve with the dense inverse, large ones with SuperLU:
    the same network either way gives the same steps to rounding."""
    from rom2fmu.solver import assembly

    net = network_from_dict(binary_tree(3, outlets="mixed", stenosis=True, seed=2, pts_per_cycle=101, cycles=2))
    dense = simulate_network(net, backend="numpy")
    monkeypatch.setattr(assembly, "DENSE_SIZE", 0)
    sparse = simulate_network(net, backend="numpy")
    worst = max(float(np.max(np.abs(dense[k] - sparse[k]) / (1.0 + np.abs(sparse[k]))))
                for k in sparse.names if k not in ("name", "time"))
    assert worst <= 1e-12


def test_kept_parts_of_unchanged_blocks_give_a_fresh_networks_arguments():
    """The compiled step keeps each constant block's part of the constant matrix and of the
    static offsets, the CSR pattern and the parameter vector, until that block changes (an
    ensemble's rows change a few blocks): after changing outlets' and a stenosis' values, its
    arguments equal those of a network made with them from the start, bit for bit, in both
    modes."""
    pytest.importorskip("numba")
    from rom2fmu.solver.block import Context

    config = binary_tree(3, stenosis=True, seed=2, pts_per_cycle=101, cycles=1)
    sim = Simulator(network_from_dict(config), backend="numba")
    for steady in (True, False):  # everything made and kept before the change
        sim.integrator.compiled.arguments(Context(0.0, steady, sim.period))
    names = [bc["bc_name"] for bc in config["boundary_conditions"] if bc["bc_type"] == "RCR"]
    changes = {(names[0], "Rd"): 1234.5, (names[1], "C"): 3.3e-4, (names[-1], "Pd"): 777.0}
    for (name, key), value in changes.items():
        sim.set_parameter(name, key, value)
        next(bc for bc in config["boundary_conditions"] if bc["bc_name"] == name)["bc_values"][key] = value
    vessel = config["vessels"][1]  # and a stenosed vessel's: a block whose values the parameter vector holds
    values = vessel["zero_d_element_values"]
    values["stenosis_coefficient"] *= 2.5
    sim.set_parameter(vessel["vessel_name"], "stenosis_coefficient", values["stenosis_coefficient"])
    fresh = Simulator(network_from_dict(config), backend="numba")
    for steady in (True, False):
        ctx = Context(0.0, steady, sim.period)
        kept, made = sim.integrator.compiled.arguments(ctx), fresh.integrator.compiled.arguments(ctx)
        assert len(kept) == len(made)
        for a, b in zip(kept, made):
            if isinstance(a, np.ndarray):
                np.testing.assert_array_equal(a, b)
            else:
                assert a == b
