"""Reading an input text file as UTF-8, with one clear error when it cannot be read.

Every text input (networks, boundary-condition files, decks, face names) is read here, so
each says the same thing about a file that is missing, a folder, or not UTF-8. Standard
library and relative imports only: an FMU carries this module (through the network reader).
"""
from __future__ import annotations

import os
from pathlib import Path

from .errors import InputError


def read_text(path: str | os.PathLike[str], what: str, expected: str) -> str:
    """The text of ``path``, decoded as UTF-8 (a byte-order mark is dropped).

    ``what`` names the file's role ("the network file"), ``expected`` what to give instead
    ("an svZeroDSolver JSON file"). A missing or unreadable file, a folder, or bytes that are
    not UTF-8 (a binary file, UTF-16, Latin-1) are an ``InputError`` saying which.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise InputError(f"{path}: cannot read {what} ({err.strerror or err}); give {expected}") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data[:err.start].count(b"\n") + 1
        raise InputError(f"{path}: {what} is not UTF-8 text (byte 0x{data[err.start]:02x} on line {line}); "
                         f"save it as UTF-8 or give {expected}") from None
