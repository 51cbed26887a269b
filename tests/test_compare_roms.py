"""`rom2fmu compare` between two ROMs of one generated model: 0D against 1D, two segmentations.

The model is built by `rom2fmu build` from SimVascular's labelled centerline of the demo aorta
with its inflow and default RCR outlets; caps keep the names cap_0 (inlet), cap_1, cap_2 in
the 0D network and in the 1D deck, so the two pair by name.
"""
from __future__ import annotations

import json

import pytest
import svzerod  # the 0D peer runs the 0D networks here (fast); the 1D side is rom2fmu's solver

from rom2fmu.cli import main
from rom2fmu.compare import compare_files


@pytest.fixture(scope="module")
def demo(shared_data, tmp_path_factory):
    folder = shared_data / "sv_demo_aorta_iliac"
    tmp = tmp_path_factory.mktemp("roms")
    common = [str(folder / "centerlines.vtp"), "--inflow", str(folder / "inflow.flow"), "--default-outlets", "--quiet"]

    def zero_d(name: str, *extra: str):
        path = tmp / f"{name}.json"
        assert main(["build", *common, *extra, "--cycles", "6", "-o", str(path)]) == 0
        csv = tmp / f"{name}.csv"
        svzerod.simulate(json.loads(path.read_text())).to_csv(csv, index=False)
        return path, csv

    return {"tmp": tmp, "common": common, "auto": zero_d("auto"), "three": zero_d("three", "--segments", "3")}


def test_two_segmentations(demo):
    (net_auto, csv_auto), (net_three, csv_three) = demo["auto"], demo["three"]
    cmp = compare_files(csv_three, csv_auto, network=net_three, reference_network=net_auto)
    assert cmp.pairs == {"cap_0": "cap_0", "cap_1": "cap_1", "cap_2": "cap_2"} and cmp.pairing == "equal names"
    # the same vessels cut differently: within the paper's 0D-vs-3D spread (~2 % P, ~4 % Q)
    assert 0.0 < 100 * cmp.errors.mean("pressure", "avg") < 2.0
    assert 0.0 < 100 * cmp.errors.mean("flow", "avg") < 4.0
    assert set(cmp.model.branches) == set(cmp.reference.branches) == {"branch0", "branch1", "branch2"}
    # the branch paths are the sums of segment lengths: the same branch is as long either way
    for name, profile in cmp.model.branches.items():
        assert profile.path_cm[-1] == pytest.approx(cmp.reference.branches[name].path_cm[-1], rel=1e-6)
        assert len(profile.path_cm) == 4  # three segments: four stations


def test_zero_d_against_one_d(demo, capsys):
    tmp = demo["tmp"]
    deck = tmp / "demo.in"
    # 12 cycles: the 1D solver starts at rest and the outlets' RC time is 1 s
    assert main(["build", *demo["common"], "--cycles", "12", "--elements-per-cm", "2", "-o", str(deck)]) == 0
    assert main(["simulate", str(deck), "-o", str(tmp / "oned"), "--quiet"]) == 0
    capsys.readouterr()
    net_auto, csv_auto = demo["auto"]
    report = tmp / "report_1d"
    assert main(["compare", str(tmp / "oned"), "--network", str(deck), "--reference", str(csv_auto),
                 "--reference-network", str(net_auto), "-o", str(report)]) == 0
    metrics = json.loads((report / "metrics.json").read_text())
    assert metrics["caps"]["cap_1"]["model_cap"] == "cap_1" and metrics["caps"]["cap_0"]["model_cap"] == "INFLOW"
    # 1D and 0D of one geometry agree as in the paper (1D vs 3D ~1.8 % P, ~3.4 % Q on average)
    assert metrics["pressure_avg"] < 3.0 and metrics["flow_avg"] < 2.0
    assert (report / "branch_pressure_systole.png").read_bytes()[:4] == b"\x89PNG"
    assert "| cap_2 | cap_2 |" in capsys.readouterr().out
