"""The whole circulation's heart (``rom2fmu heart --model closed-loop``: svZeroDSolver's
ClosedLoopHeartAndPulmonary with a venous return port). Its loop with a network is plain
svZeroDSolver input, checked against svzerod; into a typical systemic load its defaults are a
resting adult's; ``couple`` with defaults merges it with a network FMU into one FMU whose cap
pressures are the same loop's solved as one network, physiological on the built-in
bifurcation, the demo surface's network and three VMR networks (the last three heavy)."""
from __future__ import annotations

import json
import zipfile

import fmpy
import numpy as np
import pytest

from rom2fmu.cli import main
from rom2fmu.closed_loop.circulation import PARAMETERS, CirculationParameters, circulation_heart_network, \
    circulation_network
from rom2fmu.closed_loop.reference import run_monolithic
from rom2fmu.errors import InputError
from rom2fmu.fmu.couple import couple
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.heart import build_heart_fmu
from rom2fmu.fmu.monolithic import monolithic_fmu
from rom2fmu.fmu.outlet import rcr_network
from rom2fmu.network.svzerod_json import load_network, network_from_dict, network_to_dict
from rom2fmu.physics import MMHG
from rom2fmu.solver import ahead_of_time
from rom2fmu.solver.simulator import Simulator
from testkit.demo_network import demo_network
from testkit.outlet_parts import external_outlet_parts

BEATS = 10
PERIOD = CirculationParameters().period
NETWORKS = {"0075_1001": "vmr_0075_1001/0075_1001_standard_0d.json",
            "0104_0001": "vmr_calibrated_0d/0104_0001_optimal_from_0d.json",
            "0140_2001": "vmr_calibrated_0d/0140_2001_optimal_from_0d.json"}


@pytest.fixture(scope="module")
def heart(tmp_path_factory):
    path = tmp_path_factory.mktemp("circulation") / "heart.fmu"
    assert main(["heart", "--model", "closed-loop", "-o", str(path), "--quiet"]) == 0
    return path


#: the Newton step the loop FMU runs here: compiled where it carries the step built ahead of
#: time on this machine; else numpy (numba's JIT would compile first, about 20 s: too long for
#: the FMU's 8 s run). The valves make the two part by up to 1e-4 (docs/closed-loop.md).
LOOP_FMU_BACKEND = "numba" if ahead_of_time.built_path() is not None else "numpy"


def _last_beat(t: np.ndarray) -> np.ndarray:
    return t > (BEATS - 1) * PERIOD - 1e-9


def test_defaults_into_a_typical_systemic_load_are_a_resting_adult():
    loop = circulation_network(rcr_network())  # Rp 0.05, C 1.6, Rd 1.05 mmHg, mL, s
    aorta, flow = "pressure:J_heart_aorta:outlet", "flow:J_heart_aorta:outlet"
    tm, ys = run_monolithic(loop, BEATS * PERIOD, 1e-3, [aorta, flow, "P_LV:CLH", "pressure:J_heart_inlet:CLH"])
    last = _last_beat(tm)
    P = ys[aorta][last] / MMHG
    assert 4.5 < ys[flow][last].mean() * 60 / 1000 < 5.5  # cardiac output, L/min
    assert 110 < P.max() < 130 and 65 < P.min() < 85  # aortic pressure, mmHg
    assert ys["P_LV:CLH"][last].max() > P.max()  # the ventricle drives the aorta
    assert 1.0 < ys["pressure:J_heart_inlet:CLH"][last].mean() / MMHG < 10.0  # right-atrial pressure


@pytest.fixture(scope="module")
def builtin_loop():
    """The loop of the built-in bifurcation as one network, 10 beats at 1 ms by rom2fmu's solver
    with the FMU's backend: (network, times, every unknown)."""
    loop = circulation_network(demo_network())
    names = Simulator(loop, backend="numpy").variable_names
    return loop, *run_monolithic(loop, BEATS * PERIOD, 1e-3, names, backend=LOOP_FMU_BACKEND)


def test_closed_loop_is_svzerods_network(builtin_loop):
    """The joined loop is svZeroDSolver input: svzerod solves it to the same values (1e-4 of the
    largest pressure, flow or volume over the last of 10 beats at 1 ms; measured with the
    solver's clock at k dt, svZeroDSolver's own: pressures 2.4e-6, chamber volumes 3.7e-5; all
    within 1e-7 when the clock was a sum of dt, so the figure moves with the last bits of the
    time). Node pressures and flows, the chambers'
    pressures and volumes are compared; the valves' own flows are left out: at a step where a
    valve's pressure drop and flow are both at zero, round-off decides whether it switches that
    step (svZeroDSolver's suite loosens its closed-loop heart case to 0.2)."""
    svzerod = pytest.importorskip("svzerod")
    loop, _, ours = builtin_loop
    config = network_to_dict(loop)
    config["simulation_parameters"]["output_variable_based"] = True
    frame = svzerod.simulate(config)  # the last beat
    names = [n for n in dict.fromkeys(frame["name"]) if not n.startswith("Q_")]
    assert {"P_LV:CLH", "V_RA:CLH", "P_pul:CLH", "pressure:J_heart_inlet:CLH"} <= set(names)
    for kind in ("pressure", "flow", "P", "V"):
        chosen = [n for n in names if n.split(":")[0] == kind or n.split("_")[0] == kind]
        peer = np.array([frame[frame["name"] == n]["y"].to_numpy() for n in chosen])
        mine = np.array([ours[n][-peer.shape[1]:] for n in chosen])
        assert np.max(np.abs(mine - peer)) < 1e-4 * np.max(np.abs(peer)), kind


def _network(name, shared_data, tmp_path):
    """(source network, its FMU)."""
    if name == "builtin":
        network = demo_network()
    elif name == "demo":
        assert main(["demo", "-o", str(tmp_path / "demo.fmu"), "--quiet"]) == 0
        data = json.loads(zipfile.ZipFile(tmp_path / "demo.fmu").read("resources/network.json"))
        return network_from_dict(data), tmp_path / "demo.fmu"
    else:
        network = load_network(shared_data / NETWORKS[name])
    build_fmu(network, tmp_path / "net.fmu")
    return network, tmp_path / "net.fmu"


def _loop_is_the_one_network_and_physiological(name, heart, shared_data, tmp_path, reference=None):
    """``couple``'s loop FMU through fmpy, 10 beats at 1 ms: cap pressures within 1e-6 mmHg of
    ``reference`` (times, unknowns: the one network by rom2fmu's solver with the FMU's backend),
    or without one within 0.05 mmHg of svZeroDSolver solving the one network (measured: 3e-3 on
    the built-in bifurcation, 4e-4 on the demo's network); physiological."""
    network, net_fmu = _network(name, shared_data, tmp_path)
    loop = couple(heart, net_fmu, tmp_path / "loop.fmu")  # the default: one network
    md = fmpy.read_model_description(str(loop))
    assert not [v for v in md.modelVariables if v.causality == "input"]
    t_end = BEATS * PERIOD
    caps = {f"network.P_{v.outlet_bc}": f"pressure:{v.name}:{v.outlet_bc}" for v in network.vessels if v.outlet_bc}
    result = fmpy.simulate_fmu(str(loop), stop_time=t_end, output_interval=1e-3,
                               output=list(caps) + ["heart.Q_ao", "heart.P_ven", "network.P_in"]
                               + [f"network.Q_{v.outlet_bc}" for v in network.vessels if v.outlet_bc])
    if reference is None:
        svzerod = pytest.importorskip("svzerod")
        config = network_to_dict(circulation_network(network))
        config["simulation_parameters"].update({"output_all_cycles": True, "output_variable_based": True})
        frame = svzerod.simulate(config)
        ref = {node: frame[frame["name"] == node]["y"].to_numpy() for node in caps.values()}
        tolerance = 0.05  # mmHg: round-off at valve switches (test_closed_loop_is_svzerods_network)
    else:
        ref, tolerance = reference[1], 1e-6  # the same equations at once, the same backend
    last = _last_beat(result["time"])
    for out, node in caps.items():
        assert len(result[out]) == len(ref[node])
        assert np.max(np.abs(result[out] - ref[node])) / MMHG < tolerance, out
        P = result[out][last] / MMHG
        assert 90.0 < P.max() < 150.0 and 50.0 < P.min() < 100.0, (out, P.max(), P.min())
    assert 3.5 < result["heart.Q_ao"][last].mean() * 0.06 < 6.0  # cardiac output, L/min
    assert 0.5 < result["heart.P_ven"][last].mean() / MMHG < 15.0  # the right atrium the outlets drain to
    # what leaves through the caps is what the heart ejects (the loop is periodic by the last beat)
    outflow = sum(result[f"network.Q_{v.outlet_bc}"][last].mean() for v in network.vessels if v.outlet_bc)
    assert abs(outflow - result["heart.Q_ao"][last].mean()) < 0.02 * result["heart.Q_ao"][last].mean()
    return loop, result


def test_couple_closes_the_loop_with_the_builtin_bifurcation(heart, builtin_loop, shared_data, tmp_path):
    loop, result = _loop_is_the_one_network_and_physiological("builtin", heart, shared_data, tmp_path,
                                                              builtin_loop[1:])
    # OSP's libcosim, an independent master with its own FMI loader, runs it to fmpy's values
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    out = "network.P_" + demo_network().vessels[-1].outlet_bc
    vr = {v.name: v.valueReference for v in fmpy.read_model_description(str(loop)).modelVariables}
    execution = CosimExecution.from_step_size(step_size=1_000_000)  # ns: 1 ms
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(loop), instance_name="loop"))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    got = []
    for _ in range(8):  # one beat
        assert execution.step(100)
        got.append(observer.last_real_values(index, [vr[out]])[0])
    # libcosim (no stop time, times counted in nanoseconds) and fmpy (stop time 8 s) part by
    # 6e-10 on the numpy path and 1.7e-9 on the compiled one, each path the same in both; the
    # valves amplify some difference of the two runs' time points or plans (not traced further)
    np.testing.assert_allclose(got, result[out][100:801:100], rtol=1e-8)


def test_couple_closes_the_loop_with_a_vmr_network(heart, shared_data, tmp_path):
    _loop_is_the_one_network_and_physiological("0075_1001", heart, shared_data, tmp_path)


@pytest.mark.benchmark_heavy
@pytest.mark.parametrize("name", ["demo", "0104_0001", "0140_2001"])
def test_couple_closes_the_loop_with_real_networks(name, heart, shared_data, tmp_path):
    _loop_is_the_one_network_and_physiological(name, heart, shared_data, tmp_path)


def test_heart_fmu_interface(heart):
    md = fmpy.read_model_description(str(heart))
    by_name = {v.name: v for v in md.modelVariables}
    assert [v.name for v in md.modelVariables if v.causality == "input"] == ["P_ao", "Q_ven"]
    assert [v.name for v in md.modelVariables if v.causality == "output"] == ["Q_ao", "P_ven"]
    tunable = {v.name for v in md.modelVariables if v.variability == "tunable"}
    assert tunable == set(PARAMETERS) - {"iml", "imr"} | {"root.R", "dt"}
    assert by_name["period"].variability == "fixed" and float(by_name["period"].start) == PERIOD
    for name, unit in (("Elv_s", "dyn/cm5"), ("Cp", "cm5/dyn"), ("Rpd", "dyn.s/cm5"), ("Kxv_ra", "1/mL"),
                       ("Kxp_la", "dyn/cm2"), ("Vlv_u", "mL"), ("Q_ven", "mL/s"), ("P_ven", "dyn/cm2")):
        assert by_name[name].unit == unit, name
    assert all(float(by_name[k].min) == 0.0 for k in PARAMETERS if k in by_name)
    assert float(by_name["Cpa"].start) == pytest.approx(0.35 / MMHG)
    assert {u.name for u in md.unitDefinitions} >= {"1/mL", "dyn/cm5"}


def test_heart_fmu_alone_is_its_network(heart):
    """The heart FMU with its inputs held is the heart alone solved by rom2fmu's solver."""
    result = fmpy.simulate_fmu(str(heart), stop_time=PERIOD, output_interval=1e-3, output=["Q_ao", "P_ven"])
    net = circulation_heart_network()
    nodes = ["flow:heart_root:ao", "pressure:J_heart_inlet:CLH"]
    _, ref = run_monolithic(net, PERIOD, 1e-3, nodes, backend="numpy")
    assert np.max(np.abs(result["Q_ao"] - ref[nodes[0]])) < 1e-6 * np.max(np.abs(ref[nodes[0]]))
    assert np.max(np.abs(result["P_ven"] - ref[nodes[1]])) / MMHG < 1e-6
    assert result["Q_ao"].max() > 200.0  # it ejects


def test_tuned_heart_and_outlet_fmus(heart, builtin_loop, tmp_path):
    """Outlet FMUs of the network's own RCRs drain into the heart like its RCRs; a tuned heart
    parameter is the reference with that value."""
    network = demo_network()
    netx, outlets = external_outlet_parts(network, tmp_path)
    caps = list(outlets)
    loop = couple(heart, netx, tmp_path / "loop.fmu", outlets=outlets)
    names = {v.name for v in fmpy.read_model_description(str(loop)).modelVariables}
    assert {f"{caps[0]}.RCR.Rp", f"{caps[0]}.RCR.Rd", "heart.Elv_s", "heart.root.R", "heart.period"} <= names
    assert f"{caps[0]}.RCR.Pd" not in names  # the right atrium is the distal pressure now
    p = CirculationParameters()
    p.values["Elv_s"] *= 0.7
    t_end = 2 * PERIOD
    result = fmpy.simulate_fmu(str(loop), stop_time=t_end, output_interval=1e-3,
                               start_values={"heart.Elv_s": p.values["Elv_s"]},
                               output=[f"{cap}.P_in" for cap in caps])
    internal = {f"{cap}.P_in": f"pressure:{v.name}:{cap}" for v in network.vessels for cap in caps if v.outlet_bc == cap}
    _, ref = run_monolithic(circulation_network(network, p), t_end, 1e-3, list(internal.values()), backend="numpy")
    base = builtin_loop[2]
    for out, node in internal.items():
        assert np.max(np.abs(result[out] - ref[node])) / MMHG < 1e-3, out  # an RCR FMU's vessel has no R: 1e-3
        assert np.max(np.abs(ref[node] - base[node][:len(ref[node])])) / MMHG > 5.0  # the tuning took effect


def test_outlets_that_cannot_drain_are_refused(heart, tmp_path):
    network = demo_network()
    cap = network.vessels[-1].outlet_bc
    bc = network.boundary_condition(cap)
    bc.type, bc.values = "PRESSURE", {"P": 0.0}
    with pytest.raises(InputError, match=f"boundary condition {cap}: a PRESSURE outlet cannot drain"):
        monolithic_fmu(heart, network, tmp_path / "loop.fmu")
    assert not (tmp_path / "loop.fmu").exists()
    build_fmu(demo_network(), tmp_path / "net.fmu")
    for mode in ("explicit", "implicit"):  # no FMI connection sums the outlets into heart.Q_ven
        with pytest.raises(InputError, match=r"closed-loop heart's venous return \(heart.Q_ven\).*mode=monolithic"):
            couple(heart, tmp_path / "net.fmu", tmp_path / "loop.fmu", mode=mode)
        assert not (tmp_path / "loop.fmu").exists()
    with pytest.raises(InputError, match="Tsa"):
        build_heart_fmu(tmp_path / "h.fmu", CirculationParameters(values={"Tsa": 1.2}))
