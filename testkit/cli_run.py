"""Running the command line in this process, for tests of what it answers to bad input.

``refused`` asserts the README's promise for one bad input: exit status 2, one line on stderr
naming what it must name, no traceback, and no file written or removed in the folder.
"""
from __future__ import annotations

import os
from pathlib import Path

from rom2fmu.cli import main


def run(argv: list[str], folder: Path, capsys) -> tuple[int, list[str]]:
    """``rom2fmu ARGV`` with ``folder`` as the working folder: its exit status and stderr lines
    (``capsys``: pytest's fixture); asserts that no traceback was printed."""
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        status = main(argv)
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    return status, err.strip().splitlines()


def files(folder: Path) -> set[Path]:
    """Every file and folder under ``folder``, relative to it."""
    return {p.relative_to(folder) for p in folder.rglob("*")}


def refused(argv: list[str], folder: Path, capsys, *names: str) -> str:
    """Assert that ``rom2fmu ARGV`` exits 2 with one stderr line holding each of ``names`` and
    leaves ``folder`` as it was; return the line."""
    before = files(folder)
    status, err = run(argv, folder, capsys)
    assert status == 2 and len(err) == 1, (argv, status, err)
    for name in names:
        assert name in err[0], (name, err[0])
    assert files(folder) == before, files(folder) ^ before
    return err[0]


def write(folder: Path, name: str, content: str | bytes) -> str:
    """Write ``content`` to ``folder / name``; return ``name``."""
    (folder / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    return name
