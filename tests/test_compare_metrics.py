"""The paper's cap metrics, phase matching, sign conventions and cap pairing, on analytic cases."""
from __future__ import annotations

import numpy as np
import pytest

from rom2fmu.compare import compare_waveforms
from rom2fmu.compare.caps import match_caps, network_caps
from rom2fmu.compare.metrics import cap_errors, flow_deviation, peak_samples, pressure_deviation, summarise
from rom2fmu.compare.reference import reference_from_dict
from rom2fmu.compare.waveforms import CapWaveforms, last_cycle
from rom2fmu.errors import InputError

T = 0.8
N = 16
T_REF = T * np.arange(1, N + 1) / N  # like the 3D file: (0, T], the last sample at t = T


def wave(t: np.ndarray, mean: float, amp: float, lag: float = 0.0) -> np.ndarray:
    return mean + amp * np.sin(2 * np.pi * (t - lag) / T)


def test_pressure_offset_gives_offset_over_mean():
    ref = wave(T_REF, 1.0e5, 2.0e4)
    delta = pressure_deviation(ref + 1.5e3, ref)
    m = summarise(delta, 0, 1)
    assert m == pytest.approx({"avg": 0.015, "max": 0.015, "sys": 0.015, "dia": 0.015}, rel=1e-12)


def test_flow_scaled_gives_abs_over_range():
    ref = wave(T_REF, 5.0, 5.0)  # range 10 exactly: the samples hit t = T/4 and 3T/4
    delta = flow_deviation(1.1 * ref, ref)
    i_sys, i_dia = peak_samples(ref)
    m = summarise(delta, i_sys, i_dia)
    assert T_REF[i_sys] == pytest.approx(T / 4) and T_REF[i_dia] == pytest.approx(3 * T / 4)
    assert m["avg"] == pytest.approx(0.1 * np.mean(np.abs(ref)) / 10.0, rel=1e-12)
    assert m["max"] == pytest.approx(0.1 * 10.0 / 10.0, rel=1e-12)  # at the peak, |Q| = 10
    assert m["sys"] == pytest.approx(0.1, rel=1e-12) and m["dia"] == pytest.approx(0.0, abs=1e-12)


def test_cap_errors_skip_inlet_flow_and_average_over_caps():
    q_in = wave(T_REF, 10.0, 8.0)
    ref_p = {"in": wave(T_REF, 1e5, 1e4), "a": wave(T_REF, 9e4, 1e4), "b": wave(T_REF, 8e4, 1e4)}
    ref_q = {"in": q_in, "a": 0.5 * q_in, "b": 0.5 * q_in}
    model_p = {"in": ref_p["in"] * 1.02, "a": ref_p["a"] + 900.0, "b": ref_p["b"]}
    model_q = {"in": q_in + 100.0, "a": ref_q["a"] + 0.8, "b": ref_q["b"] - 0.4}  # inlet flow error must not count
    err = cap_errors(model_p, model_q, ref_p, ref_q, "in")
    assert set(err.flow) == {"a", "b"}
    assert err.flow["a"]["avg"] == pytest.approx(0.8 / 8.0) and err.flow["b"]["max"] == pytest.approx(0.4 / 8.0)
    assert err.mean("flow", "avg") == pytest.approx((0.1 + 0.05) / 2)
    assert err.pressure["a"]["avg"] == pytest.approx(900.0 / 9e4)
    assert err.mean("pressure", "avg") == pytest.approx((0.02 + 0.01 + 0.0) / 3)
    assert err.mean("pressure", "sys") == pytest.approx((0.02 * 1.1e5 / 1e5 + 0.01) / 3)  # systole: in = 1.1e5


def _model(period_cycles: int = 3, n: int = 400, lag: float = 0.0) -> CapWaveforms:
    """A 0D-like result over several cycles, t in [0, k T], finely sampled."""
    t = np.linspace(0.0, period_cycles * T, period_cycles * n + 1)
    idx = last_cycle(t, T, "model.csv")
    p = {"in": wave(t, 1e5, 1e4, lag), "out": wave(t, 9e4, 1e4, lag)}
    q = {"in": wave(t, 10.0, 8.0, lag), "out": wave(t, 10.0, 8.0, lag)}
    return CapWaveforms(t[idx], T, {k: v[idx] for k, v in p.items()}, {k: v[idx] for k, v in q.items()}, "in", "model.csv")


def test_last_cycle_keeps_one_period_without_its_start():
    t = np.linspace(0.0, 3 * T, 3 * 400 + 1)
    idx = last_cycle(t, T, "x")
    assert idx.size == 400 and t[idx[0]] == pytest.approx(2 * T + T / 400) and t[idx[-1]] == pytest.approx(3 * T)
    with pytest.raises(InputError, match="less than one period"):
        last_cycle(np.linspace(0, 0.5 * T, 10), T, "short.csv")


def test_phase_matched_without_shift():
    ref = _reference(_model().at_times(T_REF))
    same = compare_waveforms(_model(), ref, {"in": "in", "out": "out"})
    assert same.errors.mean("pressure", "max") < 1e-12 and same.errors.mean("flow", "max") < 1e-12
    # a model lagging by one sample interval is caught: errors of the order of the slope times the lag
    late = compare_waveforms(_model(lag=T / N), ref, {"in": "in", "out": "out"})
    expected = np.mean(np.abs(wave(T_REF, 0, 8.0, T / N) - wave(T_REF, 0, 8.0))) / 16.0
    assert late.errors.mean("flow", "avg") == pytest.approx(expected, rel=1e-3)


def _reference(w: CapWaveforms) -> CapWaveforms:
    return CapWaveforms(w.time_s, T, w.pressure, w.flow, w.inlet, "ref.json")


def _caps_dict(**extra) -> dict:
    q = wave(T_REF, 10.0, 8.0)
    d = {
        "time_s": list(T_REF),
        "pressure": {"inlet_cap": list(wave(T_REF, 1e5, 1e4)), "o1": list(wave(T_REF, 9e4, 1e4)), "o2": list(wave(T_REF, 9e4, 1e4))},
        "flow": {"inlet_cap": list(-q), "o1": list(0.25 * q), "o2": list(0.75 * q)},
    }
    d.update(extra)
    return d


def test_outward_sign_from_description_is_converted():
    ref = reference_from_dict(_caps_dict(description="Flow sign: negative = into the model"), "caps.json")
    w = ref.waveforms
    assert w.inlet == "inlet_cap" and w.flow["inlet_cap"].mean() == pytest.approx(10.0)
    assert "stated in the description" in w.notes[0]


def test_outward_sign_detected_from_mass_balance():
    w = reference_from_dict(_caps_dict(), "caps.json").waveforms
    assert w.inlet == "inlet_cap" and w.flow["inlet_cap"].mean() == pytest.approx(10.0)
    assert "balance" in w.notes[0]


def test_downstream_sign_keeps_values():
    d = _caps_dict(flow_sign="downstream")
    d["flow"]["inlet_cap"] = [-v for v in d["flow"]["inlet_cap"]]
    w = reference_from_dict(d, "caps.json").waveforms
    assert w.inlet == "inlet_cap" and w.flow["inlet_cap"].mean() == pytest.approx(10.0)


def test_stated_outward_sign_contradicted_by_data_is_an_error():
    d = _caps_dict(flow_sign="outward")
    d["flow"]["inlet_cap"] = [-v for v in d["flow"]["inlet_cap"]]
    with pytest.raises(InputError, match=r"caps.json: flow: .*do not balance"):
        reference_from_dict(d, "caps.json")


def test_nan_in_reference_names_cap_and_sample():
    d = _caps_dict()
    d["pressure"]["o2"][5] = float("nan")
    with pytest.raises(InputError, match=r"caps.json: pressure.o2: value nan at sample 5"):
        reference_from_dict(d, "caps.json")


def test_wrong_length_in_reference_is_an_error():
    d = _caps_dict()
    d["flow"]["o1"] = d["flow"]["o1"][:-1]
    with pytest.raises(InputError, match=r"caps.json: flow.o1: 15 values for 16 times"):
        reference_from_dict(d, "caps.json")


NETWORK = {
    "boundary_conditions": [
        {"bc_name": "INFLOW", "bc_type": "FLOW", "bc_values": {"t": [0.0, T], "Q": [1.0, 1.0]}},
        {"bc_name": "RCR_0", "bc_type": "RCR", "bc_values": {"Rp": 100.0, "C": 1e-4, "Rd": 1000.0, "Pd": 0.0}},
        {"bc_name": "RCR_1", "bc_type": "RCR", "bc_values": {"Rp": 200.0, "C": 1e-4, "Rd": 1000.0, "Pd": 0.0}},
    ],
    "vessels": [
        {"vessel_id": 0, "vessel_name": "branch0_seg0", "vessel_length": 2.0, "boundary_conditions": {"inlet": "INFLOW"}},
        {"vessel_id": 1, "vessel_name": "branch1_seg0", "vessel_length": 1.0, "boundary_conditions": {"outlet": "RCR_0"}},
        {"vessel_id": 2, "vessel_name": "branch2_seg0", "vessel_length": 1.0, "boundary_conditions": {"outlet": "RCR_1"}},
    ],
}
RCR_BY_CAP = {"o1": {"Rp": 200.0, "C": 1e-4, "Rd": 1000.0}, "o2": {"Rp": 100.0, "C": 1e-4, "Rd": 1000.0}}


def test_network_caps_and_rcr_pairing():
    net = network_caps(NETWORK, "net.json")
    assert [(c.name, c.vessel, c.end) for c in net.caps] == [
        ("INFLOW", "branch0_seg0", "inlet"), ("RCR_0", "branch1_seg0", "outlet"), ("RCR_1", "branch2_seg0", "outlet")]
    assert net.period_s == pytest.approx(T) and set(net.branches) == {"branch0", "branch1", "branch2"}
    pairs, how = match_caps([c.name for c in net.caps], "INFLOW", ["inlet_cap", "o1", "o2"], "inlet_cap",
                            reference_source="caps.json", model_rcr=net.rcr_values, rcr_by_cap=RCR_BY_CAP)
    assert pairs == {"inlet_cap": "INFLOW", "o1": "RCR_1", "o2": "RCR_0"} and "RCR" in how


def test_ambiguous_rcr_values_are_an_error():
    net = network_caps(NETWORK, "net.json")
    same = {"o1": RCR_BY_CAP["o2"], "o2": RCR_BY_CAP["o2"]}
    rcr = {"RCR_0": net.rcr_values["RCR_0"], "RCR_1": net.rcr_values["RCR_0"]}
    with pytest.raises(InputError, match=r"caps.json: rcr_by_cap: 'o1': .*several model caps"):
        match_caps(["INFLOW", "RCR_0", "RCR_1"], "INFLOW", ["inlet_cap", "o1", "o2"], "inlet_cap",
                   reference_source="caps.json", model_rcr=rcr, rcr_by_cap=same)


def test_unpaired_reference_cap_is_an_error():
    with pytest.raises(InputError, match=r"caps.json: caps o1, o2: no model cap has this name"):
        match_caps(["INFLOW", "RCR_0", "RCR_1"], "INFLOW", ["inlet_cap", "o1", "o2"], "inlet_cap", reference_source="caps.json")


def test_mapping_errors_name_the_file_and_cap():
    args = (["INFLOW", "RCR_0", "RCR_1"], "INFLOW", ["inlet_cap", "o1", "o2"], "inlet_cap")
    with pytest.raises(InputError, match=r"map.json: reference caps o2: missing from the mapping"):
        match_caps(*args, reference_source="caps.json", mapping={"INFLOW": "inlet_cap", "RCR_0": "o1"}, mapping_source="map.json")
    with pytest.raises(InputError, match=r"map.json: 'RCR_9': not a cap of the model"):
        match_caps(*args, reference_source="caps.json", mapping={"RCR_9": "o1"}, mapping_source="map.json")
    with pytest.raises(InputError, match=r"map.json: 'RCR_0': maps to 'o7', not a cap of the reference"):
        match_caps(*args, reference_source="caps.json", mapping={"RCR_0": "o7"}, mapping_source="map.json")


def test_cap_names_from_rom2fmu_caps_record():
    """Networks built by rom2fmu name the inflow condition INFLOW but record the inlet's face name."""
    built = dict(NETWORK, _rom2fmu_caps={
        "aorta_in": {"vessel": "branch0_seg0", "end": "inlet", "bc_name": "INFLOW"},
        "RCR_0": {"vessel": "branch1_seg0", "end": "outlet", "bc_name": "RCR_0"},
    })
    net = network_caps(built, "built.json")
    assert [(c.name, c.bc_name) for c in net.caps] == [("aorta_in", "INFLOW"), ("RCR_0", "RCR_0"), ("RCR_1", "RCR_1")]


@pytest.mark.parametrize("content", ["RCR_0: o1\n".encode("utf-16"), b"RCR_0: \xe9t\xe9\n", b"\x00\x01\x02\xff"])
def test_a_yaml_mapping_that_is_not_utf8_is_one_error(tmp_path, content):
    from rom2fmu.compare.caps import read_mapping

    path = tmp_path / "map.yaml"
    path.write_bytes(content)
    with pytest.raises(InputError, match=r"map.yaml: the mapping is not UTF-8 text \(byte 0x[0-9a-f]{2} on line 1\)"):
        read_mapping(path)
