"""Boundary conditions: SimVascular files, rom2fmu's JSON/YAML format, sign detection, defaults."""
from __future__ import annotations

import json

import numpy as np
import pytest

from rom2fmu.errors import InputError
from rom2fmu.network import bc_files as bf


def test_demo_files(shared_data):
    d = shared_data / "sv_demo_aorta_iliac"
    inflow = bf.read_inflow(d / "inflow.flow")
    assert not inflow.flipped
    assert len(inflow.t_s) == 20 and inflow.period_s == pytest.approx(0.588)
    assert inflow.q_ml_s[4] == pytest.approx(25.9664)
    assert bf.read_rcrt(d / "rcrt.dat") == {"cap_right_iliac": bf.RCR(90.0, 8e-4, 1200.0, 0.0)}
    assert bf.read_resistance(d / "resistance.dat") == {"cap_aorta_2": bf.Resistance(10.0, 0.0)}


def test_negative_inflow_convention_is_detected_and_stated(shared_data):
    path = shared_data / "vmr_0075_1001" / "inflow_svsolver_sign.txt"
    raw = np.loadtxt(path)
    inflow = bf.read_inflow(path)
    assert inflow.flipped
    np.testing.assert_array_equal(inflow.q_ml_s, -raw[:, 1])
    assert inflow.mean_ml_s > 0
    bcs = bf.BoundaryConditions()
    bcs.set_inflow(inflow)
    assert "negative = into the model" in bcs.notes[0]
    kept = bf.read_inflow(path, sign="positive")
    np.testing.assert_array_equal(kept.q_ml_s, raw[:, 1])


@pytest.mark.parametrize("text, line", [("0 1\n0.1 nan\n", 2), ("0 1\n0.1 2\n0.2 inf\n", 3), ("0 1\n0.1 x\n", 2)])
def test_nan_in_inflow_names_file_and_line(tmp_path, text, line):
    f = tmp_path / "inflow.flow"
    f.write_text(text)
    with pytest.raises(InputError, match=rf"inflow.flow: line {line}: "):
        bf.read_inflow(f)


def test_nan_in_rcrt_and_resistance_names_the_line(tmp_path):
    f = tmp_path / "rcrt.dat"
    f.write_text("2\n2\nout\n90\nNaN\n1200\n0.0 0.0\n1.0 0.0\n")
    with pytest.raises(InputError, match=r"rcrt.dat: line 5: value NaN is not finite"):
        bf.read_rcrt(f)
    g = tmp_path / "resistance.dat"
    g.write_text("a 10\nb nan\n")
    with pytest.raises(InputError, match=r"resistance.dat: line 2"):
        bf.read_resistance(g)


def test_time_varying_pd_and_nameless_rcrt_are_rejected(tmp_path):
    f = tmp_path / "rcrt.dat"
    f.write_text("2\n2\nout\n90\n1e-3\n1200\n0.0 0.0\n1.0 10.0\n")
    with pytest.raises(InputError, match="face out: distal pressure varies"):
        bf.read_rcrt(f)
    f.write_text("2\n2\n90\n1e-3\n1200\n0.0 0.0\n1.0 0.0\n")
    with pytest.raises(InputError, match="expected a face name"):
        bf.read_rcrt(f)


def coronary_coefficients(ra, ra2, ca, cc, rv):
    """svSolver's cort.dat coefficients of Kim et al.'s coronary model (forward formulas)."""
    q = (ra + ra2 + rv, ra * ca * (ra2 + rv) + cc * (ra + ra2) * rv, ca * cc * ra * ra2 * rv)
    p = (1.0, ra2 * ca + rv * (ca + cc), ca * cc * ra2 * rv)
    b = (0.0, cc * rv, 0.0)
    return q, p, b


def test_cort_dat_recovers_the_lumped_parameters(tmp_path):
    values = {"LCA": (1.02e5, 1.66e5, 8.29e-7, 6.71e-6, 5.10e4), "RCA": (2.0e5, 3.1e5, 4.0e-7, 3.0e-6, 9.0e4)}
    lines = ["1001"]
    for name, v in values.items():
        q, p, b = coronary_coefficients(*v)
        lines += ["1001", name, *map(repr, q + p + b), "0.0", "100.0", "0.0 0.0", "0.4 1.5e5", "0.8 0.0"]
    f = tmp_path / "cort.dat"
    f.write_text("\n".join(lines) + "\n")
    cor = bf.read_coronary(f)
    assert sorted(cor) == ["LCA", "RCA"]
    for name, v in values.items():
        c = cor[name]
        assert (c.Ra1, c.Ra2, c.Ca, c.Cc, c.Rv1) == pytest.approx(v, rel=1e-10)
        assert c.t == (0.0, 0.4, 0.8) and c.Pim == (0.0, 1.5e5, 0.0)
    # coefficients that no positive parameter set gives
    q, p, b = coronary_coefficients(*values["LCA"])
    bad = ["1001", "1001", "X", *map(repr, q[:1] + (2 * q[1],) + q[2:] + p + b), "0", "100", "0 0", "1 0"]
    f.write_text("\n".join(bad) + "\n")
    with pytest.raises(InputError, match="face X: coronary coefficients"):
        bf.read_coronary(f)


def test_rom2fmu_format_json_and_yaml_with_mmhg(tmp_path):
    data = {
        "pressure_unit": "mmHg",
        "inflow": {"t": [0.0, 0.5, 1.0], "Q": [-10.0, -90.0, -10.0]},
        "outlets": {
            "out_a": {"type": "RCR", "Rp": 1.0, "C": 0.5, "Rd": 10.0},
            "out_b": {"type": "resistance", "R": 20.0, "Pd": 5.0},
            "lca": {"type": "CORONARY", "Ra1": 1.0, "Ra2": 2.0, "Ca": 0.01, "Cc": 0.02, "Rv1": 3.0,
                    "P_v": 4.0, "t": [0.0, 1.0], "Pim": [0.0, 0.0]},
        },
    }
    j = tmp_path / "bc.json"
    j.write_text(json.dumps(data))
    y = tmp_path / "bc.yaml"
    import yaml

    y.write_text(yaml.safe_dump(data))
    for path in (j, y):
        bcs = bf.read_bc_file(path)
        mm = bf.MMHG
        assert bcs.inflow.flipped and bcs.inflow.q_ml_s.tolist() == [10.0, 90.0, 10.0]
        assert bcs.outlets["out_a"] == bf.RCR(mm, 0.5 / mm, 10 * mm, 0.0)
        assert bcs.outlets["out_b"] == bf.Resistance(20 * mm, 5 * mm)
        c = bcs.outlets["lca"]
        assert (c.Ra1, c.Ra2, c.Ca, c.Cc, c.Rv1, c.P_v) == pytest.approx((mm, 2 * mm, 0.01 / mm, 0.02 / mm, 3 * mm, 4 * mm))
        assert bcs.sources["out_a"] == str(path)


def test_rom2fmu_format_errors(tmp_path):
    f = tmp_path / "bc.json"
    cases = [
        ('{"outlets": {"a": {"type": "RCR", "Rp": 1, "C": 1}}}', "outlets: a: key 'Rd' missing"),
        ('{"outlets": {"a": {"type": "RCR", "Rp": 1, "C": 1, "Rd": 1, "R": 2}}}', "unknown key 'R' for RCR"),
        ('{"outlets": {"a": {"type": "WINDKESSEL"}}}', "type 'WINDKESSEL' unknown"),
        ('{"outlet": {}}', "unknown top-level key 'outlet'"),
        ('{"inflow": {"Q": [1, 2], "t": [0]}}', "different lengths"),
        ('{"outlets": {"a": {"type": "RESISTANCE", "R": "ten"}}}', "is not a number"),
        ('{"outlets": {', "invalid JSON at line 1, column 14"),
    ]
    for text, message in cases:
        f.write_text(text)
        with pytest.raises(InputError, match=message):
            bf.read_bc_file(f)
    y = tmp_path / "bc.yaml"
    y.write_text("outlets:\n  a: [1, 2\n")
    with pytest.raises(InputError, match="bc.yaml: invalid YAML at line 3, column 1"):
        bf.read_bc_file(y)
    with pytest.raises(InputError, match="nope.json: cannot read the boundary-condition file"):
        bf.read_bc_file(tmp_path / "nope.json")
    f.write_text('{"inflow": 80.0}')
    inflow = bf.read_bc_file(f).inflow
    assert inflow.mean_ml_s == 80.0


def test_caps_are_checked_by_name():
    bcs = bf.BoundaryConditions()
    bcs.add_outlets({"a": bf.Resistance(1.0)}, "file1")
    with pytest.raises(InputError, match="file2: cap a: already has a condition from file1"):
        bcs.add_outlets({"a": bf.Resistance(2.0)}, "file2")
    with pytest.raises(InputError, match=r"cap b: no boundary condition \(nor for c\)"):
        bcs.check_caps("in", ["a", "b", "c"])
    with pytest.raises(InputError, match="file1: cap a: no such outlet"):
        bcs.check_caps("in", ["x"])
    assert bcs.check_caps("in", ["a", "b"], allow_missing=True) == ["b"]


def test_default_outlets_follow_murrays_law():
    areas = {"small": np.pi * 1.0**2, "big": np.pi * 2.0**2}  # radii 1 and 2: flow shares 1/9, 8/9
    q = 50.0
    d = bf.OutletDefaults(mean_pressure_mmHg=90.0, rp_fraction=0.1, time_constant_s=1.5)
    out, text = bf.default_outlets(areas, q, d)
    p = 90.0 * bf.MMHG
    assert out["small"].Rp + out["small"].Rd == pytest.approx(p / (q / 9))
    assert out["big"].Rp + out["big"].Rd == pytest.approx(p / (q * 8 / 9))
    total = 1.0 / sum(1.0 / (o.Rp + o.Rd) for o in out.values())
    assert total == pytest.approx(p / q)  # mean pressure = mean flow x parallel resistance
    for o in out.values():
        assert o.Rp / (o.Rp + o.Rd) == pytest.approx(0.1)
        assert o.Rd * o.C == pytest.approx(1.5)
    assert "big 88.9 %" in text and "small 11.1 %" in text
    only, _ = bf.default_outlets(areas, q, bf.OutletDefaults(kind="RESISTANCE"), only=["big"])
    assert list(only) == ["big"] and only["big"].R == pytest.approx(p / (q * 8 / 9))


def test_complete_conditions_fills_inflow_and_outlets():
    areas = {"a": 1.0, "b": 1.0}
    bcs = bf.BoundaryConditions()
    bcs.add_outlets({"a": bf.Resistance(1000.0)}, "user")
    with pytest.raises(InputError, match="cap b: no boundary condition"):
        bf.complete_conditions(bcs, "in", areas, None)
    with pytest.raises(InputError, match="cap in \\(inlet\\): no inflow"):
        bf.complete_conditions(bcs, "in", {"a": 1.0}, None)
    bf.complete_conditions(bcs, "in", areas, bf.OutletDefaults(cardiac_output_l_min=6.0))
    assert bcs.inflow.mean_ml_s == pytest.approx(100.0, rel=1e-12)
    assert bcs.outlets["a"] == bf.Resistance(1000.0) and isinstance(bcs.outlets["b"], bf.RCR)
    assert bcs.sources["b"] == "default"
    assert any("inflow: none given" in n for n in bcs.notes)
    assert any("default outlets for b:" in n for n in bcs.notes)
