"""Write output files so that a failure never leaves a partial file behind.

A result is written to a hidden temporary beside its target, ``.<name>.<pid>.<random>.part``,
and renamed onto the target when complete. The temporary is removed when the writing code
raises (Ctrl-C included) and when the process is ended by any signal that would otherwise
kill it silently and can be caught (SIGTERM, SIGHUP, SIGQUIT, ...). A process killed by
SIGKILL, or a machine that stops, cannot clean up: the next write to the same target
removes every temporary whose process no longer runs.
"""
from __future__ import annotations

import contextlib
import errno
import logging
import os
import shutil
import signal
import tempfile
import threading
from pathlib import Path
from typing import Iterator

from .errors import InputError

_LOG = logging.getLogger("rom2fmu")
#: temporaries of this process that are not yet renamed (removed by the signal handler)
_LIVE: set[Path] = set()
#: signals that end a process by default and can be caught; where a program has its own
#: handler (or ignores the signal) it is left alone, since the process may not end
_FATAL_SIGNALS = tuple(getattr(signal, name) for name in (
    "SIGTERM", "SIGHUP", "SIGQUIT", "SIGUSR1", "SIGUSR2", "SIGALRM", "SIGXCPU", "SIGXFSZ", "SIGVTALRM", "SIGPROF")
    if hasattr(signal, name))
_installed = False


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success.

    The temporary file (or directory, if the caller makes one) lives in the same folder,
    so the final ``os.replace`` is atomic; a directory replaces an earlier one as a whole
    (the old one is moved aside, then removed). On any exception, and on a fatal signal,
    it is removed and ``target`` is left untouched. Stale temporaries of ``target`` left by
    killed runs are removed first. A target that cannot be written (an empty path, a folder
    where a file goes, no permission, a full disk) is one ``InputError`` naming it.
    """
    target = output_path(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_parts(target)
        _install_signal_handlers()
        tmp_path = _new_part(target)
    except OSError as err:
        raise _unwritable(target, err) from None
    _LIVE.add(tmp_path)
    try:
        yield tmp_path
        if target.is_dir() and tmp_path.is_dir():
            _swap_directories(tmp_path, target)
        elif target.is_dir():
            raise InputError(f"{target}: is a folder; name a file (inside it, or elsewhere)", option="output")
        else:
            os.replace(tmp_path, target)
    except OSError as err:
        _remove(tmp_path)
        raise _unwritable(target, err) from None
    except BaseException:
        _remove(tmp_path)
        raise
    finally:
        _LIVE.discard(tmp_path)


def output_path(target: str | os.PathLike[str]) -> Path:
    """``target`` as a ``Path``; an empty one (``-o ''``, which ``Path`` would read as the
    current folder) is an ``InputError``."""
    if not os.fspath(target):
        raise InputError("output=: the path is empty; name the file or folder to write", option="output")
    return Path(target)


def _unwritable(target: Path, err: OSError) -> InputError:
    """The one line for an ``OSError`` while writing ``target``, with the fix its cause needs."""
    file_on_path = next((p for p in target.parents if p.exists() and not p.is_dir()), None)
    if file_on_path is not None:
        return InputError(f"{target}: cannot write ({file_on_path} is a file, not a folder); choose another path",
                          option="output")
    fix = {errno.ENOSPC: "free some space or write elsewhere", errno.EFBIG: "free some space or write elsewhere "
           "(a file-size limit was reached)", errno.EDQUOT: "free some of your quota or write elsewhere",
           errno.EACCES: "choose a folder you may write to", errno.EPERM: "choose a folder you may write to",
           errno.EROFS: "choose a folder on a writable disk", errno.ENOTDIR: "a part of the path is a file: "
           "choose another path"}.get(err.errno, "choose a writable folder with free space")
    return InputError(f"{target}: cannot write ({err.strerror or err}); {fix}", option="output")


def _swap_directories(new: Path, target: Path) -> None:
    """Put the directory ``new`` in the place of the directory ``target``, then remove the
    old one; if the second rename fails, the old one goes back."""
    old = _new_part(target)
    _LIVE.add(old)
    os.replace(target, old)
    try:
        os.replace(new, target)
    except BaseException:
        os.replace(old, target)
        _LIVE.discard(old)
        raise
    _remove(old)


def write_text_atomic(target: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``target`` atomically, as UTF-8."""
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")


def remove_stale_parts(target: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporaries of ``target`` whose writing process no longer runs; return them."""
    target = Path(target)
    prefix = f".{target.name}."
    try:
        names = os.listdir(target.parent)
    except OSError:
        return []
    removed = []
    for name in names:
        if not (name.startswith(prefix) and name.endswith(".part")):
            continue
        fields = name[len(prefix):-len(".part")].split(".")
        if len(fields) == 2 and fields[0].isdigit():    # .<name>.<pid>.<random>.part
            if _running(int(fields[0])):
                continue
        elif len(fields) != 1:                          # another target's (its name has more dots)
            continue                                    # one field: an earlier rom2fmu's .<name>.<random>.part
        path = target.parent / name
        _remove(path)
        removed.append(path)
        _LOG.info("removed %s, left by a run that was killed while writing %s", path, target)
    return removed


def _new_part(target: Path) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.", suffix=".part", dir=target.parent)
    os.close(fd)
    os.unlink(tmp)  # callers create it themselves (a file, or a directory)
    return Path(tmp)


def _running(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:     # another user's process
        return True
    return True


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
    _LIVE.discard(path)


def _install_signal_handlers() -> None:
    """Once per process, from the main thread: clean up on the fatal signals still at their
    default action, then die of the signal as before (same exit status)."""
    global _installed
    if _installed or threading.current_thread() is not threading.main_thread():
        return
    _installed = True
    for sig in _FATAL_SIGNALS:
        if signal.getsignal(sig) == signal.SIG_DFL:
            signal.signal(sig, _on_fatal_signal)


def _on_fatal_signal(signum: int, frame) -> None:
    for path in list(_LIVE):
        _remove(path)
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)
