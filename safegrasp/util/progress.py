"""A small progress bar on stderr, shown only on a terminal.

Long commands (``tune``, ``sweep``, ``report``) report progress through
:class:`Progress`; when stderr is not a terminal (CI, pipes, ``--json``
consumers) nothing is printed, so stdout stays one JSON object.
"""
from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """``with Progress(total, "tuning") as p: ... p.update(1)``.

    Parameters
    ----------
    total : int or None
        Number of units (``None``: unknown, a counter is shown).
    label : str
        What is being done.
    enabled : bool or None
        Force on/off; default: on when stderr is a terminal.
    """

    def __init__(self, total: int | None, label: str = "", enabled: bool | None = None, stream=None):
        self.total = total
        self.label = label
        self.n = 0
        self.stream = stream or sys.stderr
        self.enabled = (self.stream.isatty() if hasattr(self.stream, "isatty") else False) \
            if enabled is None else enabled
        self._t0 = time.perf_counter()
        self._last = 0.0
        self.note = ""

    def __enter__(self):
        self._draw(force=True)
        return self

    def __exit__(self, *exc):
        self._draw(force=True)
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
        return False

    def update(self, k: int = 1, note: str | None = None):
        self.n += k
        if note is not None:
            self.note = note
        self._draw()

    def _draw(self, force: bool = False):
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < 0.1:
            return
        self._last = now
        el = now - self._t0
        if self.total:
            frac = min(1.0, self.n / self.total)
            width = 28
            fill = int(round(frac * width))
            eta = (el / frac - el) if frac > 0 else float("nan")
            bar = "#" * fill + "-" * (width - fill)
            txt = f"\r{self.label} [{bar}] {self.n}/{self.total} {el:5.1f}s"
            if frac > 0 and frac < 1:
                txt += f" eta {eta:4.0f}s"
        else:
            txt = f"\r{self.label} {self.n} {el:5.1f}s"
        if self.note:
            txt += f"  {self.note}"
        self.stream.write(txt[:160].ljust(100))
        self.stream.flush()
