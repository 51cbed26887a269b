"""Boundary conditions: SimVascular files, rom2fmu's JSON/YAML format, sign detection, defaults."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from rom2fmu.errors import InputError
from rom2fmu.network.build.conditions import RCR, BoundaryConditions, Resistance, gather_conditions
from rom2fmu.network.build.simvascular import read_coronary, read_inflow, read_rcrt, read_resistance
from rom2fmu.network.build.bc_file import read_bc_file
from rom2fmu.network.build.outlet_defaults import OutletDefaults, complete_conditions, default_outlets
from rom2fmu.physics import MMHG


def test_demo_files(shared_data):
    d = shared_data / "sv_demo_aorta_iliac"
    inflow = read_inflow(d / "inflow.flow")
    assert not inflow.flipped
    assert len(inflow.t_s) == 20 and inflow.period_s == pytest.approx(0.588)
    assert inflow.q_ml_s[4] == pytest.approx(25.9664)
    assert read_rcrt(d / "rcrt.dat") == {"cap_right_iliac": RCR(90.0, 8e-4, 1200.0, 0.0)}
    assert read_resistance(d / "resistance.dat") == {"cap_aorta_2": Resistance(10.0, 0.0)}


def test_negative_inflow_convention_is_detected_and_stated(shared_data):
    path = shared_data / "vmr_0075_1001" / "inflow_svsolver_sign.txt"
    raw = np.loadtxt(path)
    inflow = read_inflow(path)
    assert inflow.flipped
    np.testing.assert_array_equal(inflow.q_ml_s, -raw[:, 1])
    assert inflow.mean_ml_s > 0
    bcs = BoundaryConditions()
    bcs.set_inflow(inflow)
    assert "negative = into the model" in bcs.notes[0]
    kept = read_inflow(path, sign="positive")
    np.testing.assert_array_equal(kept.q_ml_s, raw[:, 1])


@pytest.mark.parametrize("text, line", [("0 1\n0.1 nan\n", 2), ("0 1\n0.1 2\n0.2 inf\n", 3), ("0 1\n0.1 x\n", 2)])
def test_nan_in_inflow_names_file_and_line(tmp_path, text, line):
    f = tmp_path / "inflow.flow"
    f.write_text(text)
    with pytest.raises(InputError, match=rf"inflow.flow: line {line}: "):
        read_inflow(f)


def test_nan_in_rcrt_and_resistance_names_the_line(tmp_path):
    f = tmp_path / "rcrt.dat"
    f.write_text("2\n2\nout\n90\nNaN\n1200\n0.0 0.0\n1.0 0.0\n")
    with pytest.raises(InputError, match=r"rcrt.dat: line 5: value NaN is not finite"):
        read_rcrt(f)
    g = tmp_path / "resistance.dat"
    g.write_text("a 10\nb nan\n")
    with pytest.raises(InputError, match=r"resistance.dat: line 2"):
        read_resistance(g)


def test_time_varying_pd_and_nameless_rcrt_are_rejected(tmp_path):
    f = tmp_path / "rcrt.dat"
    f.write_text("2\n2\nout\n90\n1e-3\n1200\n0.0 0.0\n1.0 10.0\n")
    with pytest.raises(InputError, match="face out: distal pressure varies"):
        read_rcrt(f)
    f.write_text("2\n2\n90\n1e-3\n1200\n0.0 0.0\n1.0 0.0\n")
    with pytest.raises(InputError, match="expected a face name"):
        read_rcrt(f)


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
    cor = read_coronary(f)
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
        read_coronary(f)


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
        bcs = read_bc_file(path)
        mm = MMHG
        assert bcs.inflow.flipped and bcs.inflow.q_ml_s.tolist() == [10.0, 90.0, 10.0]
        assert bcs.outlets["out_a"] == RCR(mm, 0.5 / mm, 10 * mm, 0.0)
        assert bcs.outlets["out_b"] == Resistance(20 * mm, 5 * mm)
        c = bcs.outlets["lca"]
        assert (c.Ra1, c.Ra2, c.Ca, c.Cc, c.Rv1, c.P_v) == pytest.approx((mm, 2 * mm, 0.01 / mm, 0.02 / mm, 3 * mm, 4 * mm))
        assert bcs.sources["out_a"] == str(path)


def test_rom2fmu_format_errors(tmp_path):
    f = tmp_path / "bc.json"
    cases = [
        ('{"outlets": {"a": {"type": "RCR", "Rp": 1, "C": 1}}}', "outlets: a: key 'Rd' missing"),
        ('{"outlets": {"a": {"type": "RCR", "Rp": 1, "C": 1, "Rd": 1, "R": 2}}}', "a \\(RCR\\): unknown key 'R' \\(did you mean 'Rp'\\?\\)"),
        ('{"outlets": {"a": {"type": "WINDKESSEL"}}}', "type 'WINDKESSEL' unknown"),
        ('{"outlet": {}}', "top level: unknown key 'outlet' \\(did you mean 'outlets'\\?\\)"),
        ('{"inflow": {"Q": [1, 2], "t": [0]}}', "different lengths"),
        ('{"outlets": {"a": {"type": "RESISTANCE", "R": "ten"}}}', "is not a number"),
        ('{"outlets": {', "invalid JSON at line 1, column 14"),
    ]
    for text, message in cases:
        f.write_text(text)
        with pytest.raises(InputError, match=message):
            read_bc_file(f)
    y = tmp_path / "bc.yaml"
    y.write_text("outlets:\n  a: [1, 2\n")
    with pytest.raises(InputError, match="bc.yaml: invalid YAML at line 3, column 1"):
        read_bc_file(y)
    with pytest.raises(InputError, match="nope.json: cannot read the boundary-condition file"):
        read_bc_file(tmp_path / "nope.json")
    f.write_text('{"inflow": 80.0}')
    inflow = read_bc_file(f).inflow
    assert inflow.mean_ml_s == 80.0


def test_caps_are_checked_by_name():
    bcs = BoundaryConditions()
    bcs.add_outlets({"a": Resistance(1.0)}, "file1")
    with pytest.raises(InputError, match="file2: cap a: already has a condition from file1"):
        bcs.add_outlets({"a": Resistance(2.0)}, "file2")
    with pytest.raises(InputError, match=r"cap b: no boundary condition \(nor for c\)"):
        bcs.check_caps("in", ["a", "b", "c"])
    with pytest.raises(InputError, match="file1: cap a: no such outlet"):
        bcs.check_caps("in", ["x"])
    assert bcs.check_caps("in", ["a", "b"], allow_missing=True) == ["b"]


def test_default_outlets_follow_murrays_law():
    areas = {"small": np.pi * 1.0**2, "big": np.pi * 2.0**2}  # radii 1 and 2: flow shares 1/9, 8/9
    q = 50.0
    d = OutletDefaults(mean_pressure_mmHg=90.0, rp_fraction=0.1, time_constant_s=1.5)
    out, text = default_outlets(areas, q, d)
    p = 90.0 * MMHG
    assert out["small"].Rp + out["small"].Rd == pytest.approx(p / (q / 9))
    assert out["big"].Rp + out["big"].Rd == pytest.approx(p / (q * 8 / 9))
    total = 1.0 / sum(1.0 / (o.Rp + o.Rd) for o in out.values())
    assert total == pytest.approx(p / q)  # mean pressure = mean flow x parallel resistance
    for o in out.values():
        assert o.Rp / (o.Rp + o.Rd) == pytest.approx(0.1)
        assert o.Rd * o.C == pytest.approx(1.5)
    assert "big 88.9 %" in text and "small 11.1 %" in text
    only, _ = default_outlets(areas, q, OutletDefaults(kind="RESISTANCE"), only=["big"])
    assert list(only) == ["big"] and only["big"].R == pytest.approx(p / (q * 8 / 9))


def test_complete_conditions_fills_inflow_and_outlets():
    areas = {"a": 1.0, "b": 1.0}
    bcs = BoundaryConditions()
    bcs.add_outlets({"a": Resistance(1000.0)}, "user")
    with pytest.raises(InputError, match="cap b: no boundary condition"):
        complete_conditions(bcs, "in", areas, None)
    with pytest.raises(InputError, match="cap in \\(inlet\\): no inflow"):
        complete_conditions(bcs, "in", {"a": 1.0}, None)
    complete_conditions(bcs, "in", areas, OutletDefaults(cardiac_output_l_min=6.0))
    assert bcs.inflow.mean_ml_s == pytest.approx(100.0, rel=1e-12)
    assert bcs.outlets["a"] == Resistance(1000.0) and isinstance(bcs.outlets["b"], RCR)
    assert bcs.sources["b"] == "default"
    assert any("inflow: none given" in n for n in bcs.notes)
    assert any("default outlets for b:" in n for n in bcs.notes)


def test_mm_model_files_are_converted_to_cgs(shared_data, tmp_path):
    """SimVascular's files of a mm model: flow in mm^3/s, pressure in g/(mm s^2), R in g/(mm^4 s)."""
    path = shared_data / "sv_simple_bifurcation" / "inflow.flow"
    raw = np.loadtxt(path)
    inflow = read_inflow(path, length_unit="mm")
    assert inflow.flipped  # svSolver's sign
    np.testing.assert_allclose(inflow.q_ml_s, -raw[:, 1] / 1000.0, rtol=1e-15)
    same = read_inflow(path, flow_unit="mm3/s")
    np.testing.assert_array_equal(same.q_ml_s, inflow.q_ml_s)
    cgs = read_inflow(path)  # taken as mL/s: 1000 times more
    np.testing.assert_allclose(cgs.q_ml_s, 1000.0 * inflow.q_ml_s, rtol=1e-15)
    f = tmp_path / "q.flow"
    f.write_text("0 6\n1 6\n")
    assert read_inflow(f, flow_unit="L/min").mean_ml_s == pytest.approx(100.0, rel=1e-15)
    assert read_inflow(f, flow_unit="m3/s").mean_ml_s == pytest.approx(6e6, rel=1e-15)
    assert read_inflow(f, length_unit="um").mean_ml_s == pytest.approx(6e-12, rel=1e-15)
    # 1 mmHg = 133.322387415 Pa = 133.322387415 g/(mm s^2); 1 mmHg s/mL = 0.133322387415 g/(mm^4 s);
    # 1 mL/mmHg = 1000 mm^3 / (133.322387415 g/(mm s^2)) = 7.50061683 mm^4 s^2/g
    mm_hg, r_mm, c_mm = 133.322387415, 0.133322387415, 1000.0 / 133.322387415
    g = tmp_path / "resistance.dat"
    g.write_text(f"out {2 * r_mm!r} {10 * mm_hg!r}\n")
    assert read_resistance(g, length_unit="mm")["out"] == pytest.approx(Resistance(2 * MMHG, 10 * MMHG))
    h = tmp_path / "rcrt.dat"
    h.write_text(f"2\n2\nout\n{r_mm!r}\n{c_mm!r}\n{20 * r_mm!r}\n0 {5 * mm_hg!r}\n1 {5 * mm_hg!r}\n")
    got = read_rcrt(h, length_unit="mm")["out"]
    assert (got.Rp, got.C, got.Rd, got.Pd) == pytest.approx((MMHG, 1.0 / MMHG, 20 * MMHG, 5 * MMHG), rel=1e-12)
    ra, ra2, ca, cc, rv = 2 * r_mm, 3 * r_mm, 0.01 * c_mm, 0.02 * c_mm, 4 * r_mm
    q, p, b = coronary_coefficients(ra, ra2, ca, cc, rv)
    k = tmp_path / "cort.dat"
    k.write_text("\n".join(["1001", "1001", "lca", *map(repr, q + p + b), "0", "0", "0 0", f"1 {mm_hg!r}"]) + "\n")
    c = read_coronary(k, length_unit="mm")["lca"]
    assert (c.Ra1, c.Ra2, c.Ca, c.Cc, c.Rv1) == pytest.approx((2 * MMHG, 3 * MMHG, 0.01 / MMHG, 0.02 / MMHG, 4 * MMHG),
                                                             rel=1e-9)
    assert c.Pim == pytest.approx((0.0, MMHG), rel=1e-12)
    bcs = gather_conditions(inflow=path, resistance=g, length_unit="mm")
    assert bcs.outlets["out"] == read_resistance(g, length_unit="mm")["out"]
    np.testing.assert_array_equal(bcs.inflow.q_ml_s, inflow.q_ml_s)
    with pytest.raises(InputError, match="length_unit='inch': unknown; use one of cm, mm, m, um") as err:
        read_inflow(path, length_unit="inch")
    assert err.value.option == "length_unit"
    with pytest.raises(InputError, match="flow_unit='cc/s': unknown"):
        read_inflow(path, flow_unit="cc/s")


DOC = Path(__file__).resolve().parents[1] / "docs" / "boundary-conditions.md"


def test_the_documented_examples_read_as_documented(tmp_path):
    """docs/boundary-conditions.md: the YAML example (numbers such as 1.0e5 included) and the JSON one."""
    text = DOC.read_text(encoding="utf-8")
    yaml_block = re.search(r"```yaml\n(.*?)```", text, re.S)[1]
    f = tmp_path / "bc.yaml"
    f.write_text(yaml_block)
    bcs = read_bc_file(f)
    mm = MMHG
    assert bcs.outlets["cap_right_iliac"] == RCR(90 * mm, 8.0e-4 / mm, 1200 * mm, 0.0)
    assert bcs.outlets["cap_aorta_2"] == Resistance(1100 * mm)
    lca = bcs.outlets["lca"]
    assert (lca.Ra1, lca.Ra2, lca.Ca, lca.Cc, lca.Rv1, lca.P_v) == pytest.approx(
        (1.0e5 * mm, 1.6e5 * mm, 8.3e-7 / mm, 6.7e-6 / mm, 5.1e4 * mm, 0.0), rel=1e-15)
    assert lca.t == (0.0, 0.4, 0.8) and lca.Pim == pytest.approx((0.0, 1.5e5 * mm, 0.0), rel=1e-15)
    assert bcs.inflow.t_s.tolist() == [0.0, 0.1, 0.3, 0.8] and bcs.inflow.q_ml_s.tolist() == [5.0, 80.0, 20.0, 5.0]
    j = tmp_path / "bc.json"
    j.write_text(re.search(r"JSON is the same structure \(`(.*?)`\)", text)[1])
    assert read_bc_file(j).outlets == {"cap_aorta_2": Resistance(1100.0)}
    # the sign note, as the document quotes it
    g = tmp_path / "inflow.txt"
    g.write_text("0 0\n0.5 -10\n1 0\n")
    notes = BoundaryConditions()
    notes.set_inflow(read_inflow(g))
    quoted = re.search(r"\n    (rom2fmu: inflow inflow.txt: .*?)\n\n", text, re.S)[1]
    assert " ".join(quoted.split()) == f"rom2fmu: {notes.notes[0]}".replace(str(g), "inflow.txt")


def test_yaml_reads_numbers_and_booleans_as_yaml_1_2(tmp_path):
    f = tmp_path / "bc.yaml"
    f.write_text("outlets:\n  no: {type: RESISTANCE, R: 1e3, Pd: -.5E1}\n  on: {type: rcr, Rp: 1., C: 2.0e-4, Rd: +1.2e3}\n")
    bcs = read_bc_file(f)
    assert bcs.outlets == {"no": Resistance(1000.0, -5.0), "on": RCR(1.0, 2e-4, 1200.0)}
    f.write_text("outlets:\n  a: {type: RESISTANCE, R: .inf}\n")
    with pytest.raises(InputError, match="R: value inf is not finite"):
        read_bc_file(f)
    f.write_text("outlets:\n  a: {type: RESISTANCE, R: true}\n")
    with pytest.raises(InputError, match="R: True is not a number"):
        read_bc_file(f)


def test_front_end_names_replace_keywords():
    err = InputError("cap b: no boundary condition; give one with bc=, rcrt= or coronary=, or use "
                     "default_outlets=; cycles=0: too few", option="bc")
    names = {"bc": "--bc", "rcrt": "--rcrt", "default_outlets": "--default-outlets", "cycles": "--cycles"}
    assert err.for_front_end(names) == ("cap b: no boundary condition; give one with --bc, --rcrt or coronary=, "
                                        "or use --default-outlets; --cycles 0: too few")
    assert err.option == "bc" and InputError("x").option is None


def test_bc_file_classes_of_issue_21(tmp_path):
    """rcrt.dat without 't Pd' lines, cort.dat with p0 = 0, text that is not UTF-8, unphysical values."""
    f = tmp_path / "rcrt.dat"
    f.write_text("2\n0\nout\n90\n1e-3\n1200\n")
    with pytest.raises(InputError, match=r"rcrt.dat: line 2: point count 0 is not a positive integer"):
        read_rcrt(f)
    q, p, b = coronary_coefficients(1.02e5, 1.66e5, 8.29e-7, 6.71e-6, 5.10e4)
    g = tmp_path / "cort.dat"
    g.write_text("\n".join(["1001", "1001", "X", *map(repr, q + (0.0,) + p[1:] + b), "0", "0", "0 0", "1 0"]) + "\n")
    with pytest.raises(InputError, match=r"cort.dat: face X: coronary coefficient p0 is 0"):
        read_coronary(g)
    h = tmp_path / "inflow.flow"
    h.write_bytes("# d\u00e9bit\n0 1\n1 1\n".encode("latin-1"))
    with pytest.raises(InputError, match=r"inflow.flow: inflow file is not UTF-8 text \(byte 0xe9 on line 1\)"):
        read_inflow(h)
    h.write_text("0 1\n1 1\n", encoding="utf-16")
    with pytest.raises(InputError, match="is not UTF-8 text"):
        read_inflow(h)
    h.write_text("\ufeff0 1\n1 1\n", encoding="utf-8")  # a byte-order mark is fine
    assert read_inflow(h).mean_ml_s == 1.0
    y = tmp_path / "bc.yaml"
    y.write_bytes("outlets:\n  caf\u00e9: {type: RESISTANCE, R: 1}\n".encode("latin-1"))
    with pytest.raises(InputError, match="bc.yaml: the boundary-condition file is not UTF-8 text"):
        read_bc_file(y)
    for text, message in [
        ("outlets:\n  a: {type: RESISTANCE, R: -1}\n", r"outlets: a: R = -1 is negative"),
        ("outlets:\n  a: {type: RCR, Rp: 1, C: 1e-4, Rd: 0}\n", r"outlets: a: Rd = 0 must be positive"),
        ("outlets:\n  a: {type: RESISTANCE, R: 1e400}\n", r"R: value inf is not finite"),
    ]:
        y.write_text(text)
        with pytest.raises(InputError, match=message):
            read_bc_file(y)
    r = tmp_path / "resistance.dat"
    r.write_text("out -10\n")
    with pytest.raises(InputError, match=r"resistance.dat: line 1: face out: R = -10 is negative"):
        read_resistance(r)


def test_cap_names_must_be_safe_as_csv_fields(tmp_path):
    f = tmp_path / "bc.json"
    f.write_text(json.dumps({"outlets": {"a,b": {"type": "RESISTANCE", "R": 1.0}}}))
    with pytest.raises(InputError, match=r"bc.json: cap 'a,b': the name holds ','"):
        read_bc_file(f)


def test_a_key_given_twice_is_an_error_not_the_last_one_silently(tmp_path):
    y = tmp_path / "bc.yaml"
    y.write_text("outlets:\n  a: {type: RESISTANCE, R: 1}\n  a: {type: RESISTANCE, R: 2}\n")
    with pytest.raises(InputError, match=r"bc.yaml: key 'a' appears twice in one mapping at line 3, column 3; keep one"):
        read_bc_file(y)
    j = tmp_path / "bc.json"
    j.write_text('{"outlets": {"a": {"type": "RESISTANCE", "R": 1, "R": 2}}}')
    with pytest.raises(InputError, match=r"bc.json: key 'R' appears twice in one JSON object"):
        read_bc_file(j)
