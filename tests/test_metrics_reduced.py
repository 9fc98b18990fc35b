"""The metrics a campaign row needs, reduced cheaply, against their full formulations (issue: campaigns at scale).

``max_penetration`` is the compliant drivers' own reduction as they record (``Result.depth_peak``: the lowest
rim point of each recorded state, from the generated contact update); the full formulation is
:func:`spacemanip.outcome.metrics.rim_depth` (every sample's foot pose, ``Robot.ee_pose``, and the rim's geometry).
Both
are the same geometry in a different order of operations: they agree to 1e-15 m (a femtometre, against
penetrations of 1e-5 to 1e-1 m and the drivers' own 2⁻²⁴-of-a-substep event location).  The attitude error's
maxima are the generated function's at the worst sample, ranked by ``|v|²/w²``: equal to the full array's max.
"""

import math

import numpy as np
import pytest

from spacemanip import Scenario, load_gains, simulate
from spacemanip.campaign import load_campaign
from spacemanip.campaign.lanes import ROBOTS
from spacemanip.campaign.runner import row_of, run_task, simulate_run, simulate_runs
from spacemanip.outcome.metrics import attitude_error_deg, evaluate, rim_depth

DEPTH_TOLERANCE = 1e-15  # m


@pytest.fixture(scope="module")
def envelope():
    """40 runs of the envelope campaign (loose to rock, slopes to 20°: about half of them fail)."""
    campaign = load_campaign("paper_envelope", runs=40)
    runs = simulate_runs(campaign, list(range(40)), ROBOTS)
    return campaign, [r for r in runs if not isinstance(r, Exception)]


def _full_attitude(result, mask=None):
    error = attitude_error_deg(result.base_attitude)
    return float(error.max() if mask is None else error[mask].max())


def test_the_reduced_metrics_agree_with_their_full_formulations_over_the_envelope(envelope):
    _, results = envelope
    assert len(results) >= 30 and 0 < sum(r.verdict.passed for r in results) < len(results)  # passes and failures
    assert sum(r.depth_peak > 1e-3 for r in results) >= 5  # runs that go deep into soft ground
    for r in results:
        full = max(rim_depth(r, ROBOTS[r.scenario.params]), 0.0)
        assert abs(r.metrics["max_penetration"] - full) <= DEPTH_TOLERANCE, r
        assert r.metrics["max_attitude_error_deg"] == _full_attitude(r)
        if "max_attitude_error_after_touchdown_deg" in r.metrics:
            after = r.t >= r.metrics["touchdown_time"]
            assert r.metrics["max_attitude_error_after_touchdown_deg"] == _full_attitude(r, after)


def test_a_run_without_the_drivers_reduction_is_measured_from_its_poses(envelope):
    """A Result made elsewhere (a plant served over UDP) has no depth_peak: evaluate computes it, the same metrics."""
    _, results = envelope
    for r in results[:6]:
        reduced, verdict = evaluate(r)
        r.depth_peak = None
        full, full_verdict = evaluate(r)
        assert abs(full["max_penetration"] - reduced["max_penetration"]) <= DEPTH_TOLERANCE
        assert {k: v for k, v in full.items() if k != "max_penetration"} == {
            k: v for k, v in reduced.items() if k != "max_penetration"
        }
        assert full_verdict.passed == verdict.passed


@pytest.mark.parametrize(
    "settings",
    [
        {},  # the paper's case, scalar compliant loop
        {"surface.stiffness": 1e6, "surface.inclination_deg": 20.0, "surface.azimuth_deg": 90.0},  # rock, across
        {"surface.stiffness": 1e2, "approach_speed": 0.02},  # loose regolith, fast: deep
    ],
)
def test_a_single_compliant_run_reduces_its_depth_as_its_poses_give_it(settings):
    r = simulate(Scenario.from_settings(**settings), duration=3.0)
    assert r.depth_peak is not None
    assert abs(r.metrics["max_penetration"] - max(rim_depth(r), 0.0)) <= DEPTH_TOLERANCE
    assert r.metrics["max_attitude_error_deg"] == _full_attitude(r)


def test_a_rigid_run_is_measured_from_its_poses():
    r = simulate(Scenario.from_settings(contact_model="rigid"), duration=1.5)
    assert r.depth_peak is None  # the rigid driver's rim has its own modes: the poses measure it
    assert r.metrics["max_penetration"] == max(rim_depth(r), 0.0)
    assert r.metrics["max_attitude_error_deg"] == _full_attitude(r)


def test_a_campaign_row_is_its_single_runs_metrics_exactly(envelope):
    campaign, _ = envelope
    rows = run_task(campaign, 0, 12)
    gains = load_gains()
    for i, row in enumerate(rows):
        try:
            result = simulate_run(campaign, i, gains=gains)
        except (ValueError, TypeError, RuntimeError):
            assert row["failure"] and not row["passed"]
            continue
        again = row_of(campaign, i, campaign.inputs(i), result.metrics, result.verdict, "")
        for key, value in row.items():
            other = again[key]
            assert value == other or (isinstance(value, float) and math.isnan(value) and math.isnan(other)), key
    assert np.isfinite([r["max_penetration"] for r in rows if "max_penetration" in r]).all()


def _bits(metrics: dict) -> dict:
    """The metrics with every float as its bit pattern (−0.0 is not 0.0, a NaN is itself)."""
    return {k: np.float64(v).tobytes() if isinstance(v, float) else v for k, v in metrics.items()}


def test_a_run_measured_on_its_records_is_measured_as_its_result_bit_for_bit(envelope):
    """A Result's (and a campaign row's) metrics are measured on the run's records (spacemanip.outcome.records): the
    sole's
    tilt at the samples read, each in its block of TILT_BLOCK samples, and the phases by their codes.  Measured
    again on the Result (every sample's tilt, the phases' labels), every metric and verdict entry is the same."""
    _, results = envelope
    measured = [r for r in results if r.depth_peak is not None]  # the test above took some runs' reduction away
    assert len(measured) >= 30
    for r in measured:
        metrics, verdict = evaluate(r, ROBOTS[r.scenario.params])
        assert _bits(metrics) == _bits(r.metrics), r
        assert verdict == r.verdict
        assert list(metrics) == list(r.metrics)  # the row's columns, in their order
