"""Row 9 of ``make bench``: the first ``spacemanip simulate`` after an install, from a fresh wheel and a fresh cache.

``python -m benchmarks.first_use`` prints the row alone.  Each time is one
whole process (``spacemanip simulate --quiet``, the paper's case, no
``--out``), run from an empty folder:

- fresh wheel: ``pip wheel .`` (timed: the install-time compile of the
  model), the wheel installed into an empty folder, run with an empty
  cache: the wheel's own library serves (the cache stays empty);
- fresh cache: the checkout with an empty cache: the model compiles first
  (its C files in parallel), then runs;
- warm cache: the same again, the library cached.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _timed(command: list[str], env: dict, cwd: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run(command, env=env, cwd=cwd, check=True, capture_output=True)
    return time.perf_counter() - t0


def bench_first_use(rows_out: list[str]) -> dict[str, float]:
    """Append row 9 to ``rows_out``; return the times, s."""
    simulate = [sys.executable, "-m", "spacemanip.cli", "simulate", "--quiet"]
    with tempfile.TemporaryDirectory() as scratch:
        tmp = Path(scratch)
        run = tmp / "run"
        run.mkdir()
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", str(ROOT), "-w", str(tmp / "wheel")],
            check=True,
            capture_output=True,
        )
        wheel_build = time.perf_counter() - t0
        wheel = next((tmp / "wheel").glob("spacemanip-*.whl"))
        subprocess.run(
            [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(tmp / "site"), str(wheel)],
            check=True,
            capture_output=True,
        )
        env = {**os.environ, "PYTHONPATH": str(tmp / "site"), "SPACEMANIP_CACHE": str(tmp / "cache-wheel")}
        from_wheel = _timed(simulate, env, run)
        if any((tmp / "cache-wheel").rglob("*.so")):  # its step-cost calibration may be there, never a library
            raise RuntimeError("the installed wheel compiled into its cache: its own library was not used")
        env = {**os.environ, "PYTHONPATH": str(ROOT), "SPACEMANIP_CACHE": str(tmp / "cache")}
        fresh = _timed(simulate, env, run)
        warm = _timed(simulate, env, run)
    rows_out.append(
        f"9. first spacemanip simulate (paper's case, whole process): fresh wheel install {from_wheel:.1f} s "
        f"(its own library, {wheel.name.split('-', 2)[2]}; building the wheel took {wheel_build:.0f} s), "
        f"fresh cache {fresh:.1f} s (compiles the model on {os.cpu_count()} cores), warm cache {warm:.1f} s"
    )
    return {"wheel": from_wheel, "wheel_build": wheel_build, "fresh_cache": fresh, "warm_cache": warm}


if __name__ == "__main__":
    rows: list[str] = []
    bench_first_use(rows)
    print("\n".join(rows))
