"""VMR 0075_1001: SimVascular's 0D model of the aorta against its 3D rigid-wall cap results.

The caps of the 0D model (RCR_0..RCR_4) are paired with the 3D cap names by equal RCR
values, not by a typed-in table. svZeroDSolver on the same model gives average cap errors of
0.83 % (pressure) and 1.43 % (flow); our metric code must reproduce those numbers from its
result, and the project's own solver must do as well: <= 0.9 % and <= 1.5 %.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import svzerod  # the peer (a test dependency): its result is the reference for our metric code

import rom2fmu
from rom2fmu.compare import compare_waveforms
from rom2fmu.compare.caps import match_caps, network_caps
from rom2fmu.compare.reference import read_reference
from rom2fmu.compare.results import waveforms_from_table


@pytest.fixture(scope="module")
def vmr(shared_data):
    folder = shared_data / "vmr_0075_1001"
    network_path = folder / "0075_1001_standard_0d.json"
    config = json.loads(network_path.read_text())
    return network_path, config, network_caps(config, str(network_path)), read_reference(folder / "3d_cap_results.json")


def _compare(table, vmr):
    _, _, net, ref = vmr
    model = waveforms_from_table(table, net, "results")
    pairs, how = match_caps(model.caps, model.inlet, ref.waveforms.caps, ref.waveforms.inlet,
                            reference_source=ref.waveforms.source, model_rcr=net.rcr_values, rcr_by_cap=ref.rcr_by_cap)
    return compare_waveforms(model, ref.waveforms, pairs, pairing=how)


def test_caps_paired_by_equal_rcr_values(vmr):
    _, config, net, ref = vmr
    pairs, how = match_caps([c.name for c in net.caps], net.inlet.name, ref.waveforms.caps, ref.waveforms.inlet,
                            reference_source="3d", model_rcr=net.rcr_values, rcr_by_cap=ref.rcr_by_cap)
    assert "RCR" in how and pairs["inflow"] == "INFLOW"
    bcs = {bc["bc_name"]: bc["bc_values"] for bc in config["boundary_conditions"]}
    for cap, model_cap in pairs.items():
        if cap != "inflow":  # each pair really has the same resistances and capacitance
            assert [bcs[model_cap][k] for k in ("Rp", "C", "Rd")] == pytest.approx(
                [ref.rcr_by_cap[cap][k] for k in ("Rp", "C", "Rd")], rel=1e-12)
    assert len(set(pairs.values())) == 6


def test_metrics_reproduce_svzerodsolver_figures(vmr):
    """Our metric code on svZeroDSolver's own result gives the published 0.83 % and 1.43 %."""
    table = svzerod.simulate(vmr[1])
    cmp = _compare(table, vmr)
    assert round(100 * cmp.errors.mean("pressure", "avg"), 2) == 0.83
    assert round(100 * cmp.errors.mean("flow", "avg"), 2) == 1.43
    # the systolic sample is the peak of the 3D inflow (t = 0.0968 s), not of its negative
    assert cmp.reference.time_s[cmp.errors.i_sys] == pytest.approx(0.09677)


def test_project_solver_meets_the_3d_targets(vmr):
    """The project's own 0D solver on the same model: avg P <= 0.9 %, avg Q <= 1.5 %."""
    network_path = vmr[0]
    cmp = _compare(rom2fmu.simulate(str(network_path)), vmr)
    p_avg, q_avg = 100 * cmp.errors.mean("pressure", "avg"), 100 * cmp.errors.mean("flow", "avg")
    assert p_avg <= 0.9, p_avg
    assert q_avg <= 1.5, q_avg
    # side by side with svZeroDSolver: every metric of every cap within 0.01 percentage points
    peer = _compare(svzerod.simulate(vmr[1]), vmr)
    for quantity in ("pressure", "flow"):
        ours, theirs = getattr(cmp.errors, quantity), getattr(peer.errors, quantity)
        for cap in theirs:
            assert 100 * np.array(list(ours[cap].values())) == pytest.approx(
                100 * np.array(list(theirs[cap].values())), abs=0.01), (quantity, cap)
