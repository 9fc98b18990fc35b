"""What the machine this runs on allows a run: its memory, and the compiled loop's speed measured there.

Facts of one machine do not belong in the code as constants: a run's
records may take a share of *this* machine's physical memory
(:func:`record_budget`), and a run's predicted time is its substeps times
the cost of one, measured on this machine with the library it runs
(:func:`measured`: once per library and machine, cached beside the
compiled libraries).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
from collections.abc import Callable
from functools import cache

from spacemanip.model.backend import cache_dir, compiled_library

__all__ = ["RECORD_SHARE", "measured", "record_budget"]

RECORD_SHARE = 6  # a run's records may take a sixth of the machine's memory (4 GiB of 24: 13.8 hours at 1 kHz)


def record_budget() -> int:
    """Bytes a run's records may take on the machine this runs on: a sixth of its physical memory.

    Examples
    --------
    >>> record_budget() > 0
    True
    """
    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # a platform that does not say: assume a 4 GiB machine
        memory = 4 * 2**30
    return memory // RECORD_SHARE


def _machine_key() -> str:
    """The compiled library in use (its path, size and time) on this host (its name, CPU and system)."""
    path = compiled_library()
    stat = path.stat()
    cpu = ""
    try:
        cpu = next((x for x in open("/proc/cpuinfo", encoding="utf-8") if x.startswith("model name")), "")
    except OSError:
        pass
    text = f"{path} {stat.st_size} {stat.st_mtime_ns} {' '.join(platform.uname())} {cpu}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@cache
def measured(name: str, measure: Callable[[], float]) -> float:
    """``measure()``'s value for this machine and its compiled library: measured once, then read back.

    Cached in the process and in ``cache_dir()/machine/<key>.json``, keyed
    by the library (a rebuilt one is measured again) and the host; a cache
    that cannot be written only costs a measurement per process.

    Parameters
    ----------
    name
        What is measured (its entry in the cache file).
    measure
        Measures it (seconds, say), on this machine, now.

    Examples
    --------
    >>> measured("the answer", lambda: 42.0)
    42.0
    """
    path = cache_dir() / "machine" / f"{_machine_key()}.json"
    try:
        known = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        known = {}
    value = known.get(name) if isinstance(known, dict) else None
    if isinstance(value, float) and value > 0:
        return value
    value = float(measure())
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}")
        tmp.write_text(json.dumps({**(known if isinstance(known, dict) else {}), name: value}), encoding="utf-8")
        os.replace(tmp, path)
    except OSError:
        pass
    return value
