"""Runs of steps in one call (``Simulator.run_steps``; on the compiled path one kernel call
with the activations as a table): the same bits as stepping one at a time, and the blocks'
time values over a column of times the same as at each time."""
from __future__ import annotations

import numpy as np
import pytest

from rom2fmu.network.svzerod_json import load_network, network_from_dict
from rom2fmu.solver import compiled
from rom2fmu.solver.generalized_alpha import NewtonDivergence
from rom2fmu.solver.simulator import Simulator
from testkit.trees import binary_tree
from tests.conftest import SHARED_DATA

CASES = SHARED_DATA / "svzerod_cases"
#: networks with blocks that have time values: the closed-loop heart (25-mode Fourier and
#: wrapping cosine), chambers (half cosine, two hill, piecewise cosine), the spherical
#: ventricle, the varying coronary resistance
TIMED = ["closedLoopHeart_withCoronaries", "chamber_elastance_inductor", "closed_loop_two_hill",
         "piecewise_Chamber_and_Valve", "chamber_sphere", "pulsatileFlow_R_coronary_varres"]


def _one_at_a_time(sim: Simulator, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ys, ydots = [], []
    for t in starts.tolist():
        sim.t = t
        sim.step()
        ys.append(sim.y.copy())
        ydots.append(sim.ydot.copy())
    return np.array(ys), np.array(ydots)


@pytest.mark.parametrize("case", ["closedLoopHeart_withCoronaries", "closed_loop_two_hill", "valve_tanh"])
def test_a_run_of_steps_gives_the_bits_of_steps_one_at_a_time(case):
    net = load_network(CASES / f"{case}.json")
    runs = []
    for together in (False, True):
        sim = Simulator(net, backend="numba")
        sim.initialize()
        starts = sim.dt * np.arange(0, 150, dtype=float)
        first = _one_at_a_time(sim, starts[:3])  # the first compiled step runs alone either way
        rest = sim.run_steps(starts[3:]) if together else _one_at_a_time(sim, starts[3:])
        runs.append((np.vstack((first[0], rest[0])), np.vstack((first[1], rest[1])), sim.t,
                     sim.integrator.last_iterations, sim.get_state().factor_point[2]))
    (ys_a, yds_a, t_a, it_a, tf_a), (ys_b, yds_b, t_b, it_b, tf_b) = runs
    assert np.array_equal(ys_a, ys_b) and np.array_equal(yds_a, yds_b)
    assert (t_a, it_a, tf_a) == (t_b, it_b, tf_b)


def test_a_run_of_steps_on_the_numpy_path_is_the_steps_one_at_a_time():
    net = network_from_dict(binary_tree(2, stenosis=True, seed=3, pts_per_cycle=51, cycles=1))
    a, b = Simulator(net, backend="numpy"), Simulator(net, backend="numpy")
    a.initialize()
    b.initialize()
    starts = a.dt * np.arange(0, 40, dtype=float)
    ys, ydots = a.run_steps(starts)
    ys_b, ydots_b = _one_at_a_time(b, starts)
    assert np.array_equal(ys, ys_b) and np.array_equal(ydots, ydots_b)
    assert a.t == b.t and np.array_equal(a.y, ys[-1])


@pytest.mark.parametrize("case", TIMED)
@pytest.mark.parametrize("steady", [False, True])
def test_time_values_over_a_column_of_times_are_those_at_each_time(case, steady):
    sim = Simulator(load_network(CASES / f"{case}.json"), backend="numpy")
    times = np.linspace(0.0, 2.5 * sim.period, 997) + 1e-4
    timed = [g.block for g in sim.assembly.groups if g.block.time_names]
    assert timed
    for block in timed:
        table = compiled._time_rows(block, times, steady)
        for m, t in enumerate(times.tolist()):
            at = block.varying_values(t, steady)
            assert set(at) == set(table)
            for name, value in at.items():
                # numpy's array power and exp may take SIMD code that rounds differently from
                # the scalar ones (1 ulp on AVX-512 machines, for the two-hill activation), so
                # the column agrees to a few ulp, not always to the bit
                np.testing.assert_allclose(table[name][m], np.broadcast_to(value, (block.n,)), rtol=1e-15,
                                           atol=0.0, err_msg=f"{block} {name} t={t}")


def test_a_run_that_diverges_says_when_and_keeps_the_state_before_it():
    sim = Simulator(load_network(CASES / "closedLoopHeart_withCoronaries.json"), backend="numba")
    sim.initialize()
    sim.step()
    sim.integrator.max_iter = 2  # the heart's steps take 4 iterations
    y, t = sim.y.copy(), sim.t
    with pytest.raises(NewtonDivergence, match="did not converge at t = ") as err:
        sim.run_steps(t + sim.dt * np.arange(0, 50, dtype=float))
    assert err.value.t == t
    assert np.array_equal(sim.y, y) and sim.t == t


def test_the_clock_is_k_dt_on_its_grid():
    """Steps on the grid k dt end on it (svZeroDSolver's clock), not at a sum of dt, which
    parts from it by more than 1e-12 s within 12,000 steps of 1 ms; half steps land on the
    grid of dt / 2; a clock set off the grid adds dt."""
    sim = Simulator(network_from_dict(binary_tree(1, pts_per_cycle=1001, cycles=1)), backend="numpy")
    sim.initialize()
    summed = 0.0
    for _ in range(12_000):
        sim.step()
        summed += sim.dt
    assert sim.t == 12_000 * sim.dt == 12.0
    assert abs(summed - 12.0) > 1e-12  # what the clock would have been
    sim.step(sim.dt / 2)
    sim.step(sim.dt / 2)
    assert sim.t == 24_002 * (sim.dt / 2)
    sim.t = 0.25 + 0.3 * sim.dt
    sim.step()
    assert sim.t == 0.25 + 0.3 * sim.dt + sim.dt
