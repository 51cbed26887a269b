"""Progress display for long work: shown on a terminal, silent with --quiet or when piped."""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import TextIO

#: erase to the end of the line (what a longer progress line left), on the terminals this writes to
_CLEAR = "\033[K"


@dataclass
class Progress:
    """Reports stages and fractions of long work on ``stream`` (stderr by default).

    ``enabled`` defaults to ``stream.isatty()``; pass ``enabled=False`` for ``--quiet``.
    Computation code takes a ``Progress`` argument (default ``Progress.silent()``) instead
    of printing, so it stays free of hidden I/O.
    """

    stream: TextIO = field(default_factory=lambda: sys.stderr)
    enabled: bool | None = None
    _label: str = ""
    _t0: float = 0.0
    _last: float = 0.0

    def __post_init__(self) -> None:
        if self.enabled is None:
            self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())

    @classmethod
    def silent(cls) -> "Progress":
        return cls(enabled=False)

    def stage(self, label: str) -> None:
        """Start a named stage (closes the previous one)."""
        self.done()
        self._label, self._t0, self._last = label, time.perf_counter(), 0.0
        if self.enabled:
            self.stream.write(f"{label} ...")
            self.stream.flush()

    def update(self, fraction: float) -> None:
        """Report progress of the current stage, 0..1 (rate-limited to 10 Hz)."""
        now = time.perf_counter()
        if not self.enabled or now - self._last < 0.1:
            return
        self._last = now
        self.stream.write(f"\r{self._label} ... {100.0 * fraction:5.1f} %")
        self.stream.flush()

    def rate(self, done: int, total: int, unit: str) -> None:
        """Report ``done`` of ``total`` items (``unit``: "rows") with the items per second since
        the stage began (rate-limited to 10 Hz, like ``update``)."""
        now = time.perf_counter()
        if not self.enabled or (now - self._last < 0.1 and done < total):
            return
        self._last = now
        per_second = done / (now - self._t0) if now > self._t0 else 0.0
        self.stream.write(f"\r{self._label} ... {done}/{total} {unit} ({100.0 * done / max(total, 1):5.1f} %), "
                          f"{per_second:.3g} {unit}/s{_CLEAR}")
        self.stream.flush()

    def done(self) -> None:
        """Close the current stage, printing its wall time."""
        if self.enabled and self._label:
            self.stream.write(f"\r{self._label} ... done ({time.perf_counter() - self._t0:.2f} s){_CLEAR}\n")
            self.stream.flush()
        self._label = ""
