"""Names that come from input files: the nearest valid spelling of an unknown key, and names
safe to become CSV fields and parts of file names. Standard library only (an FMU carries it)."""
from __future__ import annotations

from collections.abc import Iterable

#: characters a block or cap name must not hold: they would split a CSV field or row, or
#: make a file name leave its folder
UNSAFE_CHARACTERS = frozenset(',"\'\n\r\t/\\')


def nearest(key: str, valid: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the valid name closest to ``key``, or ``""`` if none is close."""
    import difflib  # noqa: PLC0415 - only for an error message (its import costs every run)

    match = difflib.get_close_matches(key, list(valid), n=1, cutoff=0.6)
    return f" (did you mean {match[0]!r}?)" if match else ""


def unsafe_name(name: str) -> str | None:
    """Why ``name`` cannot be a CSV field or a file-name part (``None`` if it can)."""
    if name in (".", ".."):
        return f"{name!r} names a folder"
    if name.isprintable() and UNSAFE_CHARACTERS.isdisjoint(name):  # the common case, fast
        return None
    bad = sorted(c for c in set(name) if c in UNSAFE_CHARACTERS or not c.isprintable())
    return f"holds {', '.join(repr(c) for c in bad)}"
