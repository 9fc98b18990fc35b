"""How a campaign's runs are placed in SIMD lanes (issue: campaigns at scale, point 3's throughput).

A worker sorts its runs by (substeps per sample, samples) so that each group of lanes holds runs of nearly one
substep count (a group may hold the last runs of one count and the first of the next) that end nearly together, and
the retained runs are rerun in groups made the same way.  A lane's
arithmetic does not depend on the lanes beside it, so a run's row is the same whichever runs share its group:
the tests below run a range of runs together and each run alone, and compare the rows bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from spacemanip.campaign import load_campaign
from spacemanip.campaign.design import Campaign
from spacemanip.campaign.lanes import by_lanes, lane_groups, lane_key
from spacemanip.campaign.runner import run_task
from spacemanip.run.native import lanes


@pytest.fixture(scope="module")
def envelope():
    return load_campaign("paper_envelope", runs=40)


def test_lane_groups_fill_the_lanes_in_substep_order_and_hold_every_run_once(envelope):
    runs = list(range(envelope.runs))
    groups = lane_groups(envelope, runs)
    assert sorted(i for g in groups for i in g) == runs
    keys = [[lane_key(envelope, envelope.scenario(i)) for i in g] for g in groups]
    assert all(len(g) == lanes() for g in groups[:-1]) and 1 <= len(groups[-1]) <= lanes()  # none part empty
    assert any(len({n for n, _ in k}) > 1 for k in keys)  # a group across two substep counts: one lane call
    flat = [key for k in keys for key in k]
    assert flat == sorted(flat)  # by substeps, then by length
    assert len({n for n, _ in flat}) > 1  # the envelope's ground spans several substep counts: a real sort


def test_a_refused_run_goes_alone_at_the_end(envelope, monkeypatch):
    scenario = Campaign.scenario

    def refuse_run_3(self, i, inputs=None):
        if i == 3:
            raise ValueError("surface.stiffness: refused for the test")
        return scenario(self, i, inputs)

    monkeypatch.setattr(Campaign, "scenario", refuse_run_3)
    groups = lane_groups(envelope, list(range(10)))
    assert groups[-1] == [3] and sorted(i for g in groups[:-1] for i in g) == [0, 1, 2, 4, 5, 6, 7, 8, 9]


def _same(a: dict, b: dict) -> bool:
    if a.keys() != b.keys():
        return False
    for k, x in a.items():
        y = b[k]
        if isinstance(x, float) and isinstance(y, float):
            if np.float64(x).view(np.uint64) != np.float64(y).view(np.uint64) and not (math.isnan(x) and math.isnan(y)):
                return False
        elif x != y:
            return False
    return True


@pytest.mark.parametrize("name", ["paper_envelope", "envelope_flight"])
def test_a_runs_row_does_not_depend_on_the_runs_beside_it_in_lanes(name):
    """24 envelope runs (several substep counts, passes and failures), of the paper's hinge and of the flight
    configuration's gimbal: together, sorted into lane groups, and each alone in its group, the same rows to the
    last bit."""
    envelope = load_campaign(name, runs=40)
    together = run_task(envelope, 0, 24)
    alone = [run_task(envelope, i, i + 1)[0] for i in range(24)]
    if name == "paper_envelope":  # failures among them: their metrics too (the flight's first 24 all pass)
        assert {r["passed"] for r in together} == {True, False}
    assert [r["run"] for r in together] == list(range(24))
    assert [k for k, (a, b) in enumerate(zip(together, alone)) if not _same(a, b)] == []


def _useful_share(groups: list[list[tuple[int, int]]]) -> float:
    """Lane-substeps that belong to a run over those computed: a group computes lanes() lanes × its most
    substeps × its longest run's samples, whatever its runs' own lengths, substeps and number."""
    useful = sum(n * samples for g in groups for n, samples in g)
    return useful / sum(lanes() * max(n for n, _ in g) * max(samples for _, samples in g) for g in groups)


def test_the_envelopes_lane_groups_compute_mostly_runs_not_idle_lanes():
    """One worker's task of the envelope (runs 0–999): 98 % of what the lanes compute belongs to a run, against
    93 % for groups of one substep count each (each count's last group part empty), and 86 % for groups cut
    every 8 runs of the substep order as before that (a cut across two counts ran as two part-empty groups).
    Measured, main's library and this one alternately in one process: 9.2–9.6 → 8.6–8.9 ms of C a run on runs
    0–999 and 1000–1999 (the two workers' tasks)."""
    campaign = load_campaign("paper_envelope", runs=1000)
    keys = [lane_key(campaign, campaign.scenario(i)) for i in range(1000)]
    keyed = [(key, key) for key in keys]
    ours = _useful_share([list(g) for g in by_lanes(keyed)])
    by_count = sorted(keys)
    one_count = [
        g[k : k + lanes()]
        for g in ([e for e in by_count if e[0] == n] for n in sorted(set(n for n, _ in keys)))
        for k in range(0, len(g), lanes())
    ]
    order = sorted(keys, key=lambda key: key[0])  # by substeps alone, ties in run order: as before that
    cut = [order[k : k + lanes()] for k in range(0, len(order), lanes())]
    split = [[e for e in g if e[0] == n] for g in cut for n in sorted({e[0] for e in g})]
    shares = ours, _useful_share(one_count), _useful_share(split)
    assert ours >= 0.96 and shares[1] < ours - 0.04 and shares[2] < shares[1], shares
