"""1D decks that must be refused in one line (names that would write outside the output
folder, joints that cannot be solved, unphysical values), and the output folder replaced
as a whole."""
from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

from rom2fmu.errors import InputError
from rom2fmu.oned import read_deck, solve, write_results
from tests.test_oned_deck import TUBE

BIFURCATION = """\
MODEL bif_
JOINT J1 1 INSEGS OUTSEGS
JOINTINLET INSEGS 1 0
JOINTOUTLET OUTSEGS 2 1 2
SEGMENT seg0 0 8.6 10 0 1 2.3 2.3 0.0 MAT1 NONE 0.0 0 0 NOBOUND NONE
SEGMENT seg1 1 8.5 10 1 3 1.1 1.1 0.0 MAT1 NONE 0.0 0 0 RESISTANCE R_VALS
SEGMENT seg2 2 8.5 10 1 2 1.1 1.1 0.0 MAT1 NONE 0.0 0 0 RCR RCR_VALS
DATATABLE R_VALS LIST
0.0 991.36
ENDDATATABLE
DATATABLE RCR_VALS LIST
0.0 100.0
0.0 1e-4
0.0 900.0
ENDDATATABLE
DATATABLE FLOW LIST
0.0 7.985
1.0 7.985
ENDDATATABLE
SOLVEROPTIONS 0.01 5 10 2 FLOW FLOW 1.0e-8 1 1
MATERIAL MAT1 OLUFSEN 1.06 0.04 0 2.0 2.0e7 -22.5267 8.65e5
OUTPUT TEXT
"""


@pytest.mark.parametrize("edit, message", [
    (("MODEL bif_", "MODEL ../../escaped_"), "line 1: MODEL: name '../../escaped_' is not a safe file-name part"),
    (("MODEL bif_", "MODEL /tmp/anywhere_"), "line 1: MODEL: name '/tmp/anywhere_'"),
    (("MODEL bif_", "MODEL .hidden"), "line 1: MODEL: name '.hidden'"),
    (("SEGMENT seg1 1", "SEGMENT ../seg1 1"), "line 6: SEGMENT ../seg1: name '../seg1'"),
    (("JOINTOUTLET OUTSEGS 2 1 2", "JOINTOUTLET OUTSEGS 3 0 1 2"),
     "line 2: JOINT J1: segment 0 is both an inlet and an outlet of the joint"),
    (("JOINTOUTLET OUTSEGS 2 1 2", "JOINTOUTLET OUTSEGS 3 1 2 2"), "line 4: JOINTOUTLET OUTSEGS: segment id 2 is listed twice"),
    (("JOINTINLET INSEGS 1 0", "JOINTINLET INSEGS 2 0 0"), "line 3: JOINTINLET INSEGS: segment id 0 is listed twice"),
    (("JOINTINLET INSEGS 1 0\nJOINTOUTLET OUTSEGS 2 1 2", "JOINTINLET INSEGS 1 1\nJOINTOUTLET OUTSEGS 2 0 2"),
     "segment 0 leaves the joint but is the network's inlet segment"),
    (("SEGMENT seg0 0 8.6", "SEGMENT seg0 0 inf"), "line 5: SEGMENT length_cm: 'inf' is not a float"),
    (("0.0 991.36", "0.0 -991.36"), "line 8: DATATABLE R_VALS: RESISTANCE R = -991.36 for segment seg1 is not positive"),
    (("0.0 1e-4", "0.0 -1e-4"), "line 11: DATATABLE RCR_VALS: RCR C = -0.0001 for segment seg2 is not positive"),
    (("0.0 900.0", "0.0 nan"), "line 14: DATATABLE RCR_VALS row: 'nan' is not a float"),
    (("OLUFSEN 1.06", "OLUFSEN -1.06"), "line 21: MATERIAL MAT1: density must be positive"),
    (("0 2.0 2.0e7 -22.5267 8.65e5", "0 2.0 -2.0e7 -22.5267 8.65e5"), "line 21: MATERIAL MAT1: the wall stiffness"),
    (("0 2.0 2.0e7", "0 -2.0 2.0e7"), "line 21: MATERIAL MAT1: velocity-profile exponent zeta -2 is negative"),
])
def test_unsafe_or_unphysical_decks_are_one_line(tmp_path, edit, message):
    assert edit[0] in BIFURCATION
    path = tmp_path / "bad.in"
    path.write_text(BIFURCATION.replace(*edit))
    with pytest.raises(InputError) as err:
        read_deck(path)
    text = str(err.value)
    assert text.startswith(f"{path}: ") and message in text and "\n" not in text, text
    assert "; " in text.split(message, 1)[1]                     # a fix follows


def test_cli_refuses_an_escaping_model_name_and_writes_nothing(tmp_path):
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    (work / "bad.in").write_text(BIFURCATION.replace("MODEL bif_", "MODEL ../../escaped_"))
    run = subprocess.run([sys.executable, "-m", "rom2fmu.cli", "simulate", "bad.in", "-o", "out"], cwd=work,
                         capture_output=True, text=True)
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and "MODEL" in run.stderr, run.stderr
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")) == ["a", "a/b", "a/b/bad.in"]


def test_a_model_built_in_code_with_an_unsafe_name_is_refused(tmp_path):
    result = solve(read_deck(BIFURCATION))
    result.model = dataclasses.replace(result.model, name="../up_")
    with pytest.raises(InputError, match=r"MODEL: name '\.\./up_' is not a safe file-name part"):
        write_results(result, tmp_path / "out")
    assert list(tmp_path.iterdir()) == []


def test_the_output_folder_is_replaced_as_a_whole(tmp_path):
    out = tmp_path / "out"
    first = write_results(solve(read_deck(TUBE)), out)
    assert {p.name for p in out.iterdir()} == {p.name for p in first} and len(first) == 6
    second = write_results(solve(read_deck(BIFURCATION)), out)
    assert {p.name for p in out.iterdir()} == {p.name for p in second}           # no tube_ file is left
    assert all(p.name.startswith("bif_") for p in second) and len(second) == 16
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]                  # no temporary left


def test_an_output_folder_with_other_files_is_not_replaced(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match=r"out: holds 1 file\(s\) that are not 1D results \(e\.g\. 'notes\.txt'\)"):
        write_results(solve(read_deck(TUBE)), out)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match="is a file; give a folder"):
        write_results(solve(read_deck(TUBE)), tmp_path / "file")
    with pytest.raises(InputError, match=r"out: cannot write \(.*file is a file, not a folder\)"):
        write_results(solve(read_deck(TUBE)), tmp_path / "file" / "out")
