"""0D against 1D on the generated stenosed tube, and both against Young and Tsai's pressure drop.

Runs ``examples/stenosis_0d_vs_1d.py`` with coarse 1D settings (2 elements per cm, 5 cycles):
the surface goes through the whole pipeline, both fidelities are built and simulated by
``rom2fmu ... --fidelity 0d|1d`` with the same conditions. The tube (10 cm, radius 0.5 cm,
a 2 cm cosine narrowing to 25 % of the area) has a known lumen, so the steady pressure drop
has an analytic expectation: dP = R Q + K Q|Q| with R = 8 pi mu int ds/A^2 (lubrication) and
K = Kt rho/2 (A0/As - 1)^2 / A0^2 (Young-Tsai, Kt = 1.52).
"""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from rom2fmu.geometry import idealized
from rom2fmu.physics import KT_STENOSIS

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "stenosis_0d_vs_1d.py"
MU, RHO = 0.04, 1.06


def _example():
    spec = importlib.util.spec_from_file_location("stenosis_0d_vs_1d", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    import json

    out = tmp_path_factory.mktemp("stenosis")
    assert _example().main([str(out), "--elements-per-cm", "2", "--cycles", "5"]) == 0
    fig = json.loads((out / "figures.json").read_text())
    fig["out"] = out
    return fig


def _fit(flows, drops):
    """(a, b) of the least-squares fit dP = a Q + b Q|Q|."""
    q = np.asarray(flows)
    (a, b), *_ = np.linalg.lstsq(np.stack([q, q * np.abs(q)], axis=1), np.asarray(drops), rcond=None)
    return a, b


def test_analytic_terms_of_the_generated_vessels():
    tube = idealized.tube(length_cm=10.0, radius_cm=0.5).vessels[0]
    assert tube.poiseuille_resistance(MU) == pytest.approx(8 * MU * 10.0 / (math.pi * 0.5**4), rel=1e-9)
    assert tube.young_tsai_coefficient(RHO, KT_STENOSIS) == 0.0
    stenosed = idealized.stenosed_tube().vessels[0]  # 75 % area reduction: A0/As = 4
    a0 = math.pi * 0.25
    assert stenosed.young_tsai_coefficient(RHO, KT_STENOSIS) == pytest.approx(0.76 * RHO * 9.0 / a0**2, rel=1e-12)
    # the narrowing nearly doubles the healthy tube's viscous resistance (16.30 -> 31.19)
    assert stenosed.poiseuille_resistance(MU) == pytest.approx(31.188, rel=1e-4)


def test_pulsatile_one_d_agrees_with_zero_d_at_the_caps_and_along_the_vessel(figures):
    p = figures["pulsatile"]
    m = p["metrics_percent"]
    # measured: P avg 0.12 %, max 1.3 %; Q avg 0.11 %, max 2.3 % (the paper's 1D-vs-3D: 1.8 / 3.4 %)
    assert 0.0 < m["pressure_avg"] < 0.5 and m["pressure_max"] < 3.0
    assert 0.0 < m["flow_avg"] < 0.5 and m["flow_max"] < 5.0
    png = figures["out"] / "report" / "branch_pressure_systole.png"
    assert png.read_bytes()[:4] == b"\x89PNG"
    prof = p["systole_profile"]["branch0"]
    assert len(prof["path_cm"]) == 4  # proximal, stenosis and distal segments: four stations
    zero, one = np.diff(prof["zerod_mmhg"]), np.diff(prof["oned_mmhg"])
    # at peak systole (23 mL/s) nearly all of the drop is across the stenosis segment, in both;
    # the 1D's is 6 % larger (measured 5.33 vs 5.04 mmHg): its stenosis segment keeps the
    # throat area over the 1.76 cm of the cut, where the 0D integrates the sampled lumen (see
    # the steady tests)
    assert zero[1] < -4.5 and abs(zero[1]) > 0.9 * abs(zero.sum())
    assert 1.0 < one[1] / zero[1] < 1.15


def test_steady_drops_are_taken_at_steady_flow(figures):
    for side in ("zerod", "oned"):
        s = figures["steady"][side]
        # 0.1 s before the end of each plateau: the 0D's inductance-capacitance ringing after
        # each ramp has decayed to 2e-4 there (the 1D's to 1e-6)
        np.testing.assert_allclose(s["dp"], s["dp_earlier"], rtol=1e-3)


def test_zero_d_expansion_term_is_young_tsai(figures):
    s = figures["steady"]
    a, b = _fit(s["flow_ml_s"], s["zerod"]["dp"])
    # the solved drops are the network's R Q + K Q|Q| (to the plateaus' last ringing) ...
    assert a == pytest.approx(s["zerod"]["R_poiseuille"], rel=1e-4)
    assert b == pytest.approx(s["zerod"]["K_stenosis"], rel=1e-4)
    # ... and K is Young-Tsai's for the known areas: measured +2.5 %, from the sliced areas
    # (throat 1.1 %, healthy lumen 0.5 % below the implicit function's at this surface spacing)
    assert b == pytest.approx(s["analytic"]["K_young_tsai"], rel=0.04)


def test_zero_d_viscous_term_is_the_lubrication_value_of_the_sliced_lumen(figures):
    """The automatic cut is the reference's: its stenosis segment ends at the nearest area minima
    on either side, which on this smooth tube are rounding-level wiggles about 1 cm outside the
    narrowing (3.9 cm where the narrowing is 2 cm). The reference's R (throat area over the
    whole segment) would be 3.7x the lubrication value; the builder integrates ds/A^2 over the
    sampled areas instead, so R does not depend on where the cut falls."""
    s = figures["steady"]
    segs = s["segments"]
    assert [x["name"] for x in segs] == ["branch0_seg0", "branch0_seg1", "branch0_seg2"]
    lengths = [x["length_cm"] for x in segs]
    assert sum(lengths) == pytest.approx(10.0, rel=0.005)
    # the stenosis segment spans the 2 cm narrowing to where the lumen is back within 5 % of its
    # healthy area (measured 1.76 cm)
    assert 1.5 < lengths[1] < 2.0
    # measured 31.71 against 31.19: the sliced throat is 1.1 % below the implicit function's
    assert s["zerod"]["R_poiseuille"] == pytest.approx(s["analytic"]["R_poiseuille"], rel=0.03)


def test_zero_d_drop_matches_the_analytic_expectation(figures):
    s = figures["steady"]
    # measured 0D / analytic 1.022 / 1.024 / 1.024 at 5 / 10 / 20 mL/s
    np.testing.assert_allclose(s["zerod"]["dp"], s["analytic"]["dp"], rtol=0.04)


def test_one_d_drop_is_the_wan_loss_at_its_distended_areas(figures):
    """The 1D stenosis loss is Young-Tsai as Wan et al. wrote it for svOneDSolver: the same
    expansion term, but the viscous term 8 pi mu La Q / A1^2 over La = 0.83 L + 1.64 D1 (not
    the segment length L), and all areas are the 1D's own, distended by the pressure."""
    s = figures["steady"]
    segs = {x["name"]: x for x in s["segments"]}
    area = s["oned"]["areas_cm2"]
    for k, q in enumerate(s["flow_ml_s"]):
        dp = 0.0
        for name in ("branch0_seg0", "branch0_seg2"):
            inv_a2 = 0.5 * (area[f"{name}.inlet"][k] ** -2 + area[f"{name}.outlet"][k] ** -2)
            dp += 8 * math.pi * MU * segs[name]["length_cm"] * q * inv_a2
        a0, a1 = area["branch0_seg0.outlet"][k], area["branch0_seg1.inlet"][k]
        la = 0.83 * segs["branch0_seg1"]["length_cm"] + 1.64 * math.sqrt(4 * a1 / math.pi)
        dp += 8 * math.pi * MU * la * q / a1**2 + 0.5 * KT_STENOSIS * RHO * (a0 / a1 - 1) ** 2 * q * q / a0**2
        # measured within 0.55 % at 20 mL/s (the rest: convection, as the pressure drop narrows
        # the lumen along the segment, and the tapered ends of the proximal and distal segments)
        assert s["oned"]["dp"][k] == pytest.approx(dp, rel=0.01)
        # distended: the 1D lumen is wider than the 0D's unloaded one
        assert a0 > segs["branch0_seg0"]["area_out_cm2"] and a1 > segs["branch0_seg1"]["area_in_cm2"]
    ratio = np.array(s["oned"]["dp"]) / np.array(s["zerod"]["dp"])
    # so the 1D is above the 0D, most where the viscous term weighs most: its throat area held
    # over the 1.76 cm segment and La > L; at high flow the distended lumen narrows the gap
    # (measured 1.43 / 1.24 / 1.10)
    assert ratio[0] > ratio[1] > ratio[2] > 1.05 and ratio[0] < 1.6
