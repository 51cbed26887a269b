"""The coupling FMU (``couple(..., mode="implicit")``, ``rom2fmu.fmu.coupling_fmu``): parts carried
inside one FMU whose doStep couples them. Implicitly (every part saves its state) it is the
monolithic model's discretisation: against the same heart and network solved as one network by
rom2fmu's solver. A third-party part (a pythonfmu Windkessel made here) that cannot save its
state is coupled explicitly with a warning naming it; a part that fails names itself, the time,
the coupling state and the fixes in the coupled FMU's message."""
from __future__ import annotations

import json
import logging
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import fmpy.validation
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave

from rom2fmu.closed_loop.compose import closed_loop_network, cosimulation_start
from rom2fmu.closed_loop.heart import HeartParameters
from rom2fmu.closed_loop.reference import run_monolithic
from rom2fmu.errors import InputError
from rom2fmu.fmu.couple import couple
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.heart import build_heart_fmu
from rom2fmu.network.svzerod_json import load_network, network_from_dict
from rom2fmu.physics import MMHG
from testkit.demo_network import demo_network
from testkit.libcosim import libcosim_values

CAPS = ["RCR_left_iliac", "RCR_right_iliac"]
FMU_CHECK = Path(__file__).resolve().parents[2] / "shared/tools/fmuCheck.linux64"

WINDKESSEL = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status


class Windkessel(Fmi2Slave):
    """RCR outlet, P_in = P_c + Rp Q_in, C dP_c/dt = Q_in - (P_c - Pd) / Rd (implicit Euler);
    refuses any step that ends after t_fail."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.Q_in, self.P_in, self.P_c = 0.0, 0.0, 1.0e5
        self.Rp, self.C, self.Rd, self.Pd, self.t_fail = 100.0, 6e-4, 1000.0, 0.0, 1e9
        self.register_variable(Real("Q_in", causality=Fmi2Causality.input))
        self.register_variable(Real("P_in", causality=Fmi2Causality.output))
        self.register_variable(Real("P_c", causality=Fmi2Causality.local))
        for name in ("Rp", "C", "Rd", "Pd", "P_c0", "t_fail"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))

    P_c0 = property(lambda self: self.P_c, lambda self, value: setattr(self, "P_c", value))

    def exit_initialization_mode(self):
        self.P_in = self.P_c + self.Rp * self.Q_in

    def do_step(self, current_time, step_size):
        if current_time + step_size > self.t_fail:
            self.log("the Windkessel refuses to go past t_fail", Fmi2Status.discard)
            return False
        k = step_size / (self.Rd * self.C)
        self.P_c = (self.P_c + step_size / self.C * self.Q_in + k * self.Pd) / (1.0 + k)
        self.P_in = self.P_c + self.Rp * self.Q_in
        return True
'''


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("coupling")
    build_heart_fmu(d / "heart.fmu")
    build_fmu(demo_network(), d / "net.fmu")
    build_fmu(demo_network(), d / "netx.fmu", outlets_external=True)
    (d / "windkessel.py").write_text(WINDKESSEL)
    pythonfmu = Path(sys.executable).with_name("pythonfmu")
    for flavour, flags in (("plain", []), ("stateful", ["--handle-state"])):
        subprocess.run([str(pythonfmu), "build", "-f", str(d / "windkessel.py"), "-d", str(d / flavour),
                        "--no-external-tool", *flags], check=True, capture_output=True)
    return d


@pytest.fixture(scope="module")
def loop(fmus):
    """The implicit coupling FMU of the heart and the built-in network."""
    return couple(fmus / "heart.fmu", fmus / "net.fmu", fmus / "loop.fmu", mode="implicit")


@pytest.fixture(scope="module")
def windkessel_loops(fmus):
    """flavour -> (the coupling FMU of the heart, the network with external outlets and the pythonfmu
    Windkessel of that flavour on each outlet, the warnings its writing logged)."""
    loops = {}
    for flavour in ("plain", "stateful"):
        records: list[logging.LogRecord] = []
        handler = logging.Handler(logging.WARNING)
        handler.emit = records.append
        logging.getLogger("rom2fmu").addHandler(handler)
        try:
            outlets = {cap: fmus / flavour / "Windkessel.fmu" for cap in CAPS}
            path = couple(fmus / "heart.fmu", fmus / "netx.fmu", fmus / f"{flavour}.fmu", outlets=outlets)
        finally:
            logging.getLogger("rom2fmu").removeHandler(handler)
        loops[flavour] = path, "\n".join(r.getMessage() for r in records)
    return loops


def _reference(network, t_end, names):
    p = HeartParameters()
    mono = closed_loop_network(network, p, initial_condition=cosimulation_start(network, p))
    nodes = {f"network.P_{v.outlet_bc}": f"pressure:{v.name}:{v.outlet_bc}" for v in network.vessels if v.outlet_bc}
    tm, ref = run_monolithic(mono, t_end, 1e-3, list(nodes.values()))
    return tm, {k: ref[n] for k, n in nodes.items() if k in names or not names}


def _implicit_error(network, loop, beats):
    """Largest cap pressure difference [mmHg] over ``beats`` beats at 1 ms between the implicit
    coupling FMU ``loop`` run by fmpy and the monolithic reference; and the run."""
    t_end = beats * HeartParameters().period
    tm, ref = _reference(network, t_end, [])
    r = fmpy.simulate_fmu(str(loop), stop_time=t_end, output_interval=1e-3,
                          output=list(ref) + ["coupling.iterations", "coupling.mismatch", "network.P_in"])
    assert r["time"][-1] == pytest.approx(t_end)
    err = max(float(np.max(np.abs(r[k] - np.interp(r["time"], tm, v)))) for k, v in ref.items()) / MMHG
    return err, r


def test_implicit_coupling_fmu_is_the_monolithic_model(loop):
    """Built-in bifurcation, one beat at 1 ms: 2.3e-4 mmHg from the reference at the default
    tolerance 1e-5; every step converged within it; what it declares is what it does."""
    err, r = _implicit_error(demo_network(), loop, 1)
    assert err < 1e-3
    passes = r["coupling.iterations"][1:]
    assert passes.min() >= 1 and passes.max() <= 30 and passes.mean() < 3.0
    assert r["coupling.mismatch"].max() <= 1e-5
    md = fmpy.read_model_description(str(loop))
    assert md.coSimulation.canGetAndSetFMUstate and not md.coSimulation.canSerializeFMUstate
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["network.P_RCR_left_iliac"] == "dyn/cm2" and units["heart.Q_ao"] == "mL/s"
    assert {"heart.LV.Emax", "network.RCR_left_iliac.Rp", "coupling.tolerance", "coupling.max_iterations",
            "coupling.iterations", "coupling.mismatch"} <= set(units)
    assert "heart.P_ao" not in units and "network.Q_in" not in units  # connected inputs are the coupling's
    names = zipfile.ZipFile(loop).namelist()
    assert {n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") > 1} == {"linux64"}
    assert fmpy.validation.validate_fmu(str(loop)) == []


def test_state_of_the_coupling_fmu_restores_every_part(loop, tmp_path):
    """canGetAndSetFMUstate="true" is true: ten steps after a restored state are the same ten steps."""
    md = fmpy.read_model_description(str(loop))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(loop), unzipdir=str(tmp_path / "x")),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="loop")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    watch = [vr["network.P_RCR_left_iliac"], vr["heart.Q_ao"]]
    for k in range(150):
        fmu.doStep(k * 1e-3, 1e-3)
    state = fmu.getFMUstate()
    first = []
    for k in range(150, 160):
        fmu.doStep(k * 1e-3, 1e-3)
        first.append(fmu.getReal(watch))
    fmu.setFMUstate(state)
    again = []
    for k in range(150, 160):
        fmu.doStep(k * 1e-3, 1e-3)
        again.append(fmu.getReal(watch))
    fmu.freeFMUstate(state)
    fmu.terminate()
    fmu.freeInstance()
    assert np.ptp(np.array(first)[:, 1]) > 1.0  # the aortic flow moves over these steps
    np.testing.assert_allclose(again, first, rtol=1e-12)


@pytest.mark.skipif(not FMU_CHECK.is_file(), reason="../shared/tools/fmuCheck.linux64 not present")
@pytest.mark.parametrize("step", [5e-4, 1e-3, 2.5e-3])
def test_coupling_fmu_passes_the_compliance_checker(loop, tmp_path, step):
    out = tmp_path / "out.csv"
    proc = subprocess.run([str(FMU_CHECK), "-h", repr(step), "-s", "0.01", "-o", str(out), str(loop)],
                          capture_output=True, text=True, timeout=300)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "[ERROR]" not in log and "[FATAL]" not in log, log[-2000:]
    header = out.read_text().splitlines()[0].replace('"', "").split(",")
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert rows[-1, 0] == pytest.approx(0.01)
    p_in = rows[:, header.index("network.P_in")] / MMHG
    assert np.all((p_in > 50) & (p_in < 150))


def test_libcosimpy_runs_the_coupling_fmu(loop):
    """OSP's libcosim (its own FMI loader) gives fmpy's values."""
    r = fmpy.simulate_fmu(str(loop), stop_time=0.1, output_interval=1e-3, output=["network.P_RCR_left_iliac"])
    got = libcosim_values(loop, "network.P_RCR_left_iliac", step=1e-3, every=25, count=4)
    np.testing.assert_allclose(got, r["network.P_RCR_left_iliac"][25::25], rtol=1e-9)


def _outlet_values():
    """The demo network's own RCR values, and each outlet's pressure in the steady start."""
    net = demo_network()
    start = cosimulation_start(net, HeartParameters())
    bcs = {bc.name: bc.values for bc in net.boundary_conditions}
    out = {}
    for v in net.vessels:
        if v.outlet_bc in CAPS:
            q = start[f"flow:{v.name}:{v.outlet_bc}"]
            rcr = bcs[v.outlet_bc]
            out[v.outlet_bc] = {"Rp": rcr["Rp"], "C": rcr["C"], "Rd": rcr["Rd"], "Pd": rcr["Pd"],
                                "P_c0": rcr["Pd"] + q * rcr["Rd"]}
    return out


def _run(loop, t_end, extra=None):
    values = {f"{cap}.{k}": x for cap, v in _outlet_values().items() for k, x in v.items()}
    return fmpy.simulate_fmu(str(loop), stop_time=t_end, output_interval=1e-3, start_values={**values, **(extra or {})},
                             output=[f"{c}.P_in" for c in CAPS] + ["coupling.iterations", "coupling.mismatch"])


def test_third_party_part_without_state_is_coupled_explicitly(fmus, tmp_path, windkessel_loops):
    """A pythonfmu Windkessel with canGetAndSetFMUstate="false" on each outlet: explicit
    Gauss-Seidel with a warning naming the part, against the same Windkessel that can save its
    state coupled implicitly: 0.61 mmHg apart at 1 ms over half a beat, 0.97 mmHg with
    relaxation 0.5 (measured: relaxation adds lag to a loop that is stable without it); the FMU
    says it cannot save its state."""
    plain, warnings = windkessel_loops["plain"]
    assert "parts RCR_left_iliac, RCR_right_iliac cannot save their state" in warnings
    assert "plain/Windkessel.fmu" in warnings and "coupled explicitly" in warnings
    assert "cannot save" not in windkessel_loops["stateful"][1]
    md = fmpy.read_model_description(str(plain))
    assert not md.coSimulation.canGetAndSetFMUstate
    assert "explicit Gauss-Seidel" in md.description
    implicit = windkessel_loops["stateful"][0]
    assert fmpy.read_model_description(str(implicit)).coSimulation.canGetAndSetFMUstate
    t_end = 0.4
    ref = _run(implicit, t_end)
    assert ref["coupling.mismatch"].max() <= 1e-5
    errors = {}
    for relaxation in (1.0, 0.5):
        r = _run(plain, t_end, {"coupling.relaxation": relaxation})
        assert r["time"][-1] == pytest.approx(t_end) and np.all(r["coupling.iterations"][1:] == 1)
        errors[relaxation] = max(float(np.max(np.abs(r[f"{c}.P_in"] - ref[f"{c}.P_in"]))) for c in CAPS) / MMHG
    assert np.ptp(ref["RCR_left_iliac.P_in"]) / MMHG > 20
    assert errors[1.0] < 0.7 and errors[0.5] < 1.2, errors
    with pytest.raises(InputError, match="cannot save its state, so it cannot be coupled implicitly"):
        from rom2fmu.fmu.coupling_fmu import coupling_fmu

        coupling_fmu({"a": fmus / "plain" / "Windkessel.fmu"}, [], tmp_path / "x.fmu", scheme="implicit")
    with pytest.raises(InputError, match="relaxation"):
        couple(fmus / "heart.fmu", fmus / "net.fmu", tmp_path / "y.fmu", mode="explicit", relaxation=0.5)


def _step_until_failure(loop, tmp_path, start_values, capfd):
    """Drive ``loop`` at 1 ms until a doStep fails; the coupled FMU's message and the time."""
    md = fmpy.read_model_description(str(loop))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(loop), unzipdir=str(tmp_path / loop.stem)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="loop")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    values = {f"{cap}.{k}": x for cap, v in _outlet_values().items() for k, x in v.items()}
    for name, value in {**values, **start_values}.items():
        fmu.setReal([vr[name]], [value])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    capfd.readouterr()
    failed_at = None
    for k in range(100):
        try:
            fmu.doStep(k * 1e-3, 1e-3)
        except fmpy.fmi1.FMICallException:
            failed_at = k * 1e-3
            break
    fmu.freeInstance()
    return capfd.readouterr().out, failed_at


@pytest.mark.parametrize("flavour", ["stateful", "plain"])
def test_a_failing_part_is_named_with_the_time_the_coupling_state_and_the_fixes(windkessel_loops, tmp_path, capfd,
                                                                               flavour):
    loop = windkessel_loops[flavour][0]
    message, failed_at = _step_until_failure(loop, tmp_path, {"RCR_right_iliac.t_fail": 0.0305}, capfd)
    assert failed_at == pytest.approx(0.03)
    assert "fmi2DoStep at t=0.03" in message and "part RCR_right_iliac could not take its step" in message
    assert "the Windkessel refuses to go past t_fail" in message  # the part's own words
    assert "take a smaller step" in message and "rom2fmu couple --mode monolithic" in message
    if flavour == "stateful":
        assert "implicit coupling, pass 1" in message
    else:
        assert "explicit coupling" in message and "coupling.relaxation < 1" in message
        assert "couple implicitly" in message and "the FMU is in the error state" in message


def test_a_step_that_does_not_converge_says_where(windkessel_loops, tmp_path, capfd):
    loop = windkessel_loops["stateful"][0]
    message, failed_at = _step_until_failure(loop, tmp_path, {"coupling.max_iterations": 1.0}, capfd)
    assert failed_at == 0.0
    assert "the implicit coupling did not converge in 1 passes" in message
    assert "largest relative mismatch" in message and " -> " in message and "tolerance 1e-05" in message
    assert "raise coupling.max_iterations" in message and "take a smaller step" in message


NETWORKS = {"0075_1001": "vmr_0075_1001/0075_1001_standard_0d.json",
            "0104_0001": "vmr_calibrated_0d/0104_0001_optimal_from_0d.json"}


@pytest.mark.benchmark_heavy
@pytest.mark.parametrize("name", ["demo", "0075_1001", "0104_0001"])
def test_implicit_coupling_fmu_on_real_networks(fmus, tmp_path, shared_data, name):
    """Three beats at 1 ms through fmpy, against the same loop as one network: measured 1.2e-4 mmHg
    (demo), 5.9e-4 (VMR 0075_1001), 5.6e-4 (VMR 0104_0001), 1.8-1.9 passes per step;
    physiological pressures in the last beat."""
    if name == "demo":
        from rom2fmu.cli import main

        assert main(["demo", "-o", str(tmp_path / "net.fmu"), "--quiet"]) == 0
        network = network_from_dict(json.loads(zipfile.ZipFile(tmp_path / "net.fmu").read("resources/network.json")))
    else:
        network = load_network(shared_data / NETWORKS[name])
        build_fmu(network, tmp_path / "net.fmu")
    loop = couple(fmus / "heart.fmu", tmp_path / "net.fmu", tmp_path / "loop.fmu", mode="implicit")
    err, r = _implicit_error(network, loop, 3)
    print(f"{name}: {err:.3g} mmHg, {r['coupling.iterations'][1:].mean():.2f} passes per step")
    assert err < 2e-3
    last = r["time"] >= r["time"][-1] - HeartParameters().period
    p_in = r["network.P_in"][last] / MMHG
    assert 90 < p_in.max() < 150 and 50 < p_in.min() < 100


def test_interface_newton_converges_where_fixed_point_iteration_diverges():
    """The coupling FMU's scheme on a linear 2-port coupling with a stiff port (gain 50 around the
    loop: fixed-point iteration multiplies the error by 50 per pass): the finite-difference
    Jacobian makes the first step converge after its 2 difference passes and one correction, and
    Broyden's carried Jacobian every later step in one correction."""
    import importlib.util

    from rom2fmu.fmu.packaging import TEMPLATES

    spec = importlib.util.spec_from_file_location("coupling_scheme", TEMPLATES / "coupling_scheme.py")
    scheme = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(scheme)
    a = np.array([[0.0, -50.0], [-1.0, 0.0]])  # y1 = -50 u2 + b1, y2 = -u1 + b2
    newton = scheme.InterfaceNewton(2)
    for k, b in enumerate((np.array([1.0, 2.0]), np.array([1.5, 2.5]))):
        u, y, passes, mismatch = newton.solve(lambda u, b=b: a @ u + b, np.zeros(2), np.ones(2), 1e-8, 10)
        np.testing.assert_allclose(u, np.linalg.solve(np.eye(2) - a, b), rtol=1e-9)
        assert passes == (4 if k == 0 else 2) and mismatch <= 1e-8
    with pytest.raises(scheme.NotConverged) as failed:
        scheme.InterfaceNewton(2).solve(lambda u: a @ u + b, np.zeros(2), np.ones(2), 1e-8, 2)
    assert failed.value.iterations == 1 and failed.value.worst == 1 and failed.value.mismatch == 2.5
