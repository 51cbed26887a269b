"""0D network and 1D deck builders: analytic element values, steady networks against hand
calculation run through svzerod, the demo aorta with its real boundary conditions, the CLI."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rom2fmu.cli import build_parser, main
from rom2fmu.errors import InputError
from rom2fmu.geometry.segments import Branch, CapEnd, Junction, Segment, SegmentedTree, poiseuille_integral
from rom2fmu.network.build.conditions import BoundaryConditions, Coronary, RCR, Resistance
from rom2fmu.network.build.simvascular import inflow_from_samples
from rom2fmu.network.build.oned_builder import element_count, oned_model
from rom2fmu.oned import read_deck, write_deck
from rom2fmu.physics import KT_STENOSIS
from rom2fmu.network.build.builders import (
    MATERIAL_KINDS,
    Blood,
    Material,
    vessel_values,
    zerod_network,
)

svzerod = pytest.importorskip("svzerod")


def hand_segment(branch, index, start, length, a_in, a_out, f, stenosis=False) -> Segment:
    """A hand-made segment whose area is linear between its ends: int ds / A^2 = l / (A_in A_out)."""
    return Segment(branch, index, start, length, a_in, a_out, f, length / (a_in * a_out), stenosis)


def test_vessel_values_are_the_analytic_formulas():
    blood = Blood(1.06, 0.04)
    seg = hand_segment(0, 0, 0.0, 10.0, math.pi, math.pi, 0.3)  # r = 1 cm
    v = vessel_values(seg, blood, Material("olufsen", 1e7, -20.0, 1e7))
    assert v["R_poiseuille"] == pytest.approx(8 * 0.04 * 10 / math.pi, rel=1e-14)
    assert v["L"] == pytest.approx(1.06 * 10 / math.pi, rel=1e-14)
    assert v["C"] == pytest.approx(3 * 10 * math.pi / (2 * (1e7 * math.exp(-20.0) + 1e7)), rel=1e-14)
    assert v["stenosis_coefficient"] == pytest.approx(1.52 * 1.06 / 2 * 0.3, rel=1e-14)
    # a cone, radius 2 -> 1 cm over 4 cm: R = 8 mu int ds / (pi r^4) = 8 mu 4 (1 - 1/8) / (3 pi) analytically
    s = np.linspace(0.0, 4.0, 2001)
    integral = poiseuille_integral(s, math.pi * (2.0 - s / 4.0) ** 2, 0.0, 4.0)
    assert integral == pytest.approx(4 * (1 - 1 / 8) / (3 * math.pi**2), rel=1e-6)
    taper = Segment(0, 0, 0.0, 4.0, 4 * math.pi, math.pi, 0.0, integral)  # mean radius 1.5 for C and L
    v = vessel_values(taper, blood, Material("linear", ehr=2e6))
    assert v["R_poiseuille"] == pytest.approx(8 * 0.04 * 4 * (1 - 1 / 8) / (3 * math.pi), rel=1e-6)
    assert v["C"] == pytest.approx(3 * 4 * math.pi * 1.5**2 / (2 * 2e6), rel=1e-14)
    assert v["stenosis_coefficient"] == 0.0
    # part of the samples, ends interpolated: the uniform half of a tube that narrows after s = 1
    s, a = np.array([0.0, 1.0, 2.0]), np.array([2.0, 2.0, 1.0])
    assert poiseuille_integral(s, a, 0.25, 0.75) == pytest.approx(0.5 / 4.0, rel=1e-14)
    with pytest.raises(InputError, match="material=.elastic.: unknown") as err:
        Material("elastic")
    assert err.value.option == "material"
    assert err.value.for_front_end({"material": "--material"}).startswith("--material 'elastic': unknown")
    assert vessel_values(taper, blood, Material("small_displacement", ehr=2e6)) == v
    cli_choices = next(a.choices for g in build_parser()._subparsers._group_actions for sp in g.choices.values()
                       for a in sp._actions if a.dest == "material")
    assert tuple(cli_choices) == MATERIAL_KINDS


def y_tree() -> SegmentedTree:
    """Branch 0 (prox / stenosis / distal), branches 1 and 2 with one segment each."""
    def pts(n: int, z0: float) -> np.ndarray:
        return np.column_stack([np.zeros(n), np.zeros(n), z0 - np.linspace(0, 1, n)])

    b0 = Branch(0, np.arange(3), np.array([0.0, 4.0, 10.0]), np.array([3.0, 1.0, 3.0]), pts(3, 0.0), [
        hand_segment(0, 0, 0.0, 3.0, 3.0, 2.5, 0.01),
        hand_segment(0, 1, 3.0, 2.0, 0.8, 0.8, 0.5, stenosis=True),
        hand_segment(0, 2, 5.0, 5.0, 2.5, 2.8, 0.02),
    ])
    b1 = Branch(1, np.arange(2), np.array([0.0, 8.0]), np.array([1.2, 1.0]), pts(2, -1.0),
                [hand_segment(1, 0, 0.0, 8.0, 1.2, 1.0, 0.0)])
    b2 = Branch(2, np.arange(2), np.array([0.0, 6.0]), np.array([0.9, 0.7]), pts(2, -1.0),
                [hand_segment(2, 0, 0.0, 6.0, 0.9, 0.7, 0.0)])
    caps = {"in": CapEnd(0, "inlet"), "right": CapEnd(1, "outlet"), "left": CapEnd(2, "outlet")}
    return SegmentedTree({0: b0, 1: b1, 2: b2}, [Junction(0, (0,), (1, 2))], caps, "in", "automatic")


def steady_bcs(q: float, r_right: float, r_left: float) -> BoundaryConditions:
    bcs = BoundaryConditions()
    bcs.set_inflow(inflow_from_samples(np.array([0.0, 1.0]), np.array([q, q]), "constant"))
    bcs.add_outlets({"right": Resistance(r_right), "left": Resistance(r_left, 500.0)}, "test")
    return bcs


def last(df, name, column):
    return float(df[df["name"] == name][column].iloc[-1])


def test_steady_network_matches_hand_calculation_in_svzerod():
    tree, blood, mat = y_tree(), Blood(), Material()
    q, r_right, r_left, pd_left = 100.0, 1000.0, 2000.0, 500.0
    net = zerod_network(tree, steady_bcs(q, r_right, r_left), blood=blood, material=mat,
                        cycles=2, steps_per_cycle=11)
    assert [v["vessel_name"] for v in net["vessels"]] == [
        "branch0_seg0", "branch0_seg1", "branch0_seg2", "branch1_seg0", "branch2_seg0"]
    assert net["junctions"][0] == {"junction_name": "J0", "junction_type": "NORMAL_JUNCTION",
                                   "inlet_vessels": [2], "outlet_vessels": [3, 4]}
    assert [j["inlet_vessels"] + j["outlet_vessels"] for j in net["junctions"][1:]] == [[0, 1], [1, 2]]
    assert net["vessels"][3]["boundary_conditions"] == {"outlet": "right"}
    assert net["_rom2fmu_caps"]["left"] == {"vessel": "branch2_seg0", "end": "outlet", "bc_name": "left", "area_cm2": 0.7}
    assert net["_rom2fmu_caps"]["in"]["bc_name"] == "INFLOW"
    # hand calculation of the steady state
    vals = {s.name: vessel_values(s, blood, mat) for s in tree.segments}
    rt_right = vals["branch1_seg0"]["R_poiseuille"] + r_right
    rt_left = vals["branch2_seg0"]["R_poiseuille"] + r_left
    q_right = (q * rt_left + pd_left) / (rt_right + rt_left)  # equal junction pressure
    p_junction = q_right * rt_right
    p_in = p_junction + sum(vals[f"branch0_seg{k}"]["R_poiseuille"] * q
                            + vals[f"branch0_seg{k}"]["stenosis_coefficient"] * q * q for k in range(3))
    assert vals["branch0_seg1"]["stenosis_coefficient"] == pytest.approx(KT_STENOSIS * 1.06 / 2 * 0.5)
    df = svzerod.simulate(net)
    assert last(df, "branch1_seg0", "flow_out") == pytest.approx(q_right, rel=1e-7)
    assert last(df, "branch2_seg0", "flow_out") == pytest.approx(q - q_right, rel=1e-7)
    assert last(df, "branch0_seg2", "pressure_out") == pytest.approx(p_junction, rel=1e-7)
    assert last(df, "branch0_seg0", "pressure_in") == pytest.approx(p_in, rel=1e-7)
    # the lead's reader accepts it and keeps the cap map
    from rom2fmu.network.svzerod_json import network_from_dict, network_to_dict

    assert network_to_dict(network_from_dict(net))["_rom2fmu_caps"] == net["_rom2fmu_caps"]


def test_missing_and_misnamed_conditions():
    tree = y_tree()
    bcs = steady_bcs(1.0, 1.0, 1.0)
    del bcs.outlets["left"]
    with pytest.raises(InputError, match="cap left: no boundary condition"):
        zerod_network(tree, bcs)
    bcs.add_outlets({"lft": Resistance(1.0)}, "bc.yaml")
    with pytest.raises(InputError, match="bc.yaml: cap lft: no such outlet in the model; outlets are left, right"):
        zerod_network(tree, bcs)
    bcs = steady_bcs(1.0, 1.0, 1.0)
    bcs.inflow = None
    with pytest.raises(InputError, match="cap in \\(inlet\\): no inflow"):
        oned_model(tree, bcs)


def oned_deck(tree, bcs, **options) -> str:
    return write_deck(oned_model(tree, bcs, **options))


def test_oned_deck_segments_joints_tables():
    tree = y_tree()
    bcs = steady_bcs(100.0, 1000.0, 2000.0)
    bcs.outlets["left"] = RCR(100.0, 1e-4, 900.0)
    bcs.inflow = inflow_from_samples(np.linspace(0, 0.8, 5), np.array([10, 50, 30, 10, 10.0]), "wave")
    deck = oned_deck(tree, bcs, elements_per_cm=3.0, min_elements=5, dt_s=1e-3, cycles=4)
    cards = [line.split() for line in deck.splitlines() if line and not line.startswith("#")]
    segs = {c[1]: c for c in cards if c[0] == "SEGMENT"}
    assert list(segs) == [s.name for s in tree.segments]
    # name id length nElem inNode outNode Ain Aout Q0 mat loss angle upstream branch bc table
    s1 = segs["branch0_seg1"]
    assert s1[2:4] == ["1", "2.0"] and s1[4] == "6" and s1[11] == "STENOSIS" and s1[13] == "0"
    assert segs["branch0_seg0"][4] == "9" and segs["branch0_seg2"][4] == "15"
    assert segs["branch2_seg0"][4] == str(max(5, math.ceil(6.0 * 3.0)))
    assert float(segs["branch1_seg0"][7]) == 1.2 and float(segs["branch1_seg0"][8]) == 1.0
    assert segs["branch1_seg0"][15:] == ["RESISTANCE", "right_BC"]
    assert segs["branch2_seg0"][15:] == ["RCR", "left_BC"]
    assert all(segs[n][15:] == ["NOBOUND", "NONE"] for n in ("branch0_seg0", "branch0_seg1", "branch0_seg2"))
    # nodes chain the segments: each segment starts where its upstream neighbour ends
    assert segs["branch0_seg1"][5] == segs["branch0_seg0"][6] and segs["branch0_seg2"][5] == segs["branch0_seg1"][6]
    assert segs["branch1_seg0"][5] == segs["branch2_seg0"][5] == segs["branch0_seg2"][6]
    nodes = {c[1] for c in cards if c[0] == "NODE"}
    assert {s[5] for s in segs.values()} | {s[6] for s in segs.values()} == nodes
    joints = {c[1]: c[2:] for c in cards if c[0] in ("JOINTINLET", "JOINTOUTLET")}
    assert joints["J0_IN"] == ["1", "2"] and joints["J0_OUT"] == ["2", "3", "4"]
    assert "# cap left: outlet of branch2_seg0\n" in deck and "# cap in: inlet of branch0_seg0\n" in deck
    assert "DATATABLE left_BC LIST\n0.0 100.0\n0.0 0.0001\n0.0 900.0\n0.0 0.0\nENDDATATABLE" in deck
    solver = next(c for c in cards if c[0] == "SOLVEROPTIONS")
    assert solver[1:4] == ["0.001", "10", "3200"] and solver[5:7] == ["INFLOW", "FLOW"]
    assert ["MATERIAL", "MAT1", "OLUFSEN", "1.06", "0.04", "0.0", "2.0", "10000000.0", "-20.0", "10000000.0"] in cards
    assert read_deck(deck).segments == oned_model(tree, bcs, elements_per_cm=3.0, min_elements=5, dt_s=1e-3,
                                                  cycles=4).segments
    lin = oned_deck(tree, bcs, material=Material("linear", ehr=1.5e6))
    assert "MATERIAL MAT1 LINEAR 1.06 0.04 0.0 2.0 2000000.0" in lin
    small = oned_model(tree, bcs, material=Material("small_displacement", ehr=1.5e6))
    assert small.materials["MAT1"].kind == "SMALL_DISPLACEMENT" and small.materials["MAT1"].k1 == 2.0e6
    assert read_deck(write_deck(small)).materials == small.materials
    assert element_count(tree.segments[0], 100.0, 5) == 300


# --------------------------------------------------------------------------- real data

def test_oned_deck_and_zerod_network_describe_the_same_model():
    """Steady flow through uniform segments: the 1D solver on our deck and svzerod on our JSON
    give the same pressures (the 1D wall distends slightly under pressure: 1e-3)."""
    pytest.importorskip("rom2fmu.oned.solver")
    from rom2fmu.oned.solver import solve

    tree = y_tree()
    for b in tree.branches.values():
        b.segments = [hand_segment(s.branch, s.index, s.start_cm, s.length_cm, s.area_in_cm2, s.area_in_cm2, 0.0)
                      for s in b.segments]
    bcs = steady_bcs(20.0, 1000.0, 2000.0)
    oned = solve(oned_model(tree, bcs, dt_s=0.01, cycles=3, elements_per_cm=2))
    df = svzerod.simulate(zerod_network(tree, bcs, cycles=2, steps_per_cycle=11))
    for k, s in enumerate(tree.segments):
        fields = oned.segment(k)
        assert fields["pressure"][0, -1] == pytest.approx(last(df, s.name, "pressure_in"), rel=1e-3)
        assert fields["flow"][-1, -1] == pytest.approx(last(df, s.name, "flow_out"), rel=1e-4)


def test_coronary_outlet_runs_and_its_period_must_match():
    tree = y_tree()
    bcs = steady_bcs(10.0, 1000.0, 2000.0)
    bcs.inflow = inflow_from_samples(np.linspace(0.0, 0.8, 9), 10 + 5 * np.sin(np.linspace(0, 2 * np.pi, 9)), "wave")
    pim = tuple(1e4 * np.sin(np.linspace(0, np.pi, 5)))
    bcs.outlets["left"] = Coronary(1.0e3, 1.6e3, 8e-6, 6e-5, 5.0e2, 0.0, tuple(np.linspace(0, 0.8, 5)), pim)
    net = zerod_network(tree, bcs, cycles=3, steps_per_cycle=81)
    cor = next(b for b in net["boundary_conditions"] if b["bc_name"] == "left")
    assert cor["bc_type"] == "CORONARY" and cor["bc_values"]["Pim"] == list(pim)
    df = svzerod.simulate(net)
    assert np.isfinite(df["pressure_in"]).all() and df[df["name"] == "branch2_seg0"]["flow_out"].mean() > 0
    bcs.outlets["left"] = Coronary(1.0e3, 1.6e3, 8e-6, 6e-5, 5.0e2, 0.0, (0.0, 1.0), (0.0, 0.0))
    with pytest.raises(InputError, match="cap left: Pim period 1 s differs from the inflow period 0.8 s"):
        zerod_network(tree, bcs)


def cap_waveforms(df, net, cap):
    """(pressure, flow) at a cap's vessel end over the last cycle (its end point dropped,
    so that means over the samples are cycle means)."""
    info = net["_rom2fmu_caps"][cap]
    rows = df[df["name"] == info["vessel"]]
    side = "in" if info["end"] == "inlet" else "out"
    return rows[f"pressure_{side}"].to_numpy()[:-1], rows[f"flow_{side}"].to_numpy()[:-1]


def test_builtin_stenosed_bifurcation_gives_the_analytic_stenosis_coefficient(tmp_path):
    """The built-in demo (a bifurcation, 60 % area stenosis in outlet_1, radius 0.45 cm) built
    through the whole pipeline: the stenosis coefficient of outlet_1's branch is the Young-Tsai
    value of its known areas, the healthy daughter has next to none."""
    pytest.importorskip("rom2fmu.geometry.idealized")
    from rom2fmu.geometry.idealized import demo_model, demo_surface, write_model_surface

    model = demo_model()
    stenosed = model.vessels[1]
    assert model.ends[1].name == "outlet_1" and stenosed.stenosis is not None
    write_model_surface(demo_surface(), tmp_path / "demo.vtp")
    out = tmp_path / "demo.json"
    assert main([str(tmp_path / "demo.vtp"), "-o", str(out), "--default-outlets", "--quiet"]) == 0
    net = json.loads(out.read_text())
    caps = net["_rom2fmu_caps"]
    assert net["_rom2fmu"]["inlet"] == "inlet" and set(caps) == {"inlet", "outlet_1", "outlet_2"}
    branch_of = {c: caps[c]["vessel"].split("_seg")[0] for c in caps}
    s_branch = {b: sum(v["zero_d_element_values"]["stenosis_coefficient"] for v in net["vessels"]
                       if v["vessel_name"].startswith(b + "_")) for b in set(branch_of.values())}
    a0 = math.pi * stenosed.radius_cm**2
    a_s = (1.0 - stenosed.stenosis.area_reduction) * a0
    analytic = KT_STENOSIS * 1.06 / 2 * (a0 / a_s - 1.0) ** 2 / a0**2
    assert s_branch[branch_of["outlet_1"]] == pytest.approx(analytic, rel=0.05)
    assert s_branch[branch_of["outlet_2"]] < 0.01 * analytic
    assert s_branch[branch_of["inlet"]] < 0.01 * analytic
    df = svzerod.simulate(net)
    _, q1 = cap_waveforms(df, net, "outlet_1")
    _, q2 = cap_waveforms(df, net, "outlet_2")
    assert q1.mean() < q2.mean()  # the stenosed daughter carries less flow


@pytest.mark.parametrize("make, message", [
    (lambda: Blood(density=-1.06), r"density=-1.06: must be a finite positive number"),
    (lambda: Blood(viscosity=float("nan")), r"viscosity=nan: must be a finite positive number"),
    (lambda: Material("linear", ehr=0.0), r"ehr=0.0: must be a finite positive number"),
    (lambda: Material("olufsen", k3=-1.0), r"k1=1e\+07, k3=-1: Olufsen's wall needs k1 >= 0 and k3 > 0"),
    (lambda: Material("olufsen", k2=float("inf")), r"k2=inf: must be finite"),
    (lambda: oned_deck(y_tree(), steady_bcs(1.0, 1.0, 1.0), dt_s=0.0), r"dt_s=0.0: must be a finite positive"),
    (lambda: zerod_network(y_tree(), steady_bcs(1.0, 1.0, 1.0), cycles=0), r"cycles=0, steps_per_cycle=1000: need"),
])
def test_bad_builder_options_name_their_keyword(make, message):
    with pytest.raises(InputError, match=message) as err:
        make()
    assert err.value.option in message
