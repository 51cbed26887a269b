"""openBF files as openBF users write them (generated here): tapered vessels without a wall
thickness, ``outlet: wk3`` switches, keys with spaces, the default inlet file name. The BC
converter reads their boundary conditions; the 1D reader says what it needs; broken files
are one line."""
from __future__ import annotations

import pytest
import yaml

from rom2fmu.errors import InputError
from rom2fmu.network.build.openbf_bc import read_openbf_conditions
from rom2fmu.oned.openbf import read_openbf
from testkit.cli_run import refused, write

NETWORK = {
    "project_name": "tree3",
    "blood": {"rho": 1060.0, "mu": 0.004},
    "network": [
        {"label": "root", "sn": 1, "tn": 2, "L": 0.05, "E": 400e3, "Rp": 0.012, "Rd": 0.011, "gamma profile": 9},
        {"label": "left", "sn": 2, "tn": 3, "L": 0.04, "E": 500e3, "Rp": 0.008, "Rd": 0.007, "outlet": "wk3",
         "R1": 1.5e8, "R2": 1.2e9, "Cc": "8.0e-10"},
        {"label": "right", "sn": 2, "tn": 4, "L": 0.04, "E": 500e3, "R0": 0.006, "h0": 6e-4,
         "R1": 2.0e8, "R2": 1.6e9, "Cc": 6.0e-10},
    ],
}
INLET = "0.0 1.0e-5\n0.4 9.0e-5\n0.8 1.0e-5\n"


def _write(folder, spec=NETWORK, inlet=INLET, name="tree3_inlet.dat"):
    (folder / name).write_text(inlet)
    path = folder / "tree3.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def test_windkessels_of_a_tapered_network_without_walls_convert_exactly(tmp_path):
    """No inlet_file: openBF's <project_name>_inlet.dat; Cc written as '8.0e-10' (YAML 1.1 reads a
    string) is a number; only 'right' gives E, h0 and R0, so only its wall is reported."""
    c = read_openbf_conditions(_write(tmp_path))
    assert list(c.outlets) == ["left", "right"]
    left, right = c.outlets["left"], c.outlets["right"]
    assert (left.Rp, left.C, left.Rd) == (1.5e8 * 1e-5, 8.0e-10 * 1e5, 1.2e9 * 1e-5)
    assert (right.Rp, right.C, right.Rd) == (2.0e8 * 1e-5, 6.0e-10 * 1e5, 1.6e9 * 1e-5)
    assert list(c.inflow.q_ml_s) == pytest.approx([10.0, 90.0, 10.0], rel=1e-12)
    assert [(w.label, w.radius_cm, w.eh_over_r) for w in c.walls] == [("right", 0.6, 500e3 * 10 * 6e-4 / 0.006)]
    assert (c.density, c.viscosity) == (1.06, 0.04)


def test_the_converter_command_on_such_a_network(tmp_path, capsys):
    from rom2fmu.cli import main

    _write(tmp_path)
    assert main(["convert-bc", str(tmp_path / "tree3.yaml"), "-o", str(tmp_path / "bc.yaml")]) == 0
    out = capsys.readouterr().out
    assert "2 RCR outlets (left, right)" in out and "the file gives no h0" not in out  # one wall given
    from rom2fmu.network.build.bc_file import read_bc_file

    left = read_bc_file(tmp_path / "bc.yaml").outlets["left"]  # rom2fmu's reader: YAML 1.2 numbers such as 8e-05
    assert (left.Rp, left.C, left.Rd, left.Pd) == pytest.approx((1500.0, 8.0e-5, 12000.0, 0.0), rel=1e-15)


def test_the_1d_reader_names_what_a_tapered_vessel_lacks(tmp_path):
    with pytest.raises(InputError, match=r"tree3.yaml: vessel root: no R0, h0; this 1D reader takes uniform vessels"):
        read_openbf(_write(tmp_path))


@pytest.mark.parametrize("change, names", [
    (lambda s: s["network"][1].pop("R2"), ["vessel left", "outlet 'wk3' without R2", "three-element"]),
    (lambda s: s["network"][2].update(outlet="reflection"), ["vessel right", "outlet 'reflection'"]),
    (lambda s: s["network"][1].update(R1="lots"), ["vessel left: R1", "'lots' is not a number"]),
    (lambda s: s["network"][1].update(R1=float("inf")), ["vessel left: R1", "is not finite"]),
    (lambda s: s.pop("network"), ["not an openBF network"]),
])
def test_bad_openbf_files_are_one_line(tmp_path, capsys, change, names):
    spec = yaml.safe_load(yaml.safe_dump(NETWORK))
    change(spec)
    path = _write(tmp_path, spec)
    refused(["convert-bc", str(path), "-o", str(tmp_path / "bc.yaml")], tmp_path, capsys, "tree3.yaml", *names)


def test_broken_yaml_and_inlet_files_are_one_line(tmp_path, capsys):
    write(tmp_path, "broken.yaml", "network: [\n  - label: a\n")
    refused(["convert-bc", str(tmp_path / "broken.yaml"), "-o", str(tmp_path / "bc.yaml")], tmp_path, capsys,
            "broken.yaml", "YAML:")
    _write(tmp_path, inlet="0.0 nan\n0.5 1\n")
    refused(["convert-bc", str(tmp_path / "tree3.yaml"), "-o", str(tmp_path / "bc.yaml")], tmp_path, capsys,
            "tree3_inlet.dat", "two finite rows")


def test_the_benchmark_adan56_network_converts(shared_data):
    """ADAN56 (tapered vessels, no h0, `outlet: wk3`): 31 Windkessels, the file's numbers in CGS."""
    path = shared_data / "oned_benchmark_boileau2015" / "adan56" / "openBF_params" / "adan56.yaml"
    c = read_openbf_conditions(path)
    assert len(c.outlets) == 31 and c.walls == ()
    spec = yaml.safe_load(path.read_text())
    first = next(v for v in spec["network"] if v.get("outlet") == "wk3")
    bc = c.outlets[first["label"]]
    assert (bc.Rp, bc.C, bc.Rd) == pytest.approx((float(first["R1"]) * 1e-5, float(first["Cc"]) * 1e5,
                                                  float(first["R2"]) * 1e-5), rel=1e-15)


def test_blood_without_its_viscosity_is_one_line(tmp_path, capsys):
    spec = yaml.safe_load(yaml.safe_dump(NETWORK))
    del spec["blood"]["mu"]
    path = _write(tmp_path, spec)
    refused(["convert-bc", str(path), "-o", str(tmp_path / "bc.yaml")], tmp_path, capsys, "tree3.yaml", "blood: no mu")
