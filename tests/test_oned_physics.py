"""1D solver against physics and the Boileau et al. 2015 benchmark (a short default run)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rom2fmu.oned import read_deck, solve, write_deck
from testkit.boileau import (BENCHMARK_WALLS, CASES, REFERENCE_DIR, SVONED_ERRORS_PCT, periodic_start_pressure,
                                  run_case, vessel_compliance_cm3_per_barye)
from rom2fmu.oned.model import DataTable
from rom2fmu.oned.outlets import CoronaryOutlets, RCROutlets


def test_rcr_state_reaches_the_steady_split():
    """Held at p, backward Euler on C dPc/dt = (p - Pc)/Rp - (Pc - Pd)/Rd tends to
    Q = (p - Pd)/(Rp + Rd), and its first step from Pc0 is the implicit-Euler value."""
    rp, c, rd, pd, p = 100.0, 1e-3, 1000.0, 500.0, 12000.0
    out = RCROutlets.from_tables([DataTable("t", (0, 0, 0, 0), (rp, c, rd, pd))], pref=np.array([0.0]),
                                 q0=np.array([0.0]))
    dt = 0.01
    g0, g1 = out.coefficients(dt, dt)
    pc1 = (c / dt * 0.0 + p / rp + pd / rd) / (c / dt + 1 / rp + 1 / rd)
    assert g0[0] + g1[0] * p == pytest.approx((p - pc1) / rp, rel=1e-12)
    for k in range(2000):
        g0, g1 = out.coefficients((k + 1) * dt, dt)
        out.advance(np.array([p]), (k + 1) * dt, dt)
    assert g0[0] + g1[0] * p == pytest.approx((p - pd) / (rp + rd), rel=1e-9)
    assert out.pc[0] == pytest.approx(pd + (p - pd) * rd / (rp + rd), rel=1e-9)


def test_coronary_bed_steady_flow_is_the_series_resistance():
    table = DataTable("c", (-1, -1, -1, -1, -1, -1, 0.0, 1.0),
                      (1e4, 2e4, 1e-6, 5e-6, 5e3, 1000.0, 8000.0, 8000.0))
    out = CoronaryOutlets.from_tables([table], pref=np.array([90000.0]))
    p = 90000.0
    g0, g1 = out.coefficients(0.001, 0.001)
    assert g0[0] + g1[0] * p == pytest.approx((p - 1000.0) / (1e4 + 2e4 + 5e3), rel=1e-12)


def test_coronary_network_conserves_mass(shared_data):
    """Pressure-wave inlet and six coronary outlets (the reference's Left_coronary deck).

    Every joint passes exactly the flow it receives. Over the second of the two cycles the
    inflow minus the sum of the nodal outlet flows equals the volume stored in the vessels
    to 0.6 % of the cycle's inflow: the nodal flow at a lumped outlet is not the boundary
    flux itself in transients, and the pressure multipliers of the joints act on the mass
    rows (the reference's formulation)."""
    model = read_deck(shared_data / "svoned_cases" / "Left_coronary_inlet_pressure_wave_outlet_coronary.in")
    model.options = dataclasses.replace(model.options, save_every=1)
    res = solve(model)
    t = res.times_s
    last = t >= t[-1] - 1.0 - 1e-9
    q_in = res.segment(0)["flow"][0][last]
    q_out = sum(res.segment(k)["flow"][-1][last] for k, s in enumerate(model.segments) if s.outlet == "CORONARY")

    def volume(col):
        return sum(np.trapezoid(res.segment(k)["area"][:, col], dx=s.length_cm / s.n_elements)
                   for k, s in enumerate(model.segments))

    stored = volume(-1) - volume(np.flatnonzero(last)[0])
    net = np.sum((q_in - q_out)[1:]) * model.options.dt_s  # backward Euler: right end points
    assert np.mean(q_in) > 0.5
    assert abs(net - stored) < 6e-3 * np.sum(q_in[1:]) * model.options.dt_s
    index = model.segment_index()
    for j in model.joints:
        q_j_in = sum(res.segment(index[i])["flow"][-1] for i in j.inlet_segments)
        q_j_out = sum(res.segment(index[o])["flow"][0] for o in j.outlet_segments)
        assert np.allclose(q_j_in, q_j_out, rtol=1e-10, atol=1e-10)
        p_ends = [res.segment(index[i])["pressure"][-1] for i in j.inlet_segments]
        p_ends += [res.segment(index[o])["pressure"][0] for o in j.outlet_segments]
        assert np.allclose(p_ends, p_ends[0], rtol=1e-9)
    table = model.tables["INLETDATA"]
    p_in = res.segment(0)["pressure"][0][1:]
    assert np.max(np.abs(p_in - np.interp(t[1:] % 1.0, table.times, table.values))) < 1e-6 * np.max(table.values)


def test_boileau_carotid_coarse_beats_the_reference_solver(shared_data):
    """Common carotid (Boileau 2015) at a coarse setting (dt 1 ms, 5 elements/cm, 4 cycles):
    errors against the 3D FSI solution below svOneDSolver's at dt = 0.1 ms (P 0.38 %,
    Q 0.73 %); the 3D series is ~58 ms out of phase with the inflow file."""
    res = run_case(shared_data / "oned_benchmark_boileau2015" / "cca", "cca", dt_s=1e-3, elements_per_cm=5.0,
                   cycles=4)
    loc = res.locations[0]
    assert loc.pressure_pct < 0.38 and loc.flow_pct < 0.73, (loc.pressure_pct, loc.flow_pct)
    assert -65 <= res.lag_ms <= -50


@pytest.mark.parametrize("case", ["cca", "uta", "ibif"])
def test_benchmark_walls_are_the_ones_of_its_fv_solution(shared_data, case):
    """BENCHMARK_WALLS are the walls the benchmark's FV solution used: each FV file starts at
    A = pi R^2 (dr = 0), Q = 0, p = Pd, and its dr/p slope over all its rows is the law's
    3/4 R^2 / (E h) to 1e-5 (linear in r, so exactly constant). The openBF files hold the
    same law's zero-pressure radius R - 3/4 R^2 Pd / (E h), but a thicker wall than the
    h (R0/R)^2 that keeps its stiffness: by 1-3 % in uta and cca, 12-13 % in ibif."""
    import yaml

    folder = shared_data / "oned_benchmark_boileau2015" / case
    pd, walls = BENCHMARK_WALLS[case]
    for _, _, fv_file, seg, _ in CASES[case][1]:
        fv = np.loadtxt(folder / REFERENCE_DIR / fv_file)  # t s, P kPa, Q mL/s, dr mm
        r, h, e = walls[seg]
        assert fv[0, 1] * 1e4 == pytest.approx(pd, rel=1e-6)
        assert abs(fv[0, 2]) < 1e-12 and abs(fv[0, 3]) < 1e-5
        slope_cm_per_barye = np.polyfit(fv[:, 1], fv[:, 3], 1)[0] * 1e-5
        assert slope_cm_per_barye == pytest.approx(0.75 * r * r / (e * h), rel=1e-5)
    vessels = yaml.safe_load((folder / CASES[case][0]).read_text())["network"]
    stiffer = []
    for v, (r, h, e) in zip(vessels, walls):
        r0_cm, h0_cm = float(v["R0"]) * 100.0, float(v["h0"]) * 100.0
        assert float(v["E"]) * 10.0 == pytest.approx(e, rel=1e-12)
        assert r0_cm == pytest.approx(r - 0.75 * r * r * pd / (e * h), rel=5e-4)
        stiffer.append(h0_cm / (h * (r0_cm / r) ** 2))
    low, high = (1.10, 1.13) if case == "ibif" else (1.0, 1.03)
    assert all(low < k < high for k in stiffer), stiffer


@pytest.mark.parametrize("case", ["cca", "uta", "ibif"])
def test_3d_reference_is_a_linear_membrane_drawn_at_the_diastolic_pressure(shared_data, case):
    """The 3D solution (the coupled-momentum method: thin linear membrane, linear kinematics)
    has its wall at rest at Pd (the dr column's fit is 0 at Pd to 3.5 % of its range) and
    dr linear in P (within 2.5 % of the range) with the thin wall's slope 3/4 R^2 / (E h)
    of BENCHMARK_WALLS to 0-3 %: the reference state of the small-displacement model."""
    folder = shared_data / "oned_benchmark_boileau2015" / case
    pd, walls = BENCHMARK_WALLS[case]
    for _, b3d_file, _, seg, _ in CASES[case][1]:
        d = np.loadtxt(folder / REFERENCE_DIR / b3d_file)  # t s, P kPa, Q mL/s, dr mm
        p, dr = d[:, 1] * 1e4 - pd, d[:, 3] * 0.1
        r, h, e = walls[seg]
        slope, at_pd = np.polyfit(p, dr, 1)
        span = np.ptp(dr)
        assert 1.0 < slope / (0.75 * r * r / (e * h)) < 1.03
        assert abs(at_pd) < 0.035 * span
        assert np.max(np.abs(dr - (slope * p + at_pd))) < 0.025 * span


@pytest.mark.parametrize("case", ["cca", "uta", "ibif"])
def test_small_displacement_model_is_closer_to_3d_than_both_reference_1d_solutions(shared_data, case):
    """At the benchmark's settings (BDF2, dt 0.5 ms, 10 elements/cm, 10 cycles), the 1D
    model of the 3D solution's own kinematics (the benchmark's walls, SMALL_DISPLACEMENT)
    is within svOneDSolver's errors and within the benchmark's own FV solution's, in P and Q
    at every location (measured: cca 0.08 / 0.36, uta 0.83 / 1.19, ibif 0.17-0.19 /
    0.38-0.90 %)."""
    res = run_case(shared_data / "oned_benchmark_boileau2015" / case, case, dt_s=5e-4, elements_per_cm=10.0,
                   cycles=10, walls="small_displacement")
    p_ref, q_ref = SVONED_ERRORS_PCT[case]
    for loc in res.locations:
        assert loc.pressure_pct < min(p_ref, loc.fv_3d_pressure_pct), (loc.label, loc.pressure_pct)
        assert loc.flow_pct < min(q_ref, loc.fv_3d_flow_pct), (loc.label, loc.flow_pct)


@pytest.mark.parametrize("case, cycles", [("cca", 4), ("ibif", 6)])
def test_solver_reproduces_the_benchmarks_fv_solution(shared_data, case, cycles):
    """With the benchmark's own walls the solver reproduces the benchmark's 1D finite-volume
    solution (another scheme for the same equations) to P 0.08 %, Q 0.2 % at every location
    (dt 1 ms, 5 elements/cm); with the openBF files' stiffer walls ibif's pressure is 1.4 %
    away from it, the model's difference, not the solver's."""
    folder = shared_data / "oned_benchmark_boileau2015" / case
    res = run_case(folder, case, dt_s=1e-3, elements_per_cm=5.0, cycles=cycles, walls="benchmark")
    for loc in res.locations:
        assert loc.vs_fv_pressure_pct < 0.08 and loc.vs_fv_flow_pct < 0.2, \
            (loc.label, loc.vs_fv_pressure_pct, loc.vs_fv_flow_pct)
    if case == "ibif":
        stiff = run_case(folder, case, dt_s=1e-3, elements_per_cm=5.0, cycles=cycles, walls="openbf")
        assert all(loc.vs_fv_pressure_pct > 1.2 for loc in stiff.locations)


def test_periodic_start_is_the_lumped_models_periodic_state(shared_data):
    """The start pressure is the periodic solution at t = 0 of the lumped network (vessel
    compliance, R1, Windkessel C, R2): integrating that ODE for 40 cycles (solve_ivp) from
    zero lands on it to 1e-6, and the vessel compliance is the LINEAR law's."""
    from scipy.integrate import solve_ivp

    from rom2fmu.oned.openbf import read_openbf

    model = read_openbf(shared_data / "oned_benchmark_boileau2015" / "ibif" / "openBF_params" / "ibif.yaml",
                        dt_s=1e-3, cycles=1, elements_per_cm=2.0)
    inflow = model.tables["inflow"]
    rcr = [model.tables[s.outlet_table].values for s in model.segments if s.outlet == "RCR"]
    r1, c, r2 = rcr[0][0] / 2.0, 2.0 * rcr[0][1], rcr[0][2] / 2.0  # two equal outlets in parallel
    t, q = np.asarray(inflow.times), np.asarray(inflow.values)
    p_mean = np.trapezoid(q, t) / t[-1] * (r1 + r2)
    # LINEAR walls, p = k1 (sqrt(S/S0) - 1): dS/dp = 2 S0 (1 + p/k1) / k1
    c_v = sum(s.length_cm * 2.0 * s.area_in_cm2 * (1.0 + p_mean / model.materials[s.material].k1)
              / model.materials[s.material].k1 for s in model.segments)

    def rhs(time, x):
        q_out = (x[0] - x[1]) / r1
        return [(np.interp(time % t[-1], t, q) - q_out) / c_v, (q_out - x[1] / r2) / c]

    assert vessel_compliance_cm3_per_barye(model, p_mean) == pytest.approx(c_v, rel=1e-12)
    end = solve_ivp(rhs, (0.0, 40 * t[-1]), [0.0, 0.0], rtol=1e-10, atol=1e-6, max_step=1e-3).y[0, -1]
    assert periodic_start_pressure(model) == pytest.approx(end, rel=1e-6)


def test_openbf_model_has_the_benchmark_momentum_equation(shared_data):
    """openBF (and the Boileau benchmark): convective flux Q^2/A (coefficient 1, not the
    1.1 that svOneDSolver derives from gamma = 9) and friction -22 pi nu Q/A."""
    from rom2fmu.oned.mesh import build_mesh
    from rom2fmu.oned.openbf import read_openbf

    model = read_openbf(shared_data / "oned_benchmark_boileau2015" / "ibif" / "openBF_params" / "ibif.yaml",
                        dt_s=1e-3, cycles=1, elements_per_cm=2.0)
    fluid = build_mesh(model, 0).fluid
    nu = 4.0e-3 * 10.0 / 1.06   # mu 4 mPa s in poise over rho 1.06 g/cm^3
    assert np.allclose(fluid.delta, 0.0) and np.allclose(fluid.c_mom_el, 1.0)
    assert np.allclose(fluid.friction, -22.0 * np.pi * nu, rtol=1e-12)
    with pytest.raises(ValueError, match="no deck field"):
        write_deck(model)


@pytest.mark.benchmark_heavy
@pytest.mark.parametrize("case, walls, p_max, q_max", [
    ("cca", "openbf", 0.38, 0.73), ("uta", "openbf", 1.26, 1.75), ("ibif", "openbf", 1.01, 1.04),
    ("ibif", "benchmark", 0.5, 1.24)])
def test_boileau_benchmark_settings(shared_data, case, walls, p_max, q_max):
    """The benchmark's settings (BDF2, dt 0.5 ms, 10 elements/cm, 10 cycles), bounds just
    above the errors measured with them (docs/oned.md): carotid below svOneDSolver's, the
    thoracic aorta and the bifurcation near its level with the openBF files' walls (uta P
    1.25 % against 1.19 %), the bifurcation's pressure at half of it with its own walls."""
    res = run_case(shared_data / "oned_benchmark_boileau2015" / case, case, dt_s=5e-4, elements_per_cm=10.0,
                   cycles=10, walls=walls)
    for loc in res.locations:
        assert loc.pressure_pct < p_max and loc.flow_pct < q_max, (loc.label, loc.pressure_pct, loc.flow_pct)
