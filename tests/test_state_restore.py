"""Restoring a saved state reuses the factorisation it already holds or keeps, and still gives
the bits of the uninterrupted run; a parameter changed between save and restore is undone."""
from __future__ import annotations

import numpy as np
import pytest

from rom2fmu.network.svzerod_json import network_from_dict
from rom2fmu.solver import generalized_alpha
from rom2fmu.solver.simulator import Simulator, SimulatorState
from testkit.demo_network import demo_network
from testkit.trees import binary_tree

NETWORKS = {
    "stenosis": lambda: network_from_dict(binary_tree(3, stenosis=True, seed=4, pts_per_cycle=101, cycles=2)),
    "linear": lambda: demo_network(points_per_cycle=101, cycles=2),
}
#: step sizes of the replayed run, as fractions of the internal step: full steps, and the
#: shortened steps an FMU takes to land on a communication point
PATTERN = (1.0, 1.0, 0.25, 1.0, 0.75, 1.0, 1.0, 1.0)


class FactorCount:
    """Counts the Jacobian factorisations the numpy path takes."""

    def __init__(self, monkeypatch) -> None:
        self.n = 0
        original = generalized_alpha._Factor

        def counted(matrix):
            self.n += 1
            return original(matrix)

        monkeypatch.setattr(generalized_alpha, "_Factor", counted)


def started(kind: str, backend: str = "numpy") -> Simulator:
    sim = Simulator(NETWORKS[kind](), backend=backend)
    sim.initialize()
    for _ in range(9):
        sim.step()
    return sim


def run(sim: Simulator, repeats: int = 3) -> list[np.ndarray]:
    out = []
    for _ in range(repeats):
        for fraction in PATTERN:
            sim.step(sim.dt * fraction)
            out.append(np.concatenate((sim.y, sim.ydot, [sim.t])))
    return out


def assert_same(run_a: list[np.ndarray], run_b: list[np.ndarray]) -> None:
    assert len(run_a) == len(run_b)
    for a, b in zip(run_a, run_b):
        assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("kind", sorted(NETWORKS))
def test_replays_from_a_restore_equal_the_uninterrupted_run_bit_for_bit(kind, monkeypatch):
    count = FactorCount(monkeypatch)
    sim = started(kind)
    saved = sim.get_state()
    wire = saved.to_bytes()
    before = count.n
    expected = run(sim)
    # the stenoses make the uninterrupted run refactorise (a linear one only on a new dt)
    assert count.n - before >= (4 if kind == "stenosis" else 1)
    for fraction in PATTERN:  # the implicit coupling's pattern: restore, a step, restore...
        sim.set_state(saved)
        sim.step(sim.dt * fraction)
    before = count.n
    sim.set_state(saved)
    assert count.n == before  # the saved factorisation is one the simulator keeps
    assert_same(run(sim), expected)
    before = count.n
    sim.set_state(saved)  # after a long replay: kept no more (stenosis), or still (linear)
    assert count.n - before == (1 if kind == "stenosis" else 0)
    assert_same(run(sim), expected)
    fresh = Simulator(NETWORKS[kind](), backend="numpy")  # never initialised
    fresh.set_state(SimulatorState.from_bytes(wire))
    assert_same(run(fresh), expected)
    # a state saved after the replay equals the one saved in the first run, bit for bit
    sim.set_state(saved)
    assert sim.get_state().to_bytes() == wire


@pytest.mark.parametrize("kind", sorted(NETWORKS))
def test_a_parameter_changed_between_save_and_restore_is_undone(kind, monkeypatch):
    count = FactorCount(monkeypatch)
    sim = started(kind)
    sim.set_parameter("RCR_1" if kind == "stenosis" else "RCR_left_iliac", "Rd", 1500.0)
    outlet = "RCR_0" if kind == "stenosis" else "RCR_right_iliac"
    own = sim.get_parameter(outlet, "Rp")
    sim.step()
    saved = sim.get_state()  # one parameter tuned before the save, the outlet's Rp not
    expected = run(sim)

    sim.set_state(saved)
    sim.set_parameter(outlet, "Rp", 3.0 * own)
    changed = run(sim)
    assert not np.array_equal(changed[-1], expected[-1])  # the change matters
    before = count.n
    sim.set_state(saved)
    assert count.n == before + 1  # new parameters: a new factorisation, none of the kept ones
    assert sim.get_parameter(outlet, "Rp") == own
    assert_same(run(sim), expected)

    # a parameter the state carries, changed after the save, gets the saved value back
    sim.set_state(saved)
    sim.set_parameter("RCR_1" if kind == "stenosis" else "RCR_left_iliac", "Rd", 900.0)
    run(sim, repeats=1)
    sim.set_state(saved)
    assert_same(run(sim), expected)


@pytest.mark.parametrize("kind", sorted(NETWORKS))
def test_the_compiled_path_replays_from_a_restore_bit_for_bit(kind):
    pytest.importorskip("numba")
    sim = started(kind, "numba")
    saved = sim.get_state()
    expected = run(sim)
    for fraction in PATTERN:
        sim.set_state(saved)
        sim.step(sim.dt * fraction)
    sim.set_state(saved)
    assert_same(run(sim), expected)
    fresh = Simulator(NETWORKS[kind](), backend="numba")
    fresh.set_state(SimulatorState.from_bytes(saved.to_bytes()))
    assert_same(run(fresh), expected)
