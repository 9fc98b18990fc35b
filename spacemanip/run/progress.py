"""Progress the ecosystem's way: a tqdm bar on a terminal; in a log, a plain line every few seconds (or nothing).

A log gets no ``\\r`` fragments: where stderr is not a terminal, a caller that asks for lines (``every``) gets
one line each ``every`` seconds (done, rate, time left, its postfix: a campaign's pass rate so far) and one at
the end; other callers get nothing.
"""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager

__all__ = ["progress_bar"]


class _Silent:
    """What a progress bar offers, doing nothing: for runs not watched on a terminal."""

    n = 0

    def update(self, k: int = 1) -> None:
        self.n += k

    def set_postfix_str(self, text: str) -> None:
        pass


class _Lines(_Silent):
    """A line on ``stream`` every ``every`` seconds: done of total, rate, time left and the postfix."""

    def __init__(self, total: int, unit: str, every: float, stream, clock=time.monotonic):
        self.total, self.unit, self.every, self.stream, self.clock = total, unit, every, stream, clock
        self.start = self.last = clock()
        self.postfix = ""

    def update(self, k: int = 1) -> None:
        self.n += k
        if self.clock() - self.last >= self.every:
            self.line()

    def set_postfix_str(self, text: str) -> None:
        self.postfix = text

    def line(self) -> None:
        now = self.clock()
        self.last = now
        rate = self.n / max(now - self.start, 1e-9)
        left = (self.total - self.n) / rate if rate > 0 else float("inf")
        share = 100 * self.n / max(self.total, 1)
        text = (
            f"{self.n}/{self.total} {self.unit} ({share:.0f} %), {60 * rate:,.0f} {self.unit}/min, "
            f"{'ETA ' + _clock(left) if left != float('inf') else 'ETA unknown'}"
        )
        print(text + (f", {self.postfix}" if self.postfix else ""), file=self.stream, flush=True)


def _clock(seconds: float) -> str:
    s = round(seconds)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


@contextmanager
def progress_bar(total: int, unit: str, enabled: bool = True, every: float | None = None):
    """Progress over ``total`` ``unit`` on stderr: a tqdm bar on a terminal; else lines each ``every`` s, or none.

    Parameters
    ----------
    total, unit
        What is counted.
    enabled
        False: nothing, anywhere.
    every
        Where stderr is not a terminal: a line every this many seconds, and one at the end (None: nothing).
    """
    if not enabled:
        yield _Silent()
        return
    if not sys.stderr.isatty():
        if every is None:
            yield _Silent()
            return
        lines = _Lines(total, unit, every, sys.stderr)
        yield lines
        if lines.n:
            lines.line()
        return
    from tqdm import tqdm

    with tqdm(total=total, unit=unit, file=sys.stderr, leave=False) as bar:
        yield bar
