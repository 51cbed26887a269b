"""1D solver against physics and the Boileau et al. 2015 benchmark (a short default run)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rom2fmu.oned import read_deck, solve, write_deck
from rom2fmu.oned.boileau import run_case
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
@pytest.mark.parametrize("case, p_max, q_max", [("cca", 0.38, 0.73), ("uta", 1.3, 1.8), ("ibif", 1.0, 1.1)])
def test_boileau_benchmark_settings(shared_data, case, p_max, q_max):
    """The benchmark's settings (BDF2, dt 0.5 ms, 10 elements/cm, 10 cycles), bounds just
    above the errors measured with them (docs/oned.md): carotid below svOneDSolver's, the
    thoracic aorta and the bifurcation at its level (uta P 1.29 % against 1.19 %)."""
    res = run_case(shared_data / "oned_benchmark_boileau2015" / case, case, dt_s=5e-4, elements_per_cm=10.0,
                   cycles=10)
    for loc in res.locations:
        assert loc.pressure_pct < p_max and loc.flow_pct < q_max, (loc.label, loc.pressure_pct, loc.flow_pct)
