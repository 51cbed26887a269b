"""Reading a JSON input file with one clear error for an unreadable or malformed file."""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from ..errors import InputError


def read_json(path: str | os.PathLike[str], what: str, expected: str) -> Any:
    """The parsed content of ``path``; ``what`` names the file's role ("the network"),
    ``expected`` what to give instead ("an svZeroDSolver JSON file")."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise InputError(f"{path}: cannot read {what} ({err.strerror}); give {expected}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError(
            f"{path}: invalid JSON at line {err.lineno}, column {err.colno}: {err.msg}; fix the syntax there"
        ) from None
