"""The default inflow from the inlet area and the plausibility checks of a result, on the
cases of issue 14 (5 L/min into a cerebral tree, a mm^3/s flow file read as mL/s)."""
from __future__ import annotations

import numpy as np
import pytest

from rom2fmu.errors import InputError
from rom2fmu.network.build.inflow_sizing import MEAN_INLET_VELOCITY_CM_S, physiological_mean_inflow_ml_s
from rom2fmu.physics import ML_PER_S_PER_L_PER_MIN, MMHG
from rom2fmu.plausibility import check_result


def test_inflow_from_the_inlet_area_matches_measured_flows():
    # an ascending aorta of 4.6 cm^2 (the SimVascular demo's inlet): a cardiac output of 4-7 L/min
    assert 4.0 < physiological_mean_inflow_ml_s(4.6) / ML_PER_S_PER_L_PER_MIN < 7.0
    # common carotid (6 mm across): Holdsworth et al. 6.0 +- 1.3 mL/s
    assert physiological_mean_inflow_ml_s(np.pi * 0.3**2) == pytest.approx(6.0, abs=1.3)
    # the cerebral tree's inlet (0.24 cm^2): 4-5 mL/s total cerebral inflow, not 83 mL/s
    assert physiological_mean_inflow_ml_s(0.24) == pytest.approx(MEAN_INLET_VELOCITY_CM_S * 0.24, rel=1e-15)
    assert 3.5 < physiological_mean_inflow_ml_s(0.24) < 5.5
    for bad in (0.0, -1.0, float("nan"), float("inf"), "x"):
        with pytest.raises(InputError, match="positive, finite inlet area"):
            physiological_mean_inflow_ml_s(bad)


def _cycle(mean, pulse, n=101, period=1.0):
    t = np.linspace(0.0, 2 * period, 2 * n - 1)
    return t, mean + pulse * np.sin(2 * np.pi * t / period)


def test_a_physiological_result_has_no_findings():
    t, q = _cycle(80.0, 60.0)
    _, p = _cycle(93.0 * MMHG, 20.0 * MMHG)
    caps = {"a": p * 0.97, "b": p * 0.95}
    flows = {"a": 0.6 * q, "b": 0.4 * q}
    assert check_result(t, q, p, 4.6, caps, flows, {"a": 2.0, "b": 1.6}, period_s=1.0) == []


def test_five_litres_into_a_cerebral_tree_is_flagged_with_its_numbers():
    # issue 14: mean inlet pressure 471 mmHg, peak 2044, 83 mL/s through 0.24 cm^2
    t, q = _cycle(83.3, 60.0)
    _, p = _cycle(471.0 * MMHG, 1573.0 * MMHG)
    found = {f.check: f for f in check_result(t, q, p, 0.24, period_s=1.0)}
    assert set(found) == {"mean inlet velocity", "mean inlet pressure", "peak inlet pressure"}
    assert found["mean inlet velocity"].value == pytest.approx(83.3 / 0.24, rel=1e-3)
    assert found["mean inlet velocity"].message.startswith("mean inlet velocity 347 cm/s (83.3 mL/s through 0.24 cm^2)")
    assert "mm^3/s" in found["mean inlet velocity"].message and "cardiac_output_l_min=" in found["mean inlet velocity"].message
    assert found["mean inlet pressure"].value == pytest.approx(471.0, rel=1e-3)
    assert found["peak inlet pressure"].value == pytest.approx(2044.0, rel=1e-3)


def test_too_little_flow_and_low_pressure_name_their_causes():
    t, q = _cycle(0.002, 0.001)  # 2 mL/s taken as mm^3/s: a thousand times too little
    _, p = _cycle(1.0 * MMHG, 0.5 * MMHG)
    found = {f.check: f.message for f in check_result(t, q, p, 1.0)}
    assert "flow_unit=" in found["mean inlet velocity"]
    assert found["mean inlet pressure"].startswith("mean inlet pressure 1 mmHg is outside 5-160 mmHg")


def test_negative_cap_pressure_names_the_worst_cap():
    t, q = _cycle(20.0, 10.0)
    _, p = _cycle(80.0 * MMHG, 10.0 * MMHG)
    caps = {"left": p - 85.0 * MMHG, "right": p - 95.0 * MMHG, "mid": p}
    (f,) = check_result(t, q, p, 1.0, caps)
    assert f.check == "negative cap pressure" and f.value == pytest.approx(-25.0, rel=1e-3)
    assert f.message.startswith("pressure at cap right falls to -25 mmHg (2 of 3 caps go negative)")


def test_flow_split_against_murray():
    t, q = _cycle(20.0, 10.0)
    _, p = _cycle(90.0 * MMHG, 10.0 * MMHG)
    # equal outlets, one takes 95 %: 1.9 times and 0.1 times its Murray share
    flows = {"a": 0.95 * q, "b": 0.05 * q}
    (f,) = check_result(t, q, p, 1.0, outlet_flows_ml_s=flows, outlet_areas_cm2={"a": 0.5, "b": 0.5})
    assert f.check == "flow split" and f.value == pytest.approx(0.1, rel=1e-9)
    assert f.message.startswith("outlet b carries 5 % of the outflow, 0.1 times its share by Murray's law (50 %")
