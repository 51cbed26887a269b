"""Reading an input text file (UTF-8) or JSON file, with one clear error when it cannot be read."""
from __future__ import annotations

import json
import os
from typing import Any

from ..errors import InputError
from ..textfile import read_text


def read_json(path: str | os.PathLike[str], what: str, expected: str) -> Any:
    """The parsed content of ``path``; ``what`` names the file's role ("the network"),
    ``expected`` what to give instead ("an svZeroDSolver JSON file"). A key given twice in one
    object is an error (JSON readers silently keep the last), unless it is a ``_`` comment."""
    text = read_text(path, what, expected)

    def unique(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out = dict(pairs)
        if len(out) < len(pairs):
            seen: set[str] = set()
            for key, _ in pairs:
                if key in seen and not key.startswith("_"):  # comments may repeat
                    raise InputError(f"{path}: key '{key}' appears twice in one JSON object (a JSON reader "
                                     "keeps only the last); keep one")
                seen.add(key)
        return out

    try:
        return json.loads(text, object_pairs_hook=unique)
    except json.JSONDecodeError as err:
        raise InputError(
            f"{path}: invalid JSON at line {err.lineno}, column {err.colno}: {err.msg}; fix the syntax there"
        ) from None
    except ValueError:  # an integer past Python's digit limit
        raise InputError(f"{path}: invalid JSON: an integer has too many digits; "
                         "give numbers of ordinary size") from None
    except RecursionError:
        raise InputError(f"{path}: JSON nested too deeply; give {expected}") from None
