"""A worker of ``make bench``'s scaling measurement, importable by a spawned process (``__main__`` is not)."""

from __future__ import annotations

import time

from spacemanip import Robot, Scenario, simulate


def plain_runs(n: int) -> float:
    """Wall time of ``n`` runs of the default case in this process."""
    s = Scenario.paper()
    robot = Robot(s.params)
    simulate(s, robot=robot)
    t0 = time.perf_counter()
    for _ in range(n):
        simulate(s, robot=robot)
    return time.perf_counter() - t0
