"""The network FMU's instances under fmpy: two at once, load/free/load, rollback and replay,
misuse, failing steps, reset, release."""
from __future__ import annotations

import gc
import math
import sys

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.fmpy_host import open_slave, simulate
from tests.test_fmu_simulation import OUTPUTS, demo_variant, held_mean_inflow, run_slave


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    path = tmp_path_factory.mktemp("fmu") / "demo.fmu"
    build_fmu(demo_variant(), path)
    return path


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
    build_fmu(demo_variant(Rd=1500.0), other)
    a, b = open_slave(demo, instance_name="a"), open_slave(other, instance_name="b")
    a.initialize()
    b.initialize()
    out_a, out_b = run_slave(a, 30, 0.005), run_slave(b, 30, 0.005)
    # each FMU's slave runs from its own module (pitfall: sys.modules is shared by all FMUs;
    # an FMU of identical content loaded earlier in the process shares its identical module)
    names = [open(f"{x.unzipdir}/resources/slavemodule.txt").read() for x in (a, b)]
    for s in (a, b):
        s.free()
    assert names[0] != names[1] and sys.modules[names[0]] is not sys.modules[names[1]]
    packages = {n for n in sys.modules if n.startswith("rom2fmu_core_") and "." not in n}
    assert len(packages) >= 2
    for net, got in ((demo_variant(), out_a), (demo_variant(Rd=1500.0), out_b)):
        np.testing.assert_allclose(got, held_mean_inflow(net, 30), rtol=1e-12)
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
    build_fmu(demo_variant(), path, with_loader=False)
    s = open_slave(path, logging=True)
    s.initialize()
    held = run_slave(s, 5, 0.005)
    s.set(Q_in=math.nan)  # pythonfmu's own binary cannot return an error here ...
    assert _status(lambda: s.fmu.doStep(0.025, 0.005)) == 2  # ... so the next step is refused
    s.free()
    # Q_in keeps its start value (the mean) over every step
    np.testing.assert_allclose(held, held_mean_inflow(demo_variant(), 5), rtol=1e-12)


def test_reset_starts_over(demo):
    s = open_slave(demo)
    s.initialize()
    first = run_slave(s, 10, 0.005)
    s.fmu.reset()  # a fresh slave object: the loader fetches its new arrays
    s.initialize()
    assert np.array_equal(run_slave(s, 10, 0.005), first)
    s.free()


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
