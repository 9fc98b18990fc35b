"""The typed verdict: entries judged from a table with their limits, set with the Result, read from one place."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from spacemanip import Scenario, simulate
from spacemanip.campaign.runner import row_of
from spacemanip.outcome.verdict import (
    ATTITUDE_LIMIT_DEG,
    RULES,
    SETTLE_LIMIT,
    SHOCK_LIMIT,
    SLIP_LIMIT,
    STAGES,
    Entry,
    Rule,
    Verdict,
    judge,
)


@pytest.fixture(scope="module")
def stiff_run():
    """Rock, 2 s: touched down and pushing, the push not done (push_completed fails, the rest is judged)."""
    return simulate(Scenario.from_settings(**{"surface.stiffness": 1e6}), duration=2.0)


def test_entry_names_carry_no_number_and_the_limits_are_the_constants(stiff_run):
    assert all(not re.search(r"\d", r.name) for r in RULES)
    v, s = stiff_run.verdict, stiff_run.scenario
    assert v["settles"].limit == SETTLE_LIMIT and v["settles"].unit == "s"
    assert v["no_shock"].limit == SHOCK_LIMIT * s.desired_force and v["no_shock"].unit == "N"
    assert v["no_slip"].limit == SLIP_LIMIT and v["attitude_held"].limit == ATTITUDE_LIMIT_DEG
    assert v["push_completed"].limit == s.push_duration and v["push_completed"].at_least


def test_each_entry_is_its_measured_value_against_its_limit(stiff_run):
    """The entries read the run's metrics, and pass exactly when the measured value is within the limit."""
    m, v = stiff_run.metrics, stiff_run.verdict
    assert v["settles"].measured == m["settling_time"]
    assert v["no_shock"].measured == m["peak_force"]
    assert v["no_slip"].measured == m["slip_distance"]
    assert v["attitude_held"].measured == m["max_attitude_error_deg"]
    for e in v:
        if e.name != "push_completed":  # within a sample of its length and not ended early (its own test)
            assert e.passed == (e.measured >= e.limit if e.at_least else e.measured <= e.limit), e
    assert not v["push_completed"].passed and v["push_completed"].measured < 2.0  # a 2 s run, a 5 s push
    assert v.failed == [e.name for e in v if not e.passed] and v.passed is False
    assert v.as_dict() == {**{e.name: e.passed for e in v}, "overall": False}


def test_the_verdict_is_set_with_the_result_and_not_kept_in_the_metrics(stiff_run):
    assert isinstance(stiff_run.verdict, Verdict) and len(stiff_run.verdict) == 6
    assert "verdict" not in stiff_run.metrics and "passed" not in stiff_run.metrics
    assert "verdict FAIL" in repr(stiff_run)


def test_a_run_never_judged_has_not_passed():
    assert Verdict().passed is False and Verdict().failed == []


def test_within_travel_compares_each_depth_with_its_give_to_the_last_bit():
    """Its measured share (100 × depth / give) is ≤ 100 exactly when depth ≤ give, whatever the rounding: at the
    give, one float under and one over it, for gives of several magnitudes."""
    rule = next(r for r in RULES if r.name == "within_travel")
    s = Scenario.paper()
    for give in (1e-6, 2e-3, 0.5, math.radians(0.5), 0.1 + 0.2):
        for depth in (np.nextafter(give, 0.0), give, np.nextafter(give, 1.0)):
            entry = rule.judge({"stop_give_share": depth / give}, s)
            assert entry.passed == (depth <= give), (give, depth)


def test_the_stages_decide_the_entries():
    s = Scenario.paper()
    facts = {"touchdown_time": 0.5, "run_end": 1.0, "stop_give_share": 0.0, "pushed": 0.0, "push_completed": False}
    assert [e.name for e in judge(facts, s, "touched")] == ["touchdown", "push_completed", "within_travel"]
    assert [e.name for e in judge({**facts, "touchdown_time": None}, s, "flight")] == ["touchdown", "within_travel"]
    rigid = Scenario.from_settings(contact_model="rigid")
    flight = judge({**facts, "pulling_samples": 0, "max_penetration": 2e-6}, rigid, "flight")
    assert flight.failed == ["no_penetration"] and flight["no_penetration"].measured == 2e-6
    with pytest.raises(ValueError, match="stage: one of flight, touched, pushed"):
        judge(facts, s, "landed")
    assert STAGES == ("flight", "touched", "pushed")


def test_a_new_entry_is_one_more_row_of_the_table():
    """Another engineer's entry drops in: a rule on a metric, with its limit from the scenario."""
    give = Rule("ground_give", "m", STAGES, lambda f: f["ground_give"], lambda s, f: 2 * s.surface.friction * 1e-3)
    facts = {"touchdown_time": None, "run_end": 1.0, "stop_give_share": 0.0, "ground_give": 1.5e-3}
    v = judge(facts, Scenario.paper(), "flight", (*RULES, give))
    assert [e.name for e in v][-1] == "ground_give" and v["ground_give"].limit == pytest.approx(1e-3)
    assert v.failed == ["touchdown", "ground_give"]


def test_the_record_round_trips_infinities_included():
    v = Verdict((Entry("settles", False, math.inf, 2.0, "s"), Entry("touchdown", False, None, 0.3, "s")))
    text = json.dumps([{k: ("inf" if x == math.inf else x) for k, x in e.items()} for e in v.to_record()])
    assert Verdict.from_record(json.loads(text)) == v


def test_the_campaign_row_flattens_the_verdict(stiff_run):
    from spacemanip.campaign import load_campaign
    from spacemanip.campaign.shipped import campaign_path

    campaign = load_campaign(campaign_path("paper_envelope"), runs=4)
    row = row_of(campaign, 0, {}, stiff_run.metrics, stiff_run.verdict, "")
    assert {k: v for k, v in row.items() if k.startswith("verdict.")} == {
        f"verdict.{e.name}": e.passed for e in stiff_run.verdict
    }
    assert row["passed"] is False and row["failure"] == ", ".join(stiff_run.verdict.failed)
    refused = row_of(campaign, 1, {}, None, None, "ValueError: no")
    assert refused["passed"] is False and refused["failure"] == "ValueError: no"
    assert not any(k.startswith("verdict.") for k in refused)


def test_a_run_saved_with_the_old_untyped_verdict_is_refused_in_one_line(stiff_run, tmp_path):
    from spacemanip.outcome.results import Result
    from spacemanip.outcome.storage import seal_text

    folder = tmp_path / "run"
    stiff_run.save(folder)
    record = json.loads((folder / "run.json").read_text())
    del record["verdict"]
    record["metrics"]["verdict"] = {"no_shock": True, "overall": True}  # as run.json kept it before
    record.pop("seal")  # resealed, so the check under test is the one that refuses, not the seal
    (folder / "run.json").write_bytes(seal_text(json.dumps(record, indent=2)))
    with pytest.raises(ValueError, match="saved before the verdict had limits and measured values"):
        Result.load(folder)
