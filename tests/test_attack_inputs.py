"""The issue-21 attack, through the command line: every class of bad input it lists, generated here.

Each case writes its inputs into a fresh folder, runs ``rom2fmu.cli.main`` in this process and
asserts the README's promise: exit 2 with exactly one line on stderr naming the file or option,
no traceback, and nothing written anywhere (or, where the input is in fact fine, exit 0 with
finite output and nothing written but the target). The library-level checks behind them are
tested beside their readers (test_network_json, test_bc_files, test_oned_deck, test_input_fuzz).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rom2fmu.geometry.centerline_data import LabelledCenterline
from rom2fmu.geometry.centerline_io import write_labelled_centerline
from rom2fmu.cli import main
from testkit.cli_run import files, refused, run, write
from testkit.trees import binary_tree

ROOT = Path(__file__).resolve().parents[1]


def small_network(**simulation) -> dict:
    """A three-vessel RCR tree, one short cycle: quick to simulate."""
    config = binary_tree(2, outlets="RCR", pts_per_cycle=21, cycles=1)
    config["simulation_parameters"].update(simulation)
    return config


def tube_centerline(path: Path) -> Path:
    """A labelled centerline of a straight tube, 4 cm, radius 0.5 cm, caps ``inlet`` and ``outlet``."""
    n = 41
    z = np.linspace(0.0, 4.0, n)
    cl = LabelledCenterline(
        points_cm=np.column_stack([np.zeros(n), np.zeros(n), z]), edges=np.column_stack([np.arange(n - 1), np.arange(1, n)]),
        branch_id=np.zeros(n, int), bifurcation_id=-np.ones(n, int), path_cm=z, global_node_id=np.arange(n),
        centerline_id=np.ones((n, 1), int), area_cm2=np.full(n, np.pi * 0.25), misr_cm=np.full(n, 0.5),
        area_from_misr=np.zeros(n, bool), caps={"inlet": 0, "outlet": n - 1}, inlet="inlet")
    write_labelled_centerline(cl, path)
    return path


def deck(joint: str = "JOINTINLET IN1 1 0\nJOINTOUTLET OUT1 1 1", steps: int = 200, segments: str | None = None) -> str:
    """A two-segment 1D deck (svOneDSolver cards): a tube in two pieces and a resistance outlet."""
    segments = segments or ("SEGMENT s0 0 2.0 10 0 1 0.785 0.785 0.0 MAT1 NONE 0.0 0 0 NOBOUND NONE\n"
                            "SEGMENT s1 1 2.0 10 1 2 0.785 0.785 0.0 MAT1 NONE 0.0 0 0 RESISTANCE RTAB\n")
    return ("MODEL tube_\n"
            "NODE 0 0.0 0.0 0.0\nNODE 1 0.0 0.0 2.0\nNODE 2 0.0 0.0 4.0\n"
            f"JOINT J1 1 IN1 OUT1\n{joint}\n{segments}"
            "DATATABLE INFLOW LIST\n0.0 5.0\n1.0 5.0\nENDDATATABLE\n"
            "DATATABLE RTAB LIST\n0.0 1000.0\nENDDATATABLE\n"
            "MATERIAL MAT1 OLUFSEN 1.06 0.04 0.0 2.0 1.0e7 -20.0 1.0e7\n"
            f"SOLVEROPTIONS 0.001 10 {steps} 2 INFLOW FLOW 1.0e-6 1 1\nOUTPUT TEXT\n")


NOT_UTF8 = {"latin-1": "# d\u00e9bit\n".encode("latin-1"), "utf-16": "0 1\n".encode("utf-16"),
            "binary": bytes(range(256))}


@pytest.mark.parametrize("encoding", NOT_UTF8)
def test_text_inputs_that_are_not_utf8(tmp_path, capsys, encoding):
    """Every text input: the network JSON, .flow, rcrt.dat, cort.dat, resistance.dat, --bc, --faces, a deck."""
    bad = NOT_UTF8[encoding]
    tube = tube_centerline(tmp_path / "tube.vtp").name
    refused(["simulate", write(tmp_path, "net.json", bad), "-o", "r.csv"], tmp_path, capsys, "net.json", "UTF-8")
    refused(["simulate", write(tmp_path, "m.in", bad), "-o", "out"], tmp_path, capsys, "m.in", "UTF-8")
    for flag, name in [("--inflow", "inflow.flow"), ("--rcrt", "rcrt.dat"), ("--coronary", "cort.dat"),
                       ("--resistance", "resistance.dat"), ("--bc", "bc.yaml"), ("--bc", "bc.json")]:
        refused([tube, "-o", "net.json", flag, write(tmp_path, name, bad), "--default-outlets"], tmp_path, capsys,
                name, "UTF-8")


def test_output_paths_that_cannot_be_written(tmp_path, capsys):
    """-o naming a folder, -o '', a folder that is a file, an unwritable folder: one line, nothing written."""
    net = write(tmp_path, "net.json", json.dumps(small_network()))
    (tmp_path / "folder").mkdir()
    write(tmp_path, "plain", "x")
    refused(["simulate", net, "-o", "folder"], tmp_path, capsys, "folder")
    refused(["simulate", net, "-o", ""], tmp_path, capsys, "-o")
    refused(["simulate", net, "-o", "plain/r.csv"], tmp_path, capsys, "plain")
    refused(["build", net, "-o", "folder"], tmp_path, capsys, "folder")
    refused(["build", net, "-o", ""], tmp_path, capsys, "-o")
    refused(["simulate", write(tmp_path, "m.in", deck()), "-o", "plain"], tmp_path, capsys, "plain")


def child(argv: list[str], folder: Path, preexec=None) -> subprocess.CompletedProcess:
    """``python -m rom2fmu.cli ARGV`` in ``folder``, ``preexec`` run in the child first (a limit)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "rom2fmu.cli", *argv], cwd=folder, capture_output=True, text=True,
                          env=env, preexec_fn=preexec, timeout=120)


def test_a_read_only_folder(tmp_path, capsys, monkeypatch):
    """A folder the user may not write: for root, who writes anywhere, creating a file there
    fails as it would for a user (EACCES from the temporary's creation)."""
    net = write(tmp_path, "net.json", json.dumps(small_network()))
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    if os.geteuid() == 0:
        import errno
        import tempfile

        real = tempfile.mkstemp

        def mkstemp(*args, dir=None, **kwargs):
            if dir is not None and Path(dir).resolve() == locked.resolve():
                raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(dir))
            return real(*args, dir=dir, **kwargs)

        monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    refused(["simulate", net, "-o", "locked/r.csv"], tmp_path, capsys, "locked/r.csv")
    refused(["simulate", write(tmp_path, "m.in", deck()), "-o", "locked/out"], tmp_path, capsys, "locked/out")
    refused(["build", tube_centerline(tmp_path / "tube.vtp").name, "-o", "locked/net.json", "--default-outlets"],
            tmp_path, capsys, "locked/net.json")


def test_a_full_disk(tmp_path):
    """A full disk, as a file-size limit (RLIMIT_FSIZE) in a child process: writes past it fail
    with EFBIG as they fail with ENOSPC on a full disk. One line, no partial file."""
    import resource
    import signal

    net = write(tmp_path, "net.json", json.dumps(small_network()))

    def limited() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))

    for argv, target in [(["simulate", net, "-o", "r.csv"], "r.csv"),
                         (["simulate", write(tmp_path, "m.in", deck()), "-o", "out"], "out")]:
        done = child(argv, tmp_path, limited)
        assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert target in done.stderr and "Traceback" not in done.stderr
        assert not [p for p in tmp_path.iterdir() if p.name.startswith((f".{target}", target))]


def _vessel_value(config: dict, key: str, value) -> dict:
    config["vessels"][0]["zero_d_element_values"][key] = value
    return config


def _sim(**values) -> dict:
    return small_network(**values)


NETWORK_CASES = {
    "huge exponent": (lambda: _vessel_value(small_network(), "R_poiseuille", "HUGE"), "R_poiseuille"),
    "boolean number": (lambda: _vessel_value(small_network(), "C", True), "C"),
    "nested list": (lambda: _vessel_value(small_network(), "L", [[1.0]]), "L"),
    "negative R": (lambda: _vessel_value(small_network(), "R_poiseuille", -1.0), "R_poiseuille"),
    "negative C": (lambda: _vessel_value(small_network(), "C", -1e-6), "C"),
    "negative L": (lambda: _vessel_value(small_network(), "L", -1.0), "L"),
    "name a list": (lambda: {**small_network(), "vessels": [{**small_network()["vessels"][0], "vessel_name": ["a"]},
                                                            *small_network()["vessels"][1:]]}, "vessel_name"),
    "name a number": (lambda: {**small_network(), "vessels": [{**small_network()["vessels"][0], "vessel_name": 7},
                                                              *small_network()["vessels"][1:]]}, "vessel_name"),
    "name with a comma": (lambda: {**small_network(), "vessels": [{**small_network()["vessels"][0], "vessel_name": "a,b"},
                                                                  *small_network()["vessels"][1:]]}, "a,b"),
    "name with a newline": (lambda: {**small_network(), "vessels": [
        {**small_network()["vessels"][0], "vessel_name": "a\nb"}, *small_network()["vessels"][1:]]}, "vessel_name"),
    "rho_infty -1": (lambda: _sim(rho_infty=-1), "rho_infty"),
    "cycle error 0": (lambda: _sim(steady_initial=False, sim_cycle_to_cycle_percent_error=0,
                                   use_cycle_to_cycle_error=True), "sim_cycle_to_cycle_percent_error"),
    "cycle error 200": (lambda: _sim(sim_cycle_to_cycle_percent_error=200, use_cycle_to_cycle_error=True),
                        "sim_cycle_to_cycle_percent_error"),
    "one coupled time point": (lambda: _sim(coupled_simulation=True, number_of_time_pts=1), "number_of_time_pts"),
    "1e7 points per cycle": (lambda: _sim(number_of_time_pts_per_cardiac_cycle=10**7, number_of_cardiac_cycles=10), "force"),
    "1e9 cycles": (lambda: _sim(number_of_cardiac_cycles=10**9), "force"),
    "misspelt top-level key": (lambda: {**small_network(), "simulation_paramters": {}}, "simulation_paramters"),
}


@pytest.mark.parametrize("case", NETWORK_CASES)
def test_bad_networks_through_simulate(tmp_path, capsys, case):
    make, item = NETWORK_CASES[case]
    text = json.dumps(make()).replace('"HUGE"', "1e999")
    net = write(tmp_path, "net.json", text)
    line = refused(["simulate", net, "-o", "r.csv"], tmp_path, capsys, "net.json")
    assert item.replace("force", "--force") in line, line


OPTION_CASES = [
    (["--density", "nan"], "--density"), (["--density", "-1"], "--density"), (["--viscosity", "inf"], "--viscosity"),
    (["--k1", "nan"], "--k1"), (["--k2", "inf"], "--k2"), (["--ehr", "nan", "--material", "linear"], "--ehr"),
    (["--target-pressure", "nan"], "--target-pressure"), (["--cardiac-output", "inf"], "--cardiac-output"),
    (["--cardiac-output", "-5"], "--cardiac-output"), (["--cycles", "0"], "--cycles"),
    (["--cycles", "-3"], "--cycles"), (["--steps-per-cycle", "0"], "--steps-per-cycle"),
    (["--steps-per-cycle", "1"], "--steps-per-cycle"), (["--segments", "0"], "--segments"),
    (["--segments", "100000"], "--segments"), (["--timeout", "nan"], "--timeout"), (["--timeout", "-1"], "--timeout"),
    (["--timeout", "0"], "--timeout"),
]


@pytest.mark.parametrize(("flags", "flag"), OPTION_CASES, ids=[" ".join(f) for f, _ in OPTION_CASES])
def test_bad_options_through_build(tmp_path, capsys, flags, flag):
    tube = tube_centerline(tmp_path / "tube.vtp").name
    refused([tube, "-o", "net.json", "--default-outlets", *flags], tmp_path, capsys, flag)


@pytest.mark.parametrize("flags", [["--elements-per-cm", "nan"], ["--elements-per-cm", "0"],
                                   ["--elements-per-cm", "-1"]], ids=" ".join)
def test_bad_options_through_the_1d_build(tmp_path, capsys, flags):
    tube = tube_centerline(tmp_path / "tube.vtp").name
    refused([tube, "-o", "model.in", "--default-outlets", *flags], tmp_path, capsys, "--elements-per-cm")


def test_work_bounds_of_1d_runs(tmp_path, capsys):
    """A deck, or a built model, whose run is estimated past an hour: refused before any work
    with the estimate and --force named."""
    line = refused(["simulate", write(tmp_path, "m.in", deck(steps=10**9)), "-o", "out"], tmp_path, capsys,
                   "m.in", "SOLVEROPTIONS", "20 elements", "--force")
    assert "1e+09 time steps" in line and "5.6 h" in line
    tube = tube_centerline(tmp_path / "tube.vtp").name
    refused([tube, "--fidelity", "1d", "-o", "out", "--default-outlets", "--cycles", "100000000"], tmp_path, capsys,
            "SOLVEROPTIONS", "--force")
    refused([tube, "--fidelity", "0d", "-o", "out", "--default-outlets", "--cycles", "1000000000"], tmp_path, capsys,
            "simulation_parameters", "--force")


DECK_CASES = {
    "segment listed twice": ("JOINTINLET IN1 2 0 0\nJOINTOUTLET OUT1 1 1", "JOINT"),
    "joint lists its own inlet": ("JOINTINLET IN1 1 0\nJOINTOUTLET OUT1 2 0 1", "JOINT"),
    "outlet lists the inlet": ("JOINTINLET IN1 1 1\nJOINTOUTLET OUT1 1 0", "JOINT"),
}


@pytest.mark.parametrize("case", DECK_CASES)
def test_bad_joints(tmp_path, capsys, case):
    joint, item = DECK_CASES[case]
    refused(["simulate", write(tmp_path, "m.in", deck(joint=joint)), "-o", "out"], tmp_path, capsys, "m.in", item)


def test_a_good_deck_runs_to_finite_results(tmp_path, capsys):
    status, err = run(["simulate", write(tmp_path, "m.in", deck()), "-o", "out"], tmp_path, capsys)
    assert status == 0, err
    table = np.loadtxt(tmp_path / "out" / "tube_s1_pressure.dat")
    assert table.size and np.all(np.isfinite(table))
    assert files(tmp_path) - {Path("m.in")} == {Path("out"), *(Path("out") / p.name for p in (tmp_path / "out").iterdir())}


def _cort_dat(p0: float) -> str:
    """A cort.dat (ROM variant) for the tube's outlet, from Kim et al.'s lumped values."""
    ra, ra2, ca, cc, rv = 1.02e5, 1.66e5, 8.29e-7, 6.71e-6, 5.10e4
    q = (ra + ra2 + rv, ra * ca * (ra2 + rv) + cc * (ra + ra2) * rv, ca * cc * ra * ra2 * rv)
    p = (p0, ra2 * ca + rv * (ca + cc), ca * cc * ra2 * rv)
    b = (0.0, cc * rv, 0.0)
    return "\n".join(["1001", "1001", "outlet", *map(repr, q + p + b), "0", "0", "0 0", "1 0"]) + "\n"


BC_CASES = {
    "rcrt.dat block without t Pd lines": ("--rcrt", "rcrt.dat", "2\n2\noutlet\n90\n1e-3\n1200\n", "rcrt.dat"),
    "rcrt.dat block with zero points": ("--rcrt", "rcrt.dat", "2\n0\noutlet\n90\n1e-3\n1200\n", "line 2"),
    "cort.dat with p0 = 0": ("--coronary", "cort.dat", _cort_dat(0.0), "p0"),
    "negative resistance": ("--bc", "bc.yaml", "outlets:\n  outlet: {type: RESISTANCE, R: -1}\n", "R"),
    "misspelt bc key": ("--bc", "bc.yaml", "outlets:\n  outlet: {type: RESISTANCE, R: 1, Pdd: 0}\n", "Pdd"),
    "cap name with a comma": ("--bc", "bc.json", json.dumps({"outlets": {"a,b": {"type": "RESISTANCE", "R": 1}}}),
                              "a,b"),
    "NaN in the inflow": ("--inflow", "inflow.flow", "0 1\n0.5 nan\n1 1\n", "line 2"),
    "huge number in the inflow": ("--inflow", "inflow.flow", "0 1\n0.5 1e999\n1 1\n", "line 2"),
}


@pytest.mark.parametrize("case", BC_CASES)
def test_bad_boundary_condition_files(tmp_path, capsys, case):
    flag, name, text, item = BC_CASES[case]
    tube = tube_centerline(tmp_path / "tube.vtp").name
    refused([tube, "-o", "net.json", "--default-outlets", flag, write(tmp_path, name, text)], tmp_path, capsys,
            name, item)


def test_a_good_cort_dat_builds_a_network_that_simulates(tmp_path, capsys):
    """The same cort.dat with p0 = 1 is fine: exit 0, finite results, nothing but the targets."""
    tube = tube_centerline(tmp_path / "tube.vtp").name
    status, err = run([tube, "-o", "net.json", "--default-outlets", "--coronary", write(tmp_path, "cort.dat", _cort_dat(1.0)),
                       "--cycles", "2", "--steps-per-cycle", "50"], tmp_path, capsys)
    assert status == 0, err
    status, err = run(["simulate", "net.json", "-o", "r.csv"], tmp_path, capsys)
    assert status == 0, err
    pressure = np.genfromtxt(tmp_path / "r.csv", delimiter=",", names=True)["pressure_in"]
    assert pressure.size and np.all(np.isfinite(pressure))
    assert files(tmp_path) == {Path(p) for p in ("tube.vtp", "cort.dat", "net.json", "r.csv")}


@pytest.mark.parametrize("argv", [["simulate"], ["simulate", "net.json"], ["build", "x.vtp", "--segments", "many"],
                                  ["build", "x.vtp", "--units", "furlong"], ["no-such-command", "--x"]], ids=" ".join)
def test_usage_errors_are_one_line_with_the_help_hint(tmp_path, capsys, argv):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert stop.value.code == 2 and len(err) == 1 and "--help" in err[0], err
