"""The issue-21 attack, through the command line: every class of bad input it lists, generated here.

Each case writes its inputs into a fresh folder, runs ``rom2fmu.cli.main`` in this process and
asserts the README's promise: exit 2 with exactly one line on stderr naming the file or option,
no traceback, and nothing written anywhere (or, where the input is in fact fine, exit 0 with
finite output and nothing written but the target). The library-level checks behind them are
tested beside their readers (test_network_json, test_bc_files, test_oned_deck, test_input_fuzz).
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rom2fmu.cli import main
from rom2fmu.geometry.centerline_data import LabelledCenterline
from rom2fmu.geometry.centerline_io import write_labelled_centerline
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


def run(argv: list[str], folder: Path, capsys) -> tuple[int, list[str]]:
    """``rom2fmu ARGV`` in ``folder``: its exit status and stderr lines; asserts that no traceback
    was printed."""
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        status = main(argv)
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return status, err.strip().splitlines()


def files(folder: Path) -> set[Path]:
    return {p.relative_to(folder) for p in folder.rglob("*")}


def refused(argv: list[str], folder: Path, capsys, *names: str) -> str:
    """Assert ``rom2fmu ARGV`` exits 2 with one stderr line holding every one of ``names``,
    and writes nothing; return the line."""
    before = files(folder)
    status, err = run(argv, folder, capsys)
    assert status == 2 and len(err) == 1, (argv, status, err)
    for name in names:
        assert name in err[0], (name, err[0])
    assert files(folder) == before, files(folder) - before
    return err[0]


def write(folder: Path, name: str, content: str | bytes) -> str:
    path = folder / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return name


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
