"""The Boileau et al. 2015 cases from a surface: the generated surfaces, ``convert-bc``, probes,
and the whole pipeline against the 3D FSI solution (``testkit.fidelity``)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from rom2fmu.errors import InputError
from rom2fmu.geometry.caps import find_caps
from rom2fmu.geometry.centerline_data import LabelledCenterline
from rom2fmu.geometry.segments import segment_centerline
from rom2fmu.geometry.surface import check_topology

CASES = ("cca", "uta", "ibif")


@pytest.fixture
def boileau(shared_data):
    return shared_data / "oned_benchmark_boileau2015"


@pytest.mark.parametrize("case", CASES)
def test_benchmark_surfaces_are_closed_with_the_named_caps_at_the_vessel_ends(boileau, case):
    from testkit.boileau import BENCHMARK_WALLS
    from testkit.boileau_surfaces import benchmark_model, benchmark_surface

    surface = benchmark_surface(boileau / case, case)
    check_topology(surface)  # raises for an open, non-manifold or looped surface
    tri = surface.triangles
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)  # watertight: every edge in exactly two triangles
    spec = yaml.safe_load((boileau / case / "openBF_params" / f"{case}.yaml").read_text())
    outlets = [v["label"] for v in spec["network"] if "R1" in v]
    assert sorted(n for n, kind in surface.face_names.values() if kind == "cap") == sorted(["inlet", *outlets])
    capped = find_caps(surface)
    model = benchmark_model(boileau / case, case)
    radii = {"inlet": BENCHMARK_WALLS[case][1][0][0], **{o: BENCHMARK_WALLS[case][1][-1][0] for o in outlets}}
    for cap in capped.caps:
        # flat caps of the radius at Pd: the polygon's chord error only (< 1.5 % of the area)
        assert cap.area_cm2 == pytest.approx(math.pi * radii[cap.name] ** 2, rel=0.015)
        end = next(e for e in model.ends if e.name == cap.name)
        v = model.vessels[end.vessel]
        assert np.linalg.norm(cap.centroid_cm - np.array(v.start if end.at_start else v.end)) < 0.1 * radii[cap.name]  # the mean of its points: up to 0.08 R off
    lengths = {v["label"]: float(v["L"]) * 100.0 for v in spec["network"]}
    assert [v.length_cm for v in model.vessels] == pytest.approx(list(lengths.values()), rel=1e-12)


def test_convert_bc_writes_the_openbf_numbers_in_cgs(boileau, tmp_path, capsys):
    """SI -> CGS: Q m^3/s * 1e6, R Pa s/m^3 * 1e-5, C m^3/Pa * 1e5; the written file read back
    by the --bc reader gives those numbers to the last bit of the double computed."""
    from rom2fmu.cli import main
    from rom2fmu.network.build.bc_file import read_bc_file

    src = boileau / "ibif" / "openBF_params" / "ibif.yaml"
    out = tmp_path / "ibif_bc.yaml"
    assert main(["convert-bc", str(src), "-o", str(out)]) == 0
    said = capsys.readouterr().out
    spec = yaml.safe_load(src.read_text())
    inlet = np.loadtxt(src.parent / spec["inlet_file"])
    bcs = read_bc_file(out)
    assert np.array_equal(bcs.inflow.t_s, inlet[:, 0])
    assert np.array_equal(bcs.inflow.q_ml_s, inlet[:, 1] * 1e6)
    assert not bcs.inflow.flipped  # backflow at the start, net flow into the model
    for v in spec["network"][1:]:
        bc = bcs.outlets[v["label"]]
        assert (bc.Rp, bc.C, bc.Rd, bc.Pd) == (float(v["R1"]) * 1e-5, float(v["Cc"]) * 1e5, float(v["R2"]) * 1e-5, 0.0)
    assert sorted(bcs.outlets) == ["d1", "d2"]
    # the walls: Eh/r = E h0 / R0 in dyn/cm^2, as the linear material's ehr
    parent = spec["network"][0]
    ehr = float(parent["E"]) * 10.0 * float(parent["h0"]) / float(parent["R0"])
    assert f"Eh/r {ehr:.6g} dyn/cm^2" in said and "--material linear --ehr" in said


def test_convert_bc_refuses_a_file_without_windkessels(tmp_path):
    from rom2fmu.network.build.openbf_bc import convert_openbf

    (tmp_path / "in.dat").write_text("0 1e-6\n1 1e-6\n")
    (tmp_path / "x.yaml").write_text("inlet_file: in.dat\nblood: {rho: 1060, mu: 0.004}\nnetwork:\n"
                                     "  - {label: a, sn: 1, tn: 2, L: 0.1, E: 4.0e5, R0: 0.01, h0: 0.001}\n")
    with pytest.raises(InputError, match="R1, R2, Cc"):
        convert_openbf(tmp_path / "x.yaml", tmp_path / "bc.yaml")
    assert not (tmp_path / "bc.yaml").exists()


def _tube_centerline(length: float = 10.0, n: int = 101) -> LabelledCenterline:
    """One branch along z, area 2 with a smooth 50 % narrowing at 7 cm."""
    s = np.linspace(0.0, length, n)
    area = 2.0 - 1.0 * np.exp(-0.5 * ((s - 7.0) / 0.4) ** 2)
    return LabelledCenterline(
        points_cm=np.column_stack([np.zeros(n), np.zeros(n), s]), edges=np.column_stack([np.arange(n - 1),
                                                                                       np.arange(1, n)]),
        branch_id=np.zeros(n, dtype=int), bifurcation_id=np.full(n, -1), path_cm=s, global_node_id=np.arange(n),
        centerline_id=np.ones((n, 1), dtype=int), area_cm2=area, misr_cm=np.sqrt(area / np.pi),
        area_from_misr=np.zeros(n, dtype=bool), caps={"in": 0, "out": n - 1}, inlet="in")


def test_probes_cut_the_branch_at_the_asked_distances():
    cl = _tube_centerline()
    plain = segment_centerline(cl, 1)
    tree = segment_centerline(cl, 1, probes=((0, 2.55), (0, 7.5), (0, 10.0)))
    segs = tree.branches[0].segments
    assert [s.start_cm for s in segs] == pytest.approx([0.0, 2.55, 7.5])
    assert [s.index for s in segs] == [0, 1, 2]
    assert segs[-1].end_cm == pytest.approx(10.0)
    # the area at a cut is the sampled lumen's there; ends and resistance are kept
    assert segs[0].area_out_cm2 == segs[1].area_in_cm2 == pytest.approx(float(np.interp(2.55, cl.path_cm, cl.area_cm2)))
    assert segs[0].area_in_cm2 == plain.segments[0].area_in_cm2
    assert segs[-1].area_out_cm2 == plain.segments[0].area_out_cm2
    assert sum(s.poiseuille_integral_per_cm3 for s in segs) == pytest.approx(plain.segments[0].poiseuille_integral_per_cm3,
                                                                             rel=1e-12)
    # the narrowing (at 7 cm) keeps its stenosis factor in the piece that holds it
    assert [s.stenosis_factor > 0 for s in segs] == [False, True, False]
    assert segs[1].stenosis_factor == plain.segments[0].stenosis_factor
    # where a model reads the probe's values
    assert tree.probe_end(0, 7.5) == (segs[2], "inlet")
    assert tree.probe_end(0, 10.0) == (segs[2], "outlet")
    assert tree.position_of(np.array([0.3, 0.0, 2.55])) == (0, pytest.approx(2.55))
    with pytest.raises(InputError, match="no segment ends there"):
        tree.probe_end(0, 5.0)


def test_bad_probes_are_input_errors_naming_the_option():
    cl = _tube_centerline()
    with pytest.raises(InputError, match=r"probes=\(0, 12\): outside branch 0 \(0 to 10 cm\)") as err:
        segment_centerline(cl, probes=((0, 12.0),))
    assert err.value.option == "probes"
    with pytest.raises(InputError, match="no branch 3"):
        segment_centerline(cl, probes=((3, 1.0),))


def test_probe_and_branch_wall_flags_reach_the_build_options():
    from rom2fmu.cli import build_parser
    from rom2fmu.cli.build import _build_options

    args = build_parser().parse_args(["build", "x.vtp", "-o", "x.json", "--probe", "0:4.3", "--probe", "2:3.05",
                                      "--material", "small_displacement", "--branch-ehr", "1:8.4e5",
                                      "--velocity-profile", "9"])
    opts = _build_options(args)
    assert opts.probes == ((0, 4.3), (2, 3.05))
    assert opts.branch_ehr == ((1, 8.4e5),)
    assert opts.velocity_profile == 9.0


def test_branch_walls_set_each_vessels_compliance_and_1d_material():
    import rom2fmu
    from rom2fmu.oned.deck import read_deck, write_deck
    from tests.test_segments import y_centerline

    tree = segment_centerline(y_centerline())
    kw = dict(material="small_displacement", ehr=6.0e5, branch_ehr=((2, 8.4e5),), default_outlets="RCR",
              cardiac_output_l_min=0.3, velocity_profile=9.0)
    net = rom2fmu.build_network(tree, **kw)
    for v in net.vessels:
        seg = next(s for s in tree.segments if s.name == v.name)
        r = math.sqrt(seg.area_in_cm2 / math.pi)  # uniform branches
        ehr = 8.4e5 if seg.branch == 2 else 6.0e5
        assert v.values["C"] == pytest.approx(3.0 * seg.length_cm * math.pi * r**2 / (2.0 * ehr), rel=1e-12)
    oned = rom2fmu.build_oned(tree, **kw)
    deck = read_deck(write_deck(oned))
    mats = {s.name: deck.materials[s.material] for s in deck.segments}
    assert mats["branch2_seg0"].k1 == pytest.approx(4.0 / 3.0 * 8.4e5)
    assert mats["branch0_seg0"].k1 == mats["branch1_seg0"].k1 == pytest.approx(4.0 / 3.0 * 6.0e5)
    assert {m.kind for m in mats.values()} == {"SMALL_DISPLACEMENT"} and {m.zeta for m in mats.values()} == {9.0}
    with pytest.raises(InputError, match="branch_ehr= sets a constant Eh/r"):
        rom2fmu.build_network(tree, branch_ehr=((2, 8.4e5),), default_outlets="RCR")


def _errors(res):
    return {loc.label: {k: s.errors for k, s in loc.series.items()} for loc in res.locations}


def test_carotid_from_its_surface_matches_3d_and_the_model_from_its_parameters(boileau, tmp_path):
    """cca through the whole pipeline (surface -> VMTK -> probes -> 0D and 1D) against the 3D
    FSI series at mid-vessel; dt 1 ms, 5 elements/cm, 4 cycles (the benchmark's settings,
    0.5 ms, 10/cm, 10 cycles, give the same figures to 0.01). Measured (paper's average
    errors, %): 0D P 0.127, Q 0.207; 1D P 0.042, Q 0.356; 1D from the parameters P 0.056,
    Q 0.351."""
    from testkit.fidelity import run_fidelity

    res = run_fidelity(boileau / "cca", "cca", tmp_path, dt_s=1e-3, elements_per_cm=5.0, cycles=4, zerod_cycles=12)
    e = _errors(res)["mid"]
    assert res.lag_ms == -57  # the 3D series' phase lag, fitted on the 1D from the parameters
    assert res.probes[0][0] == 0 and res.probes[0][1] == pytest.approx(6.3, abs=1e-3)
    assert e["0d"]["P"] == pytest.approx(0.127, abs=0.02) and e["0d"]["Q"] == pytest.approx(0.207, abs=0.03)
    assert e["1d"]["P"] == pytest.approx(0.042, abs=0.02) and e["1d"]["Q"] == pytest.approx(0.356, abs=0.03)
    # the pipeline loses nothing the parameters had: within 0.2 percentage points (here 0.02)
    for metric in ("P", "Q", "P_rms", "Q_rms"):
        assert abs(e["1d"][metric] - e["1d_from_parameters"][metric]) < 0.05, metric


def test_branches_extended_to_the_junction_centre_keep_its_length():
    """y_centerline: the centerlines part at branch 0's last point; each daughter starts after
    three junction points 0.5099 cm apart and a step of 0.8602 cm (sqrt(0.26), sqrt(0.74))."""
    from tests.test_segments import y_centerline

    cl = y_centerline()
    plain = segment_centerline(cl, extend_into_junctions=False)
    tree = segment_centerline(cl)
    reach = 3.0 * math.sqrt(0.26) + math.sqrt(0.74)
    s0, s1, s2 = (tree.branches[b].segments[0] for b in (0, 1, 2))
    assert s0 == plain.branches[0].segments[0]  # the fork is at its end: nothing to add
    for new, old in ((s1, plain.branches[1].segments[0]), (s2, plain.branches[2].segments[0])):
        assert new.length_cm == pytest.approx(old.length_cm + reach, rel=1e-12)
        assert new.start_cm == pytest.approx(-reach, rel=1e-12)
        assert new.area_in_cm2 == old.area_in_cm2
        # the added length at the end's area: resistance 8 pi mu (l + reach) / A^2 of a uniform branch
        assert new.poiseuille_integral_per_cm3 == pytest.approx(new.length_cm / new.area_in_cm2 ** 2, rel=1e-12)
    assert tree.probe_end(1, 0.0) == (s1, "inlet")


@pytest.mark.benchmark_heavy
def test_thoracic_aorta_and_bifurcation_from_their_surfaces(boileau, tmp_path):
    """uta and ibif at the benchmark's settings (dt 0.5 ms, 10 elements/cm, 10 cycles; about
    3 min). Measured (paper's average errors, %): uta 0D P 1.92, Q 2.32 (two vessels for
    24 cm: no wave travel, docs/validation.md); 1D 0.74 / 0.57 against the parameters'
    0.75 / 0.58. ibif with point junctions 1D P 0.75-0.86 against 0.12-0.13 (the junction
    region's 9 % of the vessels' compliance dropped); carried on to the junction centre (the
    default) within 0.03 points of the parameters in P and 0.07 in Q (RMS: 0.02, 0.13)."""
    from testkit.fidelity import run_fidelity

    uta = _errors(run_fidelity(boileau / "uta", "uta", tmp_path / "uta"))["mid"]
    assert uta["0d"]["P"] == pytest.approx(1.92, abs=0.05) and uta["0d"]["Q"] == pytest.approx(2.32, abs=0.05)
    for metric in ("P", "Q", "P_rms", "Q_rms"):
        assert abs(uta["1d"][metric] - uta["1d_from_parameters"][metric]) < 0.05, metric
    ibif = _errors(run_fidelity(boileau / "ibif", "ibif", tmp_path / "ibif"))
    for label, e in ibif.items():
        assert e["1d_point"]["P"] - e["1d_from_parameters"]["P"] > 0.5, label  # the point junctions' loss
        for metric, tol in (("P", 0.05), ("Q", 0.1), ("P_rms", 0.05), ("Q_rms", 0.15)):
            assert abs(e["1d"][metric] - e["1d_from_parameters"][metric]) < tol, (label, metric)
        assert e["0d"]["P"] < 0.25 and e["0d"]["Q"] < 0.5, label


def test_compare_reads_the_model_at_its_probes(tmp_path):
    """A network built with a probe records where it is (``_rom2fmu_probes``); ``rom2fmu compare``
    reads the model there and pairs it with the reference's series of that name (or by
    --mapping). The reference here is the model's own value at branch 1, 3 cm: 0 error there,
    and the same series given as the cap's own is not 0 (the probe is not read at the cap)."""
    import json

    import rom2fmu
    from rom2fmu.cli import main
    from tests.test_segments import y_centerline

    tree = segment_centerline(y_centerline(), probes=((1, 3.0),))
    net = rom2fmu.build_network(tree, default_outlets="RCR", cardiac_output_l_min=0.3, cycles=3, steps_per_cycle=101)
    net_path = tmp_path / "net.json"
    net.to_json(net_path)
    assert json.loads(net_path.read_text())["_rom2fmu_probes"] == {"branch1_at_3cm": {"vessel": "branch1_seg1",
                                                                                       "end": "inlet"}}
    table = rom2fmu.simulate(net)
    table.write_csv(tmp_path / "results.csv")
    rows = table.where("branch1_seg1")
    start = rows["time"][-1] - 1.0  # the last cycle, its phases from 0 (the period is 1 s)
    last = (rows["time"] > start + 1e-9) & (rows["time"] < rows["time"][-1] - 1e-9)  # no cycle-end sample
    t = (rows["time"][last] - start).tolist()
    inlet = table.where("branch0_seg0")
    ref = {"time_s": t, "inlet": "in", "flow_sign": "downstream",
           "pressure": {"in": inlet["pressure_in"][last].tolist(), "mid": rows["pressure_in"][last].tolist()},
           "flow": {"in": inlet["flow_in"][last].tolist(), "mid": rows["flow_in"][last].tolist()}}
    (tmp_path / "ref.json").write_text(json.dumps(ref))
    (tmp_path / "map.json").write_text(json.dumps({"branch1_at_3cm": "mid", "in": "in"}))
    assert main(["compare", str(tmp_path / "results.csv"), "--reference", str(tmp_path / "ref.json"), "--network",
                 str(net_path), "--mapping", str(tmp_path / "map.json"), "-o", str(tmp_path / "report")]) == 0
    metrics = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert metrics["caps"]["mid"]["pressure_avg"] < 1e-9 and metrics["caps"]["mid"]["flow_avg"] < 1e-9
    (tmp_path / "map.json").write_text(json.dumps({"right": "mid", "in": "in"}))
    assert main(["compare", str(tmp_path / "results.csv"), "--reference", str(tmp_path / "ref.json"), "--network",
                 str(net_path), "--mapping", str(tmp_path / "map.json"), "-o", str(tmp_path / "report2")]) == 0
    metrics = json.loads((tmp_path / "report2" / "metrics.json").read_text())
    assert metrics["caps"]["mid"]["pressure_avg"] > 1e-4
