"""Closed loop: heart FMU + network FMU (Gauss-Seidel through fmpy) against the same heart and
network solved as ONE network by the project's solver, external outlet FMUs against internal
RCRs, and the container FMU run by fmpy."""
from __future__ import annotations

import zipfile

import numpy as np
import pytest

from rom2fmu.errors import InputError
from rom2fmu.closed_loop.compose import closed_loop_network, cosimulation_start
from rom2fmu.closed_loop.heart import HeartParameters
from rom2fmu.closed_loop.masters import gauss_seidel
from rom2fmu.closed_loop.reference import run_monolithic
from rom2fmu.fmu.couple import couple
from testkit.demo_network import demo_network
from testkit.libcosim import libcosim_values
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.heart import build_heart_fmu
from rom2fmu.fmu.outlet import build_rcr_fmu, rcr_network
from rom2fmu.physics import MMHG

CAPS = ["RCR_left_iliac", "RCR_right_iliac"]
CAP_NODES = ["pressure:branch1_seg0:RCR_left_iliac", "pressure:branch2_seg0:RCR_right_iliac"]
CYCLES = 4


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("loop")
    build_heart_fmu(d / "heart.fmu")
    build_fmu(demo_network(), d / "net.fmu")
    build_fmu(demo_network(), d / "netx.fmu", outlets_external=True)
    bcs = {bc.name: bc.values for bc in demo_network().boundary_conditions}
    for cap, q in _steady_outlet_flows().items():
        v = bcs[cap]
        # each outlet starts where the network's own RCR starts: its steady flow for the mean inflow
        build_rcr_fmu(d / f"{cap}.fmu", v["Rp"], v["C"], v["Rd"], v["Pd"], mean_flow=q)
    return d


def _steady_outlet_flows() -> dict[str, float]:
    start = cosimulation_start(demo_network(), HeartParameters())
    return {cap: start[f"flow:{node.split(':')[1]}:{cap}"] for cap, node in zip(CAPS, CAP_NODES)}


def _last_cycle_error(result, reference_time, reference, t_end, period):
    last = result.time >= t_end - period - 1e-9
    return max(float(np.max(np.abs(result.values[f"network.P_{cap}"][last]
                                   - np.interp(result.time[last], reference_time, reference[node])))) / MMHG
               for cap, node in zip(CAPS, CAP_NODES))


def _cosim_error(d, step):
    p = HeartParameters()
    t_end = CYCLES * p.period
    dt = min(step, 1e-3)  # the FMUs' internal step; the monolithic model takes the same
    r = gauss_seidel(d / "heart.fmu", d / "net.fmu", t_end=t_end, step=step,
                     parameters={"heart": {"dt": dt}, "network": {"dt": dt}})
    demo = demo_network()
    mono = closed_loop_network(demo, p, initial_condition=cosimulation_start(demo, p))
    tm, ys = run_monolithic(mono, t_end, dt, CAP_NODES)
    return r, _last_cycle_error(r, tm, ys, t_end, p.period)


def test_heart_defaults_give_a_physiological_loop():
    p = HeartParameters()
    net = closed_loop_network(rcr_network(), p)
    t_end = 8 * p.period
    node = "pressure:heart_root:J_heart_aorta"
    tm, ys = run_monolithic(net, t_end, 1e-3, [node, node.replace("pressure", "flow")])
    last = tm > t_end - p.period
    P, Q = ys[node][last] / MMHG, ys[node.replace("pressure", "flow")][last]
    assert 4.5 < Q.mean() * 60 / 1000 < 5.5  # cardiac output, L/min
    assert 110 < P.max() < 130 and 65 < P.min() < 85  # aortic pressure, mmHg


def test_cosimulation_matches_monolithic_and_converges(fmus):
    r1, e1 = _cosim_error(fmus, 1e-3)
    _, e2 = _cosim_error(fmus, 2e-3)
    assert e1 <= 1.0, e1
    assert e1 < e2, (e1, e2)
    # the loop is a real heart beat, not a flat line
    assert np.ptp(r1.values["network.P_in"][r1.time > r1.time[-1] - 0.8]) / MMHG > 40


def test_implicit_coupling_is_the_monolithic_model(fmus):
    """Converged per step with input ramps, the co-simulation is the monolithic discretisation."""
    p = HeartParameters()
    t_end = 2 * p.period
    r = gauss_seidel(fmus / "heart.fmu", fmus / "net.fmu", t_end=t_end, step=2e-3, implicit=True,
                     parameters={"heart": {"dt": 2e-3}, "network": {"dt": 2e-3}})
    demo = demo_network()
    mono = closed_loop_network(demo, p, initial_condition=cosimulation_start(demo, p))
    tm, ys = run_monolithic(mono, t_end, 2e-3, CAP_NODES)
    assert _last_cycle_error(r, tm, ys, t_end, p.period) < 0.01
    assert 1.0 < r.passes_per_step < 4.0


def test_external_outlet_fmus_reproduce_internal_rcrs(fmus):
    p = HeartParameters()
    t_end = CYCLES * p.period
    internal = gauss_seidel(fmus / "heart.fmu", fmus / "net.fmu", t_end=t_end, step=1e-3)
    external = gauss_seidel(fmus / "heart.fmu", fmus / "netx.fmu", t_end=t_end, step=1e-3,
                            outlets={cap: fmus / f"{cap}.fmu" for cap in CAPS})
    last = internal.time >= t_end - p.period - 1e-9
    for cap in CAPS:
        diff = np.abs(internal.values[f"network.Q_{cap}"][last] - external.values[f"network.Q_{cap}"][last])
        p_int = internal.values[f"network.P_{cap}"][last]
        p_ext = external.values[f"{cap}.P_in"][last]
        assert np.max(np.abs(p_int - p_ext)) / MMHG <= 1.0
        assert np.max(diff) < 0.05 * np.ptp(internal.values[f"network.Q_{cap}"][last])


@pytest.mark.parametrize("mode", ["explicit", "monolithic"])
def test_coupled_fmu_runs_in_fmpy_and_libcosimpy(fmus, tmp_path, mode):
    """The container (explicit) against the Gauss-Seidel master, the monolithic FMU against the
    monolithic reference run; libcosimpy runs either to fmpy's values."""
    import fmpy

    loop = couple(fmus / "heart.fmu", fmus / "net.fmu", tmp_path / "loop.fmu", mode=mode)
    md = fmpy.read_model_description(str(loop))
    # it declares what it does: its step handling, the parts' units, linux64 (the parts' only platform)
    assert md.coSimulation.canHandleVariableCommunicationStepSize is (mode == "monolithic")
    assert {v.name: v.unit for v in md.modelVariables}["network.P_RCR_left_iliac"] == "dyn/cm2"
    names = zipfile.ZipFile(loop).namelist()
    assert "Container.zip" not in names and {n.split("/")[1] for n in names if n.count("/") > 1
                                             and n.startswith("binaries/")} == {"linux64"}
    p = HeartParameters()
    t_end = 2 * p.period
    r = fmpy.simulate_fmu(str(loop), stop_time=t_end, output_interval=1e-3,
                          output=["network.P_in", "heart.Q_ao", "network.P_RCR_left_iliac"])
    if mode == "explicit":
        g = gauss_seidel(fmus / "heart.fmu", fmus / "net.fmu", t_end=t_end, step=1e-3)
        expected, tolerance = np.interp(r["time"], g.time, g.values["network.P_RCR_left_iliac"]), 1.0
    else:
        demo = demo_network()
        mono = closed_loop_network(demo, p, initial_condition=cosimulation_start(demo, p))
        expected, tolerance = run_monolithic(mono, t_end, 1e-3, CAP_NODES[:1])[1][CAP_NODES[0]], 1e-6
    assert np.max(np.abs(expected - r["network.P_RCR_left_iliac"])) / MMHG < tolerance
    assert np.ptp(r["network.P_in"][r["time"] > 0.8]) / MMHG > 40
    # OSP's libcosim, an independent master with its own FMI loader, runs the same FMU
    got = libcosim_values(loop, "network.P_RCR_left_iliac", step=1e-3, every=100, count=16)
    np.testing.assert_allclose(got, r["network.P_RCR_left_iliac"][100::100], rtol=1e-9)


@pytest.mark.parametrize("mode, message", [("explicit", "not connected"), ("implicit", "input network.P_RCR_"
                                                                                      "left_iliac is not connected"),
                                           ("monolithic", "are external")])
def test_couple_refuses_unconnected_external_outlets(fmus, tmp_path, mode, message):
    with pytest.raises(InputError, match=message):
        couple(fmus / "heart.fmu", fmus / "netx.fmu", tmp_path / "loop.fmu", mode=mode)
    assert not (tmp_path / "loop.fmu").exists()


def test_monolithic_closed_loop_matches_svzerod():
    """The reference of the accuracy test is itself checked: svZeroDSolver on the same JSON."""
    svzerod = pytest.importorskip("svzerod")
    from rom2fmu.network.svzerod_json import network_to_dict

    p = HeartParameters()
    demo = demo_network()
    mono = closed_loop_network(demo, p, initial_condition=cosimulation_start(demo, p))
    config = network_to_dict(mono)
    config["simulation_parameters"].update({"number_of_cardiac_cycles": 2, "output_all_cycles": True,
                                            "output_variable_based": True})
    frame = svzerod.simulate(config)
    nodes = CAP_NODES + ["Vc:LV"]
    tm, ours = run_monolithic(mono, 2 * p.period, 1e-3, nodes)
    for node in nodes:
        peer = frame[frame["name"] == node]["y"].to_numpy()
        assert len(peer) == len(tm)
        np.testing.assert_allclose(ours[node], peer, rtol=1e-7, atol=1e-6 * np.max(np.abs(peer)))


def test_cli_heart_rcr_couple(fmus, tmp_path, capsys):
    from rom2fmu.cli import main
    import fmpy

    assert main(["heart", "-o", str(tmp_path / "h.fmu"), "--period", "1.0", "--quiet"]) == 0
    assert main(["rcr", "-o", str(tmp_path / "r.fmu"), "--Rp", "100", "--quiet"]) == 0
    md = fmpy.read_model_description(str(tmp_path / "r.fmu"))
    start = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
    assert start["RCR.Rp"] == 100.0 and start["RCR.Rd"] == pytest.approx(1.05 * MMHG)
    args = ["couple", str(tmp_path / "h.fmu"), str(fmus / "netx.fmu"), "-o", str(tmp_path / "loop.fmu"), "--quiet"]
    outlets = [f"--outlet={cap}={fmus / (cap + '.fmu')}" for cap in CAPS]
    assert main(args + outlets) == 0
    names = {v.name for v in fmpy.read_model_description(str(tmp_path / "loop.fmu")).modelVariables}
    assert {"heart.Q_ao", "network.Q_RCR_left_iliac", "RCR_left_iliac.P_in", "heart.LV.Emax", "heart.period"} <= names
    # one clear error, exit code 2, no file: a missing outlet, a bad --outlet, a missing FMU
    assert main(args[:-3] + ["-o", str(tmp_path / "bad.fmu")]) == 2
    assert main(args[:-3] + ["-o", str(tmp_path / "bad.fmu"), "--outlet", "nonsense"]) == 2
    assert main(["couple", str(tmp_path / "nope.fmu"), str(fmus / "net.fmu"), "-o", str(tmp_path / "bad.fmu")]) == 2
    assert "nope.fmu" in capsys.readouterr().err
    assert not (tmp_path / "bad.fmu").exists()


def test_container_with_outlet_fmus_matches_the_master(fmus, tmp_path):
    import fmpy

    same = fmus / "RCR_left_iliac.fmu"  # the demo's two RCRs are equal: one FMU serves both outlets
    loop = couple(fmus / "heart.fmu", fmus / "netx.fmu", tmp_path / "loopx.fmu", outlets={c: same for c in CAPS},
                  mode="explicit")
    t_end = HeartParameters().period
    r = fmpy.simulate_fmu(str(loop), stop_time=t_end, output_interval=1e-3,
                          output=[f"network.Q_{c}" for c in CAPS] + [f"{c}.P_in" for c in CAPS])
    g = gauss_seidel(fmus / "heart.fmu", fmus / "netx.fmu", t_end=t_end, step=1e-3, outlets={c: same for c in CAPS})
    for cap in CAPS:
        got = np.interp(g.time, r["time"], r[f"{cap}.P_in"])
        assert np.max(np.abs(got - g.values[f"{cap}.P_in"])) / MMHG < 1.0
        assert np.ptp(got) / MMHG > 20


def test_heart_parameters_are_tunable(fmus):
    """A stronger ventricle and a higher filling pressure raise the output, as in the monolithic model."""
    p = HeartParameters()
    base = gauss_seidel(fmus / "heart.fmu", fmus / "net.fmu", t_end=p.period, step=1e-3)
    tuned = {"LV.Emax": 1.5 * p.Emax, "P_venous": 1.3 * p.P_venous}
    strong = gauss_seidel(fmus / "heart.fmu", fmus / "net.fmu", t_end=p.period, step=1e-3, parameters={"heart": tuned})
    demo = demo_network()
    p_strong = HeartParameters(Emax=tuned["LV.Emax"], P_venous=tuned["P_venous"])
    mono = closed_loop_network(demo, p_strong, initial_condition=cosimulation_start(demo, p))
    tm, ys = run_monolithic(mono, p.period, 1e-3, CAP_NODES)
    assert strong.values["heart.Q_ao"].mean() > 1.1 * base.values["heart.Q_ao"].mean()
    assert _last_cycle_error(strong, tm, ys, p.period, p.period) <= 1.0


def test_heart_period_is_a_parameter(fmus):
    """The heart FMU at period 1.0 s (set as a fixed parameter) against the monolithic model with
    a 1.0 s heart; the default 0.8 s period is far from it, so the parameter took effect. A
    period shorter than the contraction is refused at initialisation."""
    t_end = 2.0
    slow = gauss_seidel(fmus / "heart.fmu", fmus / "net.fmu", t_end=t_end, step=1e-3,
                        parameters={"heart": {"period": 1.0}})
    base = gauss_seidel(fmus / "heart.fmu", fmus / "net.fmu", t_end=t_end, step=1e-3)
    demo = demo_network()
    p_slow = HeartParameters(period=1.0, points_per_cycle=1001)
    mono = closed_loop_network(demo, p_slow, initial_condition=cosimulation_start(demo, p_slow))
    tm, ys = run_monolithic(mono, t_end, 1e-3, CAP_NODES)
    assert _last_cycle_error(slow, tm, ys, t_end, 1.0) <= 1.0
    assert _last_cycle_error(base, tm, ys, t_end, 1.0) > 10.0
    # 60 beats/min instead of 75: the same stroke volume over a longer beat, less flow per second
    assert slow.values["heart.Q_ao"].mean() < 0.95 * base.values["heart.Q_ao"].mean()
    with pytest.raises(InputError, match=r"heart.fmu: period = 0.3: the heart FMU refused to initialise"):
        gauss_seidel(fmus / "heart.fmu", fmus / "net.fmu", t_end=0.01, step=1e-3,
                     parameters={"heart": {"period": 0.3}})
