"""The builders on real data: SimVascular's demo aorta (its own centerline and our surface
pipeline), the Glenn, a mm model, SimVascular's generated element values, and the CLI's outputs."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rom2fmu.cli import main
from rom2fmu.network.build.builders import Blood, Material, vessel_values, zerod_network
from rom2fmu.network.build.conditions import RCR, gather_conditions
from rom2fmu.network.build.outlet_defaults import OutletDefaults, complete_conditions
from rom2fmu.physics import MMHG
from tests.test_builders import cap_waveforms, hand_segment

svzerod = pytest.importorskip("svzerod")


def demo_cap_centroids(folder):
    """Cap name -> centroid [cm] of the demo surface's cap faces (names from Models_demo.mdl)."""
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy

    reader = vtk.vtkXMLPolyDataReader()
    reader.SetFileName(str(folder / "model_surface.vtp"))
    reader.Update()
    poly = reader.GetOutput()
    face = vtk_to_numpy(poly.GetCellData().GetArray("ModelFaceID"))
    conn = vtk_to_numpy(poly.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    pts = vtk_to_numpy(poly.GetPoints().GetData())
    names = {3: "cap_aorta", 4: "cap_right_iliac", 5: "cap_aorta_2"}
    return {n: pts[np.unique(conn[face == k])].mean(axis=0) for k, n in names.items()}


@pytest.fixture(scope="module")
def demo_centerline(shared_data):
    from rom2fmu.geometry.centerline_io import read_labelled_centerline

    folder = shared_data / "sv_demo_aorta_iliac"
    return read_labelled_centerline(folder / "centerlines.vtp", cap_centroids=demo_cap_centroids(folder))


def test_demo_aorta_with_given_conditions(shared_data, demo_centerline):
    from rom2fmu.geometry.segments import segment_centerline

    folder = shared_data / "sv_demo_aorta_iliac"
    assert demo_centerline.inlet == "cap_aorta"
    tree = segment_centerline(demo_centerline)
    bcs = gather_conditions(inflow=folder / "inflow.flow", rcrt=folder / "rcrt.dat",
                               resistance=folder / "resistance.dat")
    net = zerod_network(tree, bcs, steps_per_cycle=500)
    df = svzerod.simulate(net)
    p_in, q_in = cap_waveforms(df, net, "cap_aorta")
    assert q_in.mean() == pytest.approx(bcs.inflow.mean_ml_s, rel=2e-3)
    # each condition sits on its own cap: resistance 10 at cap_aorta_2, RCR at cap_right_iliac
    p2, q2 = cap_waveforms(df, net, "cap_aorta_2")
    np.testing.assert_allclose(p2, 10.0 * q2, rtol=1e-8, atol=1e-9)
    p1, q1 = cap_waveforms(df, net, "cap_right_iliac")
    assert p1.mean() / q1.mean() == pytest.approx(90.0 + 1200.0, rel=1e-3)  # periodic: no mean flow into C
    assert q1.mean() + q2.mean() == pytest.approx(bcs.inflow.mean_ml_s, rel=1e-3)
    # R = 10 dyn s/cm^5 drains almost all the flow: the given conditions cannot give
    # physiological pressures (mean well below 1 mmHg); the default outlets below do
    assert p_in.mean() / MMHG < 1.0
    # the RCR used elsewhere for cap_aorta_2: mean inlet pressure = mean inflow x the network's
    # mean resistance (vessels and outlets, linear part) -- about 4 mmHg with this inflow
    bcs.outlets["cap_aorta_2"] = RCR(100.0, 4e-4, 1100.0)
    net = zerod_network(tree, bcs, cycles=15, steps_per_cycle=500)
    df = svzerod.simulate(net)
    p_in, _ = cap_waveforms(df, net, "cap_aorta")
    r_branch = {b: sum(v["zero_d_element_values"]["R_poiseuille"] for v in net["vessels"]
                       if v["vessel_name"].startswith(f"branch{b}_")) for b in tree.branches}
    right, left = tree.caps["cap_right_iliac"].branch, tree.caps["cap_aorta_2"].branch
    r_total = r_branch[0] + 1.0 / (1.0 / (r_branch[right] + 1290.0) + 1.0 / (r_branch[left] + 1200.0))
    assert p_in.mean() == pytest.approx(bcs.inflow.mean_ml_s * r_total, rel=0.01)
    assert p_in.mean() / MMHG < 5.0


def test_demo_aorta_with_default_outlets_is_physiological(shared_data, demo_centerline):
    from rom2fmu.geometry.segments import segment_centerline

    folder = shared_data / "sv_demo_aorta_iliac"
    tree = segment_centerline(demo_centerline)
    bcs = gather_conditions(inflow=folder / "inflow.flow")
    complete_conditions(bcs, tree.inlet, {c: tree.cap_area_cm2(c) for c in tree.outlets}, OutletDefaults())
    net = zerod_network(tree, bcs, cycles=12, steps_per_cycle=500)
    df = svzerod.simulate(net)
    p_in, _ = cap_waveforms(df, net, "cap_aorta")
    p_mmhg = p_in / MMHG
    assert 90.0 <= p_mmhg.mean() <= 92.0  # target 90 mmHg at the outlets plus the vessels' small drop
    assert 100.0 < p_mmhg.max() < 160.0 and 50.0 < p_mmhg.min() < 90.0
    for cap in tree.outlets:
        p, _ = cap_waveforms(df, net, cap)
        assert p.mean() / MMHG == pytest.approx(90.0, abs=1.0)


def test_cli_build_outputs_and_errors(shared_data, demo_centerline, tmp_path, capsys):
    from rom2fmu.geometry.centerline_io import read_labelled_centerline, write_labelled_centerline

    folder = shared_data / "sv_demo_aorta_iliac"
    cl_path = tmp_path / "demo_cl.vtp"
    write_labelled_centerline(demo_centerline, cl_path)
    given = ["--inflow", str(folder / "inflow.flow"), "--rcrt", str(folder / "rcrt.dat"),
             "--resistance", str(folder / "resistance.dat"), "--quiet"]
    out = tmp_path / "net.json"
    assert main([str(cl_path), "-o", str(out), "--plot", str(tmp_path / "area.png"), *given]) == 0
    net = json.loads(out.read_text())
    assert sorted(b["bc_name"] for b in net["boundary_conditions"]) == ["INFLOW", "cap_aorta_2", "cap_right_iliac"]
    assert set(net["_rom2fmu_caps"]) == {"cap_aorta", "cap_aorta_2", "cap_right_iliac"}
    assert (tmp_path / "area.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    df = svzerod.simulate(str(out))
    assert np.isfinite(df["pressure_in"]).all()
    assert main([str(cl_path), "-o", str(tmp_path / "m.in"), "--segments", "2", *given]) == 0
    assert (tmp_path / "m.in").read_text().count("\nSEGMENT ") == 6
    assert main([str(cl_path), "-o", str(tmp_path / "again.vtp"), "--quiet"]) == 0
    again = read_labelled_centerline(tmp_path / "again.vtp")
    assert again.caps == demo_centerline.caps and again.inlet == "cap_aorta"
    capsys.readouterr()
    # a cap without a condition: exit 2, the cap named, no output file
    bad = tmp_path / "bad.json"
    assert main([str(cl_path), "-o", str(bad), "--inflow", str(folder / "inflow.flow"),
                 "--rcrt", str(folder / "rcrt.dat"), "--quiet"]) == 2
    assert "cap cap_aorta_2: no boundary condition" in capsys.readouterr().err
    assert not bad.exists()
    nan = tmp_path / "nan.flow"
    nan.write_text("0 1\n0.3 nan\n0.6 1\n")
    assert main([str(cl_path), "-o", str(bad), "--inflow", str(nan), "--default-outlets", "--quiet"]) == 2
    assert f"{nan}: line 2: value nan is not finite" in capsys.readouterr().err
    assert not bad.exists()
    assert main([str(cl_path), "-o", str(tmp_path / "x.csv"), "--quiet"]) == 2
    assert "unknown output suffix" in capsys.readouterr().err
    # svSolver's negative inflow is flipped and the flip stated; the default outlets are stated
    vmr_inflow = shared_data / "vmr_0075_1001" / "inflow_svsolver_sign.txt"
    assert main([str(cl_path), "-o", str(tmp_path / "vmr.json"), "--inflow", str(vmr_inflow),
                 "--default-outlets", "--quiet"]) == 0
    said = capsys.readouterr().out
    assert "net flow is negative" in said and "flipped to positive into the model" in said
    assert "default outlets for cap_aorta_2, cap_right_iliac: RCR sized for mean pressure 90 mmHg" in said
    flow = json.loads((tmp_path / "vmr.json").read_text())["boundary_conditions"][0]["bc_values"]["Q"]
    assert flow == pytest.approx((-np.loadtxt(vmr_inflow)[:, 1]).tolist())
    # --plot alone writes only the plot
    assert main([str(cl_path), "--plot", str(tmp_path / "only.png"), "--quiet"]) == 0
    assert (tmp_path / "only.png").is_file()


# --------------------------------------------------------------------------- from the surface


def inlet_pressure_mmhg(json_path):
    net = json.loads(json_path.read_text())
    df = svzerod.simulate(net)
    p, _ = cap_waveforms(df, net, net["_rom2fmu"]["inlet"])
    return p / MMHG, net, df


def test_demo_surface_gives_the_network_of_simvascular_centerline(shared_data, demo_centerline, tmp_path):
    pytest.importorskip("rom2fmu.geometry.pipeline")
    from rom2fmu.geometry.centerline_io import write_labelled_centerline

    folder = shared_data / "sv_demo_aorta_iliac"
    sv_cl = tmp_path / "sv.vtp"
    write_labelled_centerline(demo_centerline, sv_cl)
    common = ["--inflow", str(folder / "inflow.flow"), "--default-outlets", "--cycles", "12",
              "--steps-per-cycle", "500", "--quiet"]
    ours, theirs = tmp_path / "ours.json", tmp_path / "sv.json"
    # face names come from Models_demo.mdl beside the surface; the largest cap is the inlet
    assert main([str(folder / "model_surface.vtp"), "-o", str(ours), *common]) == 0
    assert main([str(sv_cl), "-o", str(theirs), *common]) == 0
    p_ours, net_ours, _ = inlet_pressure_mmhg(ours)
    p_sv, net_sv, _ = inlet_pressure_mmhg(theirs)
    assert set(net_ours["_rom2fmu_caps"]) == set(net_sv["_rom2fmu_caps"]) == {
        "cap_aorta", "cap_right_iliac", "cap_aorta_2"}
    assert net_ours["_rom2fmu"]["inlet"] == "cap_aorta"
    # the same 0D behaviour from our surface pipeline and from SimVascular's centerline
    for stat in (np.mean, np.max, np.min):
        assert stat(p_ours) == pytest.approx(stat(p_sv), rel=0.02)
    assert 90.0 <= p_ours.mean() <= 92.0


def test_glenn_network_runs(shared_data, tmp_path):
    pytest.importorskip("rom2fmu.geometry.pipeline")
    import csv

    folder = shared_data / "glenn_lpa_stenosis"
    with open(folder / "outlet_rcr_from_cplBC_parameters.csv") as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    q_svc = 25.0  # mL/s, 1.5 L/min
    bc = {"pressure_unit": "mmHg", "inflow": q_svc,
          "outlets": {r["face"]: {"type": "RCR", "Rp": float(r["Rp"]), "C": float(r["C"]), "Rd": float(r["Rd"])}
                      for r in rows}}
    bc_path = tmp_path / "glenn_bc.json"
    bc_path.write_text(json.dumps(bc))
    out = tmp_path / "glenn.json"
    assert main([str(folder / "glenn_exterior_with_ModelFaceID_mm.vtp"), "--units", "mm",
                 "--faces", str(folder / "face_ids.csv"), "--inlet", "inlet", "--bc", str(bc_path),
                 "--steps-per-cycle", "101", "--cycles", "3", "-o", str(out), "--quiet"]) == 0
    p_in, net, df = inlet_pressure_mmhg(out)
    caps = net["_rom2fmu_caps"]
    assert len(caps) == 21 and sorted(c for c in caps if caps[c]["end"] == "outlet") == sorted(r["face"] for r in rows)
    assert all(c["area_cm2"] > 0 for c in caps.values())
    values = [v["zero_d_element_values"] for v in net["vessels"]]
    assert all(v["R_poiseuille"] > 0 and v["C"] > 0 and v["L"] > 0 for v in values)
    # one connected tree: every vessel is reachable from the inlet vessel through the junctions
    reach, edges = {caps["inlet"]["vessel"]}, [(j["inlet_vessels"], j["outlet_vessels"]) for j in net["junctions"]]
    names = {v["vessel_id"]: v["vessel_name"] for v in net["vessels"]}
    for _ in range(len(net["vessels"])):
        for ins, outs in edges:
            if any(names[i] in reach for i in ins):
                reach |= {names[o] for o in outs}
    assert reach == set(names.values())
    q_out = sum(cap_waveforms(df, net, c)[1][-1] for c in caps if caps[c]["end"] == "outlet")
    assert q_out == pytest.approx(q_svc, rel=1e-6)  # steady: constant inflow from the steady start
    assert 5.0 < p_in.mean() < 25.0  # a Glenn's pulmonary pressure, mmHg


def test_mm_geometry_gives_the_same_network_as_cm(demo_centerline, tmp_path):
    """The reference's mm bug (f not rescaled): a centerline in mm read with --units mm gives
    element values identical to the same centerline in cm, stenosis coefficients included."""
    from dataclasses import replace

    from rom2fmu.geometry.centerline_io import write_labelled_centerline

    cl_mm = replace(demo_centerline, points_cm=demo_centerline.points_cm * 10, path_cm=demo_centerline.path_cm * 10,
                    area_cm2=demo_centerline.area_cm2 * 100, misr_cm=demo_centerline.misr_cm * 10)
    write_labelled_centerline(cl_mm, tmp_path / "mm.vtp")  # the file now holds mm
    write_labelled_centerline(demo_centerline, tmp_path / "cm.vtp")
    common = ["--default-outlets", "--quiet"]
    assert main([str(tmp_path / "mm.vtp"), "--units", "mm", "-o", str(tmp_path / "mm.json"), *common]) == 0
    assert main([str(tmp_path / "cm.vtp"), "-o", str(tmp_path / "cm.json"), *common]) == 0
    a, b = (json.loads((tmp_path / f"{u}.json").read_text()) for u in ("mm", "cm"))
    assert any(v["zero_d_element_values"]["stenosis_coefficient"] > 0 for v in b["vessels"])
    for va, vb in zip(a["vessels"], b["vessels"]):
        for key, value in vb["zero_d_element_values"].items():
            assert va["zero_d_element_values"][key] == pytest.approx(value, rel=1e-12)
    assert main([str(tmp_path / "cm.vtp"), "--inlet", "cap_aorta_2", "-o", str(tmp_path / "x.json"), *common]) == 2


def test_element_values_match_simvascular_generated_model(shared_data):
    """SimVascular's pipeline wrote VMR 0075_1001's 0D model (Olufsen 1e7, -20, 1e7; rho 1.06,
    mu 0.04). Each vessel's R and L fix its mean radius (L/R = rho r^2 / (8 mu)); from that
    radius and the length our formulas must give the reference's C, R and L."""
    ref = json.loads((shared_data / "vmr_0075_1001" / "0075_1001_standard_0d.json").read_text())
    blood, mat = Blood(1.06, 0.04), Material("olufsen", 1e7, -20.0, 1e7)
    for v in ref["vessels"]:
        values = v["zero_d_element_values"]
        r2 = 8 * blood.viscosity * values["L"] / (blood.density * values["R_poiseuille"])
        seg = hand_segment(0, 0, 0.0, v["vessel_length"], math.pi * r2, math.pi * r2, 0.0)
        ours = vessel_values(seg, blood, mat)
        for key in ("R_poiseuille", "C", "L"):
            assert ours[key] == pytest.approx(values[key], rel=1e-9), (v["vessel_name"], key)
