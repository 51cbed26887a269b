"""Every kind of FMU rom2fmu writes, attacked as an FMI tester would: no crash, the right status.

Kinds: the demo network, a calibrated VMR network, external outlets, a pressure inlet, the heart,
an RCR and a coupled loop (heart and demo network as one FMU). Each is driven by a C master with
every FMI call in and out of order (its own process: a crash is a missing "done", not a dead
test run), checked by the FMU Compliance Checker and fmpy validate, measured by the same master
for memory over 1000 instantiate/free cycles and 10,000 state saves, and, through fmpy's raw
fmi2 functions, made to fail inside.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import fmpy
import numpy as np
import pytest

from testkit.demo_network import demo_network
from rom2fmu.fmu.couple import couple
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.heart import build_heart_fmu
from rom2fmu.fmu.outlet import build_rcr_fmu
from rom2fmu.fmu.packaging import FMI_HEADERS
from fmpy.validation import validate_fmu
from rom2fmu.network.svzerod_json import load_network

HERE = Path(__file__).resolve().parent
FMU_CHECK = HERE.parents[1] / "shared" / "tools" / "fmuCheck.linux64"
KINDS = ["demo", "vmr", "external", "pressure", "heart", "rcr", "coupled"]


def _demo():
    return demo_network(points_per_cycle=201, cycles=1)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """kind -> FMU path, built on first use."""
    folder, built = tmp_path_factory.mktemp("kinds"), {}

    def get(kind: str, shared_data: Path | None = None) -> Path:
        if kind not in built:
            path = folder / f"{kind}.fmu"
            if kind == "demo":
                build_fmu(_demo(), path)
            elif kind == "vmr":
                build_fmu(load_network(shared_data / "vmr_calibrated_0d" / "0104_0001_optimal_from_0d.json"), path)
            elif kind == "external":
                build_fmu(_demo(), path, outlets_external=True)
            elif kind == "pressure":
                build_fmu(_demo(), path, inlet_pressure=True)
            elif kind == "heart":
                build_heart_fmu(path)
            elif kind == "coupled":
                couple(get("heart"), get("demo"), path, mode="monolithic")
            else:
                build_rcr_fmu(path)
            built[kind] = path
        return built[kind]
    return get


def _fmu(fmus, kind: str, request) -> Path:
    return fmus(kind, request.getfixturevalue("shared_data") if kind == "vmr" else None)


@pytest.fixture(scope="module")
def attack_host(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("attack") / "attack_host"
    subprocess.run(["cc", "-O1", "-o", str(exe), str(HERE / "fmu_attack" / "attack_host.c"), f"-I{FMI_HEADERS}", "-ldl"],
                   check=True, capture_output=True, timeout=120)
    return exe


#: What the C master must see: statuses (0 ok, 3 error) and yes/no answers (1 yes).
EXPECTED = {
    "instantiate_model_exchange_is_null": 1, "instantiate_wrong_guid_is_null": 1, "instantiate": 1,
    "instantiate_missing_resources_is_null": 1, "get_real_before_initialization": 3,
    "terminate_before_initialization": 3, "debug_logging_unknown_category": 3, "debug_logging_known_category": 0,
    "setup_experiment": 0, "enter_initialization": 0, "exit_initialization": 0,
    **{f"{op}_real_undeclared_{vr}": 3 for op in ("get", "set") for vr in (4294967295, 0x60000000, 0x40000000)},
    **{f"{op}_{kind}_{n}": 3 if n else 0 for op in ("get", "set") for kind in ("integer", "boolean", "string")
       for n in (0, 1)},
    "get_state": 0, "get_state_again": 0, "get_state_updates_in_place": 1, "set_state_null": 3,
    "set_state_foreign": 3, "serialized_size": 0, "serialize_too_small": 3, "serialize": 0,
    "deserialize_garbage": 3, "deserialize_header_only": 3, "deserialize_truncated": 3, "deserialize_foreign": 3,
    "deserialize_null": 3, "deserialize": 0, "second_instance": 1, "set_state_of_a_in_b": 0, "step_b": 0,
    "free_state_of_a_in_b": 0, "free_state_null": 0, "set_input": 0, "step": 0, "step_past_stop_time": 3,
    "set_state_back": 0, "step_after_restore": 0, "free_state": 0, "set_state_freed": 3, "terminate": 0,
    "set_input_after_terminate": 3, "set_derivative_after_terminate": 3, "step_after_terminate": 3,
    "terminate_again": 3, "get_real_after_terminate": 0,
}


def _attack(attack_host, path: Path, tmp_path: Path, *memory: int) -> subprocess.CompletedProcess:
    """The C master on ``path`` (its checks, or with ``memory`` = (cycles, saves) its memory figures).
    The value it sets: the first input, or for a loop without inputs the first tunable parameter."""
    md = fmpy.read_model_description(str(path))
    unzipped = fmpy.extract(str(path), unzipdir=str(tmp_path / "x"))
    settable = [v for v in md.modelVariables if v.causality == "input"] or [
        v for v in md.modelVariables if v.variability == "tunable"]
    return subprocess.run([str(attack_host), unzipped, md.coSimulation.modelIdentifier, md.guid,
                           str(settable[0].valueReference), *map(str, memory)],
                          capture_output=True, text=True, timeout=600, env={"PATH": "/usr/bin:/bin"})


@pytest.mark.parametrize("kind", KINDS)
def test_a_c_master_cannot_crash_it(fmus, attack_host, kind, request, tmp_path):
    proc = _attack(attack_host, _fmu(fmus, kind, request), tmp_path)
    lines = proc.stdout.split("\n")
    assert proc.returncode == 0 and "done" in lines, proc.stdout[-2000:] + proc.stderr[-3000:]
    got = {name: int(value) for name, value in (line.split() for line in lines if " " in line)}
    assert got == EXPECTED, proc.stderr[-3000:]
    for expected in ("is for co-simulation only", "is not this FMU's", "not this FMU's resources folder",
                     "called before fmi2EnterInitializationMode", "unknown log category nonsense",
                     "value reference 4294967295 is not declared", "the FMU has Real variables only",
                     "no state given (NULL)", "not a state of this FMU", "the state needs",
                     "not a rom2fmu FMU state", "fewer bytes than a state's header", "truncated or padded",
                     "a state of another FMU", "past the stop time 0.01", "fmi2Terminate called in terminated"):
        assert expected in proc.stderr, expected


@pytest.mark.parametrize("kind", [k if k == "demo" else pytest.param(k, marks=pytest.mark.benchmark_heavy)
                                  for k in KINDS])
def test_memory_is_flat_under_a_c_master(fmus, attack_host, kind, request, tmp_path):
    """1000 instantiate/initialise/step/free cycles beside a live instance, then 10,000 saves into
    one state slot: the resident set grows by under 2 MB and not at all (the slot is updated in
    place). Measured: 1.3-1.4 MB per 1000 cycles on the demo, heart and coupled loop (most of it
    pythonfmu 0.7's fmi2Instantiate, which leaks the repr of each class it inspects and the
    resources path it puts on sys.path: about 1 KB a call), 0 for the saves; before the fixes,
    52 KB a cycle and 3.6 KB a save. About 25 s a kind: the demo runs by default, the rest with
    --run-heavy."""
    proc = _attack(attack_host, _fmu(fmus, kind, request), tmp_path, 1000, 10000)
    assert proc.returncode == 0 and "done" in proc.stdout, proc.stdout[-2000:] + proc.stderr[-3000:]
    got = {name: int(value) for name, value in (line.split() for line in proc.stdout.splitlines() if " " in line)}
    assert got["cycles_kB"] < 2000 and got["saves_kB"] < 200 and got["same_state"] == 1, got


@pytest.mark.parametrize("kind", KINDS)
def test_compliance_checker_and_fmpy_validate(fmus, kind, request, tmp_path):
    path = _fmu(fmus, kind, request)
    assert validate_fmu(str(path)) == []
    if not FMU_CHECK.is_file():
        pytest.skip(f"{FMU_CHECK} is absent")
    proc = subprocess.run([str(FMU_CHECK), "-h", "0.001", "-s", "0.05", "-o", str(tmp_path / "out.csv"),
                           "-e", str(tmp_path / "log.txt"), str(path)], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path)
    log = (tmp_path / "log.txt").read_text(errors="replace")
    assert proc.returncode == 0, log[-3000:]
    assert "[ERROR]" not in log and "[FATAL]" not in log, log[-3000:]
    rows = (tmp_path / "out.csv").read_text().strip().splitlines()
    assert len(rows) >= 50  # it ran the whole 50 ms
    values = np.array([[float(x) for x in row.split(",")] for row in rows[1:]])
    assert np.isfinite(values).all()


_INSIDE = textwrap.dedent('''
    """Run in a child process: fmpy's raw fmi2 functions, and a failure inside the slave."""
    import ctypes, gc, json, sys
    import fmpy
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave, fmi2FMUstate

    def status(call):
        try:
            call()
        except FMICallException as err:
            return err.status
        return 0

    def rss():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * 4096 / 1e6

    path, cycles, saves = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    md = fmpy.read_model_description(path)
    unzipped = fmpy.extract(path)
    def slave(name):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        return s
    out = {}
    a = slave("a")
    c = a.component
    vr = (ctypes.c_uint * 1)(0)
    out["getInteger"] = status(lambda: a.fmi2GetInteger(c, vr, 1, (ctypes.c_int * 1)()))
    out["setString"] = status(lambda: a.fmi2SetString(c, vr, 1, (ctypes.c_char_p * 1)(b"x")))
    out["getReal_high"] = status(lambda: a.getReal([4294967295]))
    out["deserialize_garbage"] = status(lambda: a.deSerializeFMUstate(b"R2FSTATE" + bytes(200)))
    out["step"] = status(lambda: a.doStep(0.0, 0.001))
    # the same FMU's slave fails inside: the instance goes to the error state, the process lives on
    (obj,) = [o for o in gc.get_objects() if type(o).__name__ == "Rom2fmuNetworkSlave" and o.instance_name == "a"]
    def broken():
        raise MemoryError("injected")
    obj.sim.get_state = broken
    out["getFMUstate_failing"] = status(lambda: a.getFMUstate())
    del obj
    out["step_in_error_state"] = status(lambda: a.doStep(0.001, 0.001))
    out["getReal_in_error_state"] = status(lambda: a.getReal([0]))
    out["reset"] = status(a.reset)
    out["step_after_reset"] = status(lambda: (a.setupExperiment(startTime=0.0), a.enterInitializationMode(),
                                              a.exitInitializationMode(), a.doStep(0.0, 0.001)))
    # memory: instantiate/free cycles beside a live instance, and saving into one state slot
    def cycle():
        s = slave("cycle")
        s.doStep(0.0, 0.001)
        s.terminate()
        s.freeInstance()
    for _ in range(20):
        cycle()
    before = rss()
    for _ in range(cycles):
        cycle()
    out["cycles_MB"] = rss() - before
    state = fmi2FMUstate()
    for _ in range(20):
        a.fmi2GetFMUstate(c, ctypes.byref(state))
    first, before = state.value, rss()
    for _ in range(saves):
        a.fmi2GetFMUstate(c, ctypes.byref(state))
    out["saves_MB"], out["same_state"] = rss() - before, state.value == first
    a.terminate()
    a.freeInstance()
    print(json.dumps(out))
''')


@pytest.mark.parametrize("kind", ["demo", "heart"])
def test_failures_inside_and_memory_through_fmpy(fmus, kind, request, tmp_path):
    """fmpy's raw fmi2 calls: undeclared and typeless accesses are refused; an exception inside
    the slave is an fmi2Error and the error state (until reset), not a crash; 200
    instantiate/free cycles and 2000 saves into one state return their memory (pythonfmu 0.7
    rebuilt the slave class per instance: 13 MB per 200 cycles on the demo; each save
    allocated a new state: 3.6 KB per call)."""
    script = tmp_path / "inside.py"
    script.write_text(_INSIDE)
    proc = subprocess.run([sys.executable, str(script), str(_fmu(fmus, kind, request)), "200", "2000"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert {k: out[k] for k in ("getInteger", "setString", "getReal_high", "deserialize_garbage", "step",
                                "getFMUstate_failing", "step_in_error_state", "getReal_in_error_state", "reset",
                                "step_after_reset")} == {
        "getInteger": 3, "setString": 3, "getReal_high": 3, "deserialize_garbage": 3, "step": 0,
        "getFMUstate_failing": 3, "step_in_error_state": 3, "getReal_in_error_state": 0, "reset": 0,
        "step_after_reset": 0}
    assert "_get_fmu_state failed unexpectedly (MemoryError: injected)" in proc.stdout
    assert out["cycles_MB"] < 3.0, out
    assert out["saves_MB"] < 1.0 and out["same_state"], out


def test_physical_parameters_have_a_minimum(fmus, request):
    from rom2fmu.fmu.fmpy_host import open_slave

    s = open_slave(fmus("demo"))
    s.initialize()
    md = fmpy.read_model_description(str(fmus("demo")))
    mins = {v.name: v.min for v in md.modelVariables}
    assert mins["RCR_left_iliac.Rd"] == mins["RCR_left_iliac.C"] == "0.0" and mins["Q_in"] is None
    before = s.get(["RCR_left_iliac.Rd"])
    with pytest.raises(fmpy.fmi1.FMICallException):
        s.set(**{"RCR_left_iliac.Rd": -1.0})
    assert s.get(["RCR_left_iliac.Rd"]) == before
    assert any("is below its minimum 0.0" in m for _, m in s.messages)
    s.free()
    heart = fmpy.read_model_description(str(fmus("heart")))
    units = {v.name: v.unit for v in heart.modelVariables}
    assert units["LV.Emax"] == "dyn/cm5" and units["LV.Vrd"] == "mL" and units["period"] == "s"
    assert all(math.isclose(float(v.min), 0.0) for v in heart.modelVariables if v.name in ("LV.Emax", "period"))
