"""svOneDSolver deck reading and writing: every card, and one clear error per bad deck."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from rom2fmu.errors import InputError
from rom2fmu.oned import read_deck, solve, write_deck, write_results

TUBE = """\
MODEL tube_
NODE 0 0.0 0.0 0.0
NODE 1 0.0 0.0 10.0
SEGMENT seg0 0 10.0 20 0 1 1.0 1.0 0.0 MAT1 NONE 0.0 0 0 RESISTANCE OUT
DATATABLE INLET LIST
0.0 100.0
10.0 100.0
ENDDATATABLE
DATATABLE OUT LIST
0.0 100.0
ENDDATATABLE
SOLVEROPTIONS 0.001 100 300 2 INLET FLOW 1.0e-8 1 1
MATERIAL MAT1 OLUFSEN 1.06 0.04 0 2.0 1.0e15 -20 1e9
OUTPUT TEXT
"""


def test_every_reference_deck_reads(shared_data):
    decks = sorted((shared_data / "svoned_cases").glob("*.in"))
    assert len(decks) == 19
    for path in decks:
        model = read_deck(path)
        assert model.segments and model.options is not None
        # the writer's text reads back to the same model
        again = read_deck(write_deck(model))
        assert again.segments == model.segments and again.joints == model.joints
        assert again.tables == model.tables and again.materials == model.materials
        assert again.options == model.options


def test_cards_are_read_with_their_values(shared_data):
    m = read_deck(shared_data / "svoned_cases" / "Left_coronary_inlet_pressure_wave_outlet_coronary.in")
    assert m.name == "LC_inP0"
    assert m.options.inlet_type == "PRESSURE_WAVE" and m.options.dt_s == 0.005
    mat = m.materials["MAT1"]
    assert (mat.kind, mat.pref_barye, mat.zeta, mat.k1, mat.k2, mat.k3) == ("OLUFSEN", 0.0, 1.0, 1.48e7, -22.5267, 8.65e5)
    cor = [s for s in m.segments if s.outlet == "CORONARY"]
    assert len(cor) == 6
    table = m.tables[cor[0].outlet_table]
    assert table.times[:6] == (-1.0,) * 6 and table.values[0] == pytest.approx(102060.056033825487)
    j = m.joints[0]
    assert (j.name, j.node) == ("J0", "91")
    b = read_deck(shared_data / "svoned_cases" / "bifurcation_R.in")
    assert b.joints[0].inlet_segments == (0,) and b.joints[0].outlet_segments == (1, 2)
    lin = read_deck(TUBE.replace("MATERIAL MAT1 OLUFSEN 1.06 0.04 0 2.0 1.0e15 -20 1e9",
                                 "MATERIAL MAT1 LINEAR 1.06 0.04 0 2.0 1.0e8"))
    assert lin.materials["MAT1"].kind == "LINEAR" and lin.materials["MAT1"].k1 == 1.0e8


@pytest.mark.parametrize("edit, where", [
    (("OUTPUT TEXT", "OUTPUT TEXT\nFOO 1 2"), "line 15: FOO: unknown card"),
    (("SEGMENT seg0 0 10.0 20", "SEGMENT seg0 0 10.0"), "line 4: SEGMENT: 15 fields"),
    (("MAT1 NONE", "MAT2 NONE"), "line 4: SEGMENT seg0: material 'MAT2' is not defined"),
    (("0.0 100.0\n10.0 100.0\nENDDATATABLE", "0.0 100.0\n10.0 100.0\n"), "DATATABLE"),
    (("10.0 100.0", "10.0 abc"), "line 7: DATATABLE INLET row: 'abc' is not a float"),
    (("10.0 100.0", "10.0 nan"), "line 7: DATATABLE INLET row: 'nan' is not a float"),
    (("SOLVEROPTIONS 0.001 100 300", "SOLVEROPTIONS -0.001 100 300"), "line 12: SOLVEROPTIONS: time step"),
    (("INLET FLOW", "INLET VOLUME"), "inlet type 'VOLUME'"),
    (("RESISTANCE OUT", "RESISTANCE NOTABLE"), "outlet table 'NOTABLE' is not defined"),
    (("RESISTANCE OUT", "NOBOUND NONE"), "neither in a joint nor given a condition"),
    (("SEGMENT seg0 0 10.0 20", "SEGMENT seg0 0 10.0 2.5"), "'2.5' is not a int"),
])
def test_bad_decks_name_file_line_and_fix(tmp_path, edit, where):
    path = tmp_path / "bad.in"
    path.write_text(TUBE.replace(*edit))
    with pytest.raises(InputError) as err:
        read_deck(path)
    message = str(err.value)
    assert message.startswith(str(path)) and where in message and ";" in message


def test_steady_tube_matches_poiseuille_and_writes_dat(tmp_path):
    """Rigid tube, Q = 100 mL/s into R = 100: p_out = 10000, p_in = p_out + 8 pi mu L Q / A^2."""
    result = solve(read_deck(TUBE))
    seg = result.segment(0)
    assert seg["pressure"][-1, -1] == pytest.approx(10000.0, rel=1e-9)
    assert seg["pressure"][0, -1] == pytest.approx(10000.0 + 8 * np.pi * 0.04 * 10.0 * 100.0, rel=1e-7)
    assert seg["wss"][0, -1] == pytest.approx(4 * 0.04 * 100.0 / (np.pi * (1 / np.pi) ** 1.5), rel=1e-5)
    paths = write_results(result, tmp_path / "out")
    assert len(paths) == 6
    dat = np.loadtxt(tmp_path / "out" / "tube_seg0_pressure.dat")
    assert dat.shape == (21, 4) and dat[0, -1] == pytest.approx(seg["pressure"][0, -1], rel=1e-11)
    csv = (tmp_path / "out" / "tube_results.csv").read_text().splitlines()
    assert csv[0].startswith("time_s,segment,end,flow_ml_s") and len(csv) == 1 + 4 * 2


def test_cli_simulate_deck(tmp_path):
    deck = tmp_path / "tube.in"
    deck.write_text(TUBE)
    out = tmp_path / "res"
    run = subprocess.run([sys.executable, "-m", "rom2fmu.cli", "simulate", str(deck), "-o", str(out), "--quiet"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert (out / "tube_seg0_flow.dat").is_file()
    deck.write_text(TUBE.replace("MAT1 NONE", "MAT2 NONE"))
    run = subprocess.run([sys.executable, "-m", "rom2fmu.cli", "simulate", str(deck), "-o", str(tmp_path / "x")],
                         capture_output=True, text=True)
    assert run.returncode == 2 and "Traceback" not in run.stderr and "MAT2" in run.stderr
    assert not (tmp_path / "x").exists()


def test_generated_deck_from_a_centerline_runs(shared_data, tmp_path):
    """The hand-over with the geometry pipeline: ``rom2fmu build CENTERLINE -o model.in``
    writes a deck that reads and runs (the demo aorta's SimVascular centerline, first
    0.2 s); mass is conserved at every joint and the inflow enters unchanged."""
    import dataclasses

    deck = tmp_path / "demo.in"
    demo = shared_data / "sv_demo_aorta_iliac"
    run = subprocess.run([sys.executable, "-m", "rom2fmu.cli", "build", str(demo / "centerlines.vtp"), "-o", str(deck),
                          "--inflow", str(demo / "inflow.flow"), "--default-outlets", "--quiet"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    model = read_deck(deck)
    model.options = dataclasses.replace(model.options, n_steps=200, save_every=10)
    res = solve(model)
    index = model.segment_index()
    for j in model.joints:
        q_in = sum(res.segment(index[i])["flow"][-1] for i in j.inlet_segments)
        q_out = sum(res.segment(index[o])["flow"][0] for o in j.outlet_segments)
        assert np.allclose(q_in, q_out, rtol=1e-9, atol=1e-9)
    table = model.tables[model.options.inlet_table]
    t = res.times_s[1:]
    assert np.allclose(res.segment(0)["flow"][0][1:], np.interp(t % table.times[-1], table.times, table.values),
                       rtol=1e-12, atol=1e-9)
    assert np.all(res.segment(0)["pressure"][0] >= 0.0)
