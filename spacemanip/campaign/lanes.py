"""How a campaign's runs are placed in groups of SIMD lanes (:func:`spacemanip.run.native.run_lanes`).

A group of lanes runs until its longest run ends, its finished lanes idle, and takes as many substep calls a
sample as its run of the most RK4 substeps, its runs of fewer sitting those out; a lane's arithmetic does not
depend on the others, so the placement changes the time a campaign takes, never a row.
"""

from __future__ import annotations

import math
from typing import Any

from spacemanip.campaign.design import Campaign
from spacemanip.config.robot import Robot
from spacemanip.config.scenario import Scenario
from spacemanip.run.case import Case, check_run
from spacemanip.run.native import lanes

__all__ = ["ROBOTS", "by_lanes", "lane_groups", "lane_key"]

ROBOTS: dict = {}  # per process: one Robot per parameter set (the runs' checks and lanes share them)


def lane_key(campaign: Campaign, scenario: Scenario | Case) -> tuple[int, int]:
    """How a run is placed in SIMD lanes: (RK4 substeps per sample, samples); refused runs raise ValueError.

    A group of lanes runs until its longest run ends, its finished lanes idle, and takes its most substeps a
    sample: runs sorted by this key fill their groups with runs of nearly one length and substep count (the
    envelope's runs last 7,250–8,000 samples; sorted by substeps alone a group computed 89 % useful lanes, by
    both 92 %, and 98 % of the lane-substeps once a group may span substep counts, the last runs of one count
    and the first of the next).

    Parameters
    ----------
    campaign, scenario
        The campaign and one of its runs' scenario, or its case prepared already (:func:`spacemanip.run.case.prepare`
        checked it and counted its substeps: not again here).
    """
    if isinstance(scenario, Case):
        return scenario.n_sub, math.floor(scenario.duration * scenario.scenario.rates.force_sensor)
    robot = ROBOTS.get(scenario.params) or ROBOTS.setdefault(scenario.params, Robot(scenario.params))
    duration = campaign.duration or scenario.duration
    return check_run(scenario, duration, robot), math.floor(duration * scenario.rates.force_sensor)


def lane_groups(campaign: Campaign, runs: list[int]) -> list[list[int]]:
    """``runs`` in groups of :func:`~spacemanip.run.native.lanes`, sorted by :func:`lane_key` (a run whose
    scenario is refused goes alone at the end: its group only reports it).

    Parameters
    ----------
    campaign
        The campaign.
    runs
        Run indices.
    """
    keyed, refused = [], []
    for i in runs:
        try:
            keyed.append((lane_key(campaign, campaign.scenario(i)), i))
        except (ValueError, TypeError):
            refused.append([i])
    return by_lanes(keyed) + refused


def by_lanes(keyed: list[tuple[tuple[int, int], Any]]) -> list[list[Any]]:
    """Items keyed by :func:`lane_key`, sorted (stable) and cut into groups that fill the lanes,
    :func:`~spacemanip.run.native.lanes` each: a group may span substep counts (its lanes of fewer substeps sit
    out the last substep calls of each sample), where one substep count a group left each count's last group
    part empty (of a 1,000-run task of the envelope, 93 % of the lane-substeps computed were a run's, now 98 %).

    Parameters
    ----------
    keyed
        (key, item) pairs.
    """
    order = [item for _, item in sorted(keyed, key=lambda entry: entry[0])]
    return [order[k : k + lanes()] for k in range(0, len(order), lanes())]
