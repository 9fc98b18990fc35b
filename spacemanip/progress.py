"""Progress bars the ecosystem's way (tqdm), shown only on a terminal so that logs get no ``\\r`` fragments."""

from __future__ import annotations

import sys
from contextlib import contextmanager

__all__ = ["progress_bar"]


class _Silent:
    """What a progress bar offers, doing nothing: for runs not watched on a terminal."""

    n = 0

    def update(self, k: int = 1) -> None:
        self.n += k

    def set_postfix_str(self, text: str) -> None:
        pass


@contextmanager
def progress_bar(total: int, unit: str, enabled: bool = True):
    """A tqdm bar over ``total`` ``unit`` on stderr when ``enabled`` and stderr is a terminal; else a silent one."""
    if not (enabled and sys.stderr.isatty()):
        yield _Silent()
        return
    from tqdm import tqdm

    with tqdm(total=total, unit=unit, file=sys.stderr, leave=False) as bar:
        yield bar
