"""What a rom2fmu network slave keeps beside its class: its files and its FMU states. Travels in
the FMU as ``resources/<package>/slave_state.py``.
"""
import copy
import json
import os

import numpy

from .slave_protocol import pack_state, unpack_state
from .solver.simulator import SimulatorState


_FILES = {}  # "spec", "network", "identity": read once (this package is this FMU's alone)


def read_files(resources):
    """interface.json, network.json and the FMU's identity (its content hash, as bytes)."""
    if not _FILES:
        with open(os.path.join(resources, "interface.json"), encoding="utf-8") as f:
            spec = json.load(f)
        with open(os.path.join(resources, "network.json"), encoding="utf-8") as f:
            network = json.load(f)
        _FILES.update(spec=spec, network=network, identity=spec["content_hash"].encode())
    return _FILES


def edited_network(data, paths_of_values, values):
    """A copy of the network's JSON ``data`` with each value written at each of its paths."""
    data = copy.deepcopy(data)
    for paths, value in zip(paths_of_values, values):
        for path in paths:
            target = data
            for key in path[:-1]:
                target = target[key]
            target[path[-1]] = value
    return data


class SavedState:
    """An FMU state: the solver's and every value the next step depends on (fixed parameters,
    the network they built, the inputs the solver's conditions hold, the mode and times)."""

    __slots__ = ("sim", "values", "slope", "invalid", "time", "t0", "stop", "mode", "applied", "built", "last",
                 "last_time", "error")

    def to_bytes(self, identity):
        meta = json.dumps({"values": self.values.tolist(), "slope": self.slope.tolist(),
                           "invalid": self.invalid.tolist(), "time": self.time, "t0": self.t0, "stop": self.stop,
                           "mode": self.mode, "applied": [[vr, v] for vr, v in self.applied.items()],
                           "built": list(self.built), "last": self.last.tolist(), "last_time": self.last_time}).encode()
        return pack_state(identity, len(meta).to_bytes(8, "little") + meta + self.sim.to_bytes())

    @classmethod
    def serialize(cls, identity, state):
        """pythonfmu's _fmu_state_to_bytes, which must not raise: empty bytes are refused when read."""
        try:
            return state.to_bytes(identity)
        except Exception:
            return b""

    @classmethod
    def deserialize(cls, identity, data):
        """pythonfmu's _fmu_state_from_bytes, which must not raise: fmi2SetFMUstate refuses an
        unusable state, saying why."""
        try:
            return cls.from_bytes(identity, bytes(data))
        except Exception as err:
            state = cls()
            state.error = f"{type(err).__name__}: {err}"
            return state

    @classmethod
    def from_bytes(cls, identity, data):
        payload = unpack_state(identity, data)
        size = int.from_bytes(payload[:8], "little")
        meta = json.loads(payload[8:8 + size].decode())
        state = cls()
        state.sim = SimulatorState.from_bytes(payload[8 + size:])
        state.values, state.slope = numpy.array(meta["values"]), numpy.array(meta["slope"])
        state.invalid = numpy.array(meta["invalid"], dtype=numpy.int8)
        state.time, state.t0, state.stop, state.mode = meta["time"], meta["t0"], meta["stop"], meta["mode"]
        state.applied, state.built, state.error = dict(meta["applied"]), tuple(meta["built"]), None
        state.last, state.last_time = numpy.array(meta["last"]), meta["last_time"]
        return state
