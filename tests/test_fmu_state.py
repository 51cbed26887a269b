"""An FMU state is the whole state: any replay from it is bit-identical, in the same instance and in
another one whose fixed or tuned parameters differ, directly and through serialized bytes."""
from __future__ import annotations

import numpy as np
import pytest

from testkit.demo_network import demo_network
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.fmpy_host import open_slave
from rom2fmu.fmu.heart import build_heart_fmu
from rom2fmu.physics import MMHG

H = 0.001


@pytest.fixture(scope="module")
def heart(tmp_path_factory):
    path = tmp_path_factory.mktemp("state") / "heart.fmu"
    build_heart_fmu(path)
    return path


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    path = tmp_path_factory.mktemp("state") / "demo.fmu"
    build_fmu(demo_network(points_per_cycle=201, cycles=1), path)
    return path


def _drive(slave, name: str, k0: int, n: int, outputs: list[str], mean: float, swing: float,
           slopes: bool = False) -> np.ndarray:
    """n steps of H from step k0 with a sine input (and its derivative), the outputs after each."""
    rows = []
    for k in range(k0, k0 + n):
        slave.set(**{name: mean + swing * np.sin(8.0 * k * H)})
        if slopes:
            slave.set_derivative(name, 8.0 * swing * np.cos(8.0 * k * H))
        slave.fmu.doStep(k * H, H)
        rows.append(slave.get(outputs))
    return np.array(rows)


def test_heart_replays_with_its_own_period_in_another_instance(heart):
    """A heart state saved with period 1.0 s, restored into an instance initialised with the
    default 0.8 s: that instance then has period 1.0 (getReal and dynamics) and replays
    bit for bit what the first instance did, as does the first instance itself."""
    outputs = ["Q_ao", "P_lv", "Q_mv"]
    a = open_slave(heart, instance_name="a")
    a.initialize(period=1.0)
    _drive(a, "P_ao", 0, 300, outputs, 80 * MMHG, 15 * MMHG)
    state = a.fmu.getFMUstate()
    saved = a.fmu.serializeFMUstate(state)
    first = _drive(a, "P_ao", 300, 600, outputs, 80 * MMHG, 15 * MMHG)
    a.fmu.setFMUstate(state)
    assert np.array_equal(_drive(a, "P_ao", 300, 600, outputs, 80 * MMHG, 15 * MMHG), first)
    b = open_slave(heart, instance_name="b")
    b.initialize()
    assert b.get(["period"])[0] == 0.8
    other = _drive(b, "P_ao", 0, 300, outputs, 80 * MMHG, 15 * MMHG)
    b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(saved))
    assert b.get(["period"])[0] == 1.0
    assert np.array_equal(_drive(b, "P_ao", 300, 600, outputs, 80 * MMHG, 15 * MMHG), first)
    assert np.abs(other - first[:300]).max() > 1.0  # the two periods do give different beats
    a.fmu.freeFMUstate(state)
    a.free()
    b.free()


def test_network_state_carries_tuned_and_untuned_parameters(demo):
    """A state with an outlet resistance tuned, restored into an instance that never tuned it,
    and a state with the default, restored into an instance that tuned it: both replay what
    the saving instance did, bit for bit, input derivatives included."""
    outputs = ["P_in", "Q_RCR_left_iliac", "Q_RCR_right_iliac"]
    slaves = {name: open_slave(demo, instance_name=name) for name in ("tuned", "plain")}
    for s in slaves.values():
        s.initialize()
    slaves["tuned"].set(**{"RCR_left_iliac.Rd": 3000.0})
    for s in slaves.values():
        _drive(s, "Q_in", 0, 50, outputs, 80.0, 30.0, slopes=True)
    states = {name: s.fmu.getFMUstate() for name, s in slaves.items()}
    rd = {name: s.get(["RCR_left_iliac.Rd"])[0] for name, s in slaves.items()}
    expected = {name: _drive(s, "Q_in", 50, 100, outputs, 80.0, 30.0, slopes=True) for name, s in slaves.items()}
    assert np.abs(expected["tuned"] - expected["plain"]).max() > 1.0
    for saver, restorer in (("tuned", "plain"), ("plain", "tuned")):
        s = slaves[restorer]
        s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(slaves[saver].fmu.serializeFMUstate(states[saver])))
        assert s.get(["RCR_left_iliac.Rd"])[0] == rd[saver]
        assert np.array_equal(_drive(s, "Q_in", 50, 100, outputs, 80.0, 30.0, slopes=True), expected[saver])
    for name, s in slaves.items():
        s.fmu.freeFMUstate(states[name])
        s.free()
