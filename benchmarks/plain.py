"""A worker of ``make bench``'s scaling measurement, importable by a spawned process (``__main__`` is not)."""

from __future__ import annotations

import time

from spacemanip import Robot, Scenario
from spacemanip.run.control import load_gains
from spacemanip.run.native import lanes
from spacemanip.run.simulation import simulate_many


def plain_runs(n: int) -> float:
    """Wall time of ``n`` runs of the default case in this process, in groups of SIMD lanes as the runner does."""
    s = Scenario.paper()
    robots = {s.params: Robot(s.params)}
    width, gains = lanes(), load_gains()
    simulate_many([s], [gains], robots)
    t0 = time.perf_counter()
    for start in range(0, n, width):
        k = min(width, n - start)
        simulate_many([s] * k, [gains] * k, robots)
    return time.perf_counter() - t0
