"""Check a repaired wheel before it goes to a package index (``make wheel-check``).

Usage: ``python release/check_wheel.py WHEELHOUSE SHOW_TXT`` where ``WHEELHOUSE`` holds what ``auditwheel
repair`` wrote and ``SHOW_TXT`` is ``auditwheel show``'s report on it.  It fails, with one line naming what is
wrong, unless the folder holds one wheel tagged ``py3-none-manylinux_*`` (the model's library is loaded through
ctypes and uses no Python symbol, so one wheel serves every Python) and ``auditwheel show`` finds the wheel
consistent with the very platform tag its name carries.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

WHEEL_NAME = re.compile(r"^spacemanip-(?P<version>[^-]+)-py3-none-(?P<platforms>manylinux_\d+_\d+_\w+?)\.whl$")
CONSISTENT = re.compile(r'is consistent with the following platform tag:\s*"(?P<tag>[^"]+)"')


def check(wheelhouse: Path, show: str) -> str:
    """Return the wheel's file name; raise SystemExit with the reason when it is not fit for an index."""
    wheels = sorted(p.name for p in wheelhouse.glob("*.whl"))
    if len(wheels) != 1:
        raise SystemExit(f"wheel-check: {wheelhouse} holds {len(wheels)} wheels ({wheels}), not one")
    name = wheels[0]
    match = WHEEL_NAME.match(name)
    if match is None:
        raise SystemExit(f"wheel-check: {name} is not tagged py3-none-manylinux_<glibc>_<arch>")
    said = CONSISTENT.search(" ".join(show.split()))
    if said is None:
        raise SystemExit("wheel-check: auditwheel show names no platform tag the wheel is consistent with")
    tags = match.group("platforms").split(".")
    if said.group("tag") not in tags:
        raise SystemExit(f"wheel-check: auditwheel show finds {said.group('tag')}, the wheel's name says {tags}")
    return name


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__.split("\n\n")[1])
    name = check(Path(sys.argv[1]), Path(sys.argv[2]).read_text(encoding="utf-8"))
    print(f"wheel-check: {name} is accepted by auditwheel")
