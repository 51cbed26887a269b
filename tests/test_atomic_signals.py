"""Atomic output under kills: no temporary left by a catchable signal, and the one SIGKILL
leaves is removed by the next write to the same target (but not while its writer runs)."""
from __future__ import annotations

import signal
import subprocess
import sys

import pytest

from rom2fmu.atomic import atomic_path, remove_stale_parts, write_text_atomic

# a writer that has written 5 MB into its temporary and waits to be killed
WRITER = r"""
import sys, time
from rom2fmu.atomic import atomic_path
with atomic_path(sys.argv[1]) as tmp:
    with open(tmp, "w") as f:
        f.write("x" * 5_000_000)
        f.flush()
        print("writing", flush=True)
        time.sleep(60)
"""


def _start_writer(target):
    child = subprocess.Popen([sys.executable, "-c", WRITER, str(target)], stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "writing"
    parts = [p for p in target.parent.iterdir() if p.name.endswith(".part")]
    assert len(parts) == 1 and parts[0].stat().st_size == 5_000_000
    return child, parts[0]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1, signal.SIGINT])
def test_a_catchable_signal_removes_the_temporary(tmp_path, sig):
    target = tmp_path / "res.csv"
    child, part = _start_writer(target)
    child.send_signal(sig)
    code = child.wait(timeout=30)
    # the process still ends as the signal says (SIGINT through KeyboardInterrupt, which
    # Python turns back into the signal)
    assert code == -sig
    assert list(tmp_path.iterdir()) == []


def test_the_next_run_removes_what_sigkill_left(tmp_path):
    target = tmp_path / "res.csv"
    child, part = _start_writer(target)
    child.kill()
    assert child.wait(timeout=30) == -signal.SIGKILL
    assert part.exists()                                  # nothing can clean up after SIGKILL
    write_text_atomic(target, "new\n")
    assert [p.name for p in tmp_path.iterdir()] == ["res.csv"] and target.read_text() == "new\n"


def test_a_temporary_of_a_running_writer_is_left_alone(tmp_path):
    target = tmp_path / "res.csv"
    child, part = _start_writer(target)
    try:
        assert remove_stale_parts(target) == []
        write_text_atomic(target, "mine\n")
        assert part.exists() and target.read_text() == "mine\n"
    finally:
        child.kill()
        child.wait(timeout=30)
    assert remove_stale_parts(target) == [part] and not part.exists()


def test_stale_parts_of_other_targets_are_not_touched(tmp_path):
    (tmp_path / ".res.csv.gz.1.abcdefgh.part").write_text("another target's (pid 1 runs)")
    (tmp_path / ".res.csv.gz.abcdefgh.part").write_text("another target's, older format")
    old = tmp_path / ".res.csv.k3j4h5g6.part"
    old.write_text("this target's, an earlier rom2fmu's format")
    assert remove_stale_parts(tmp_path / "res.csv") == [old]
    assert len(list(tmp_path.iterdir())) == 2


def test_a_directory_replaces_the_old_one_as_a_whole(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.dat").write_text("old")
    with atomic_path(out) as tmp:
        tmp.mkdir()
        (tmp / "new.dat").write_text("new")
    assert [p.name for p in out.iterdir()] == ["new.dat"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    with pytest.raises(RuntimeError), atomic_path(out) as tmp:
        tmp.mkdir()
        (tmp / "half.dat").write_text("half")
        raise RuntimeError("failed while writing")
    assert [p.name for p in out.iterdir()] == ["new.dat"] and [p.name for p in tmp_path.iterdir()] == ["out"]


def test_handlers_are_not_installed_over_a_programs_own(tmp_path):
    """A program's own SIGTERM handler is kept (the process may not end on it)."""
    code = ("import signal, sys; from rom2fmu.atomic import write_text_atomic;"
            "mine = lambda s, f: None; signal.signal(signal.SIGTERM, mine);"
            "write_text_atomic(sys.argv[1], 'x');"
            "print(signal.getsignal(signal.SIGTERM) is mine, signal.getsignal(signal.SIGHUP) is not signal.SIG_DFL)")
    run = subprocess.run([sys.executable, "-c", code, str(tmp_path / "t.txt")], capture_output=True, text=True)
    assert run.stdout.split() == ["True", "True"], run.stderr
