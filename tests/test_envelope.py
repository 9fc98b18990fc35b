"""The envelope's corners, flown with the flight configuration (issue 25; ``campaigns/envelope_flight.toml``).

The flight configuration (``spacemanip/data/flight.toml``, ``Scenario.flight``):
a sole pad (1e-4 m/N), the approach along the arm with the arm 7 cm out, the
push's reference rising over 1.5 s, no tangential force integral
(``campaigns/flight_gains.toml``), and the two-axis compliance (a gimbal) with its hinges 1 cm above the
sole.  Each corner
that still fails is marked with the physics that fails it (strict: a corner
that starts to pass fails the test, so the list stays true).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from spacemanip import Scenario, simulate
from spacemanip.campaign import load_campaign
from spacemanip.cli import preset_scenario
from spacemanip.control import load_gains
from spacemanip.scenario import flight_settings

CAMPAIGN = load_campaign(Path(__file__).parent.parent / "campaigns" / "envelope_flight.toml")
IMPROVED = CAMPAIGN.base  # the file's own: what the corners fly is what the campaign flies

SOFT_STEEP = "1e2 N/m at 20°: the ground turns the sole too weakly (k r²/2 = 0.125 N m/rad, the hinge 0.2): it slides"
SPRINGY_SLOW = "1e2 N/m at e = 0.9 and 20° at 0.5 cm/s: the weakly turned sole rocks, the force settles in 2.7 s"
ACROSS = "20° across the arm: the gimbal turns the sole 20° on its rim under the rising push; it settles in 2.6 s"
CORNERS = [
    pytest.param(k, e, incl, az, speed, marks=pytest.mark.xfail(strict=True, reason=why) if why else ())
    for k, e, incl, az, slow, fast in [
        (1e2, 0.1, 0.0, 0.0, None, None),
        (1e2, 0.1, 20.0, 0.0, SOFT_STEEP, SOFT_STEEP),
        (1e2, 0.9, 0.0, 0.0, None, None),
        (1e2, 0.9, 20.0, 0.0, SPRINGY_SLOW, None),
        (1e6, 0.1, 0.0, 0.0, None, None),
        (1e6, 0.1, 20.0, 0.0, None, None),
        (1e6, 0.9, 0.0, 0.0, None, None),
        (1e6, 0.9, 20.0, 0.0, None, None),
        (1e4, 0.3, 10.0, 90.0, None, None),
        (1e4, 0.3, 20.0, 90.0, ACROSS, ACROSS),
    ]
    for speed, why in ((0.005, slow), (0.02, fast))
]


def test_the_flight_campaign_flies_the_flight_configuration():
    """envelope_flight.toml's base is data/flight.toml's settings, key for key, and its gains are the preset's."""
    assert CAMPAIGN.base == flight_settings()
    scenario, gains = preset_scenario("flight", None, {})
    assert scenario == Scenario.flight() and Path(gains).resolve() == Path(CAMPAIGN.gains).resolve()


@pytest.fixture(scope="module")
def improved():
    return load_gains(CAMPAIGN.gains)


@pytest.mark.parametrize(("k", "e", "incl", "az", "speed"), CORNERS)
def test_a_corner_of_the_envelope_passes_the_verdict(k, e, incl, az, speed, improved):
    """Stiffness 1e2 and 1e6 × restitution 0.1 and 0.9 × level and 20°, and a slope across, at both approach speeds."""
    surface = {"surface.stiffness": k, "surface.restitution": e, "surface.inclination_deg": incl}
    s = Scenario.from_settings(**IMPROVED, **surface, **{"surface.azimuth_deg": az}, approach_speed=speed)
    verdict = simulate(s, gains=improved).verdict
    assert verdict.passed, [e for e in verdict if not e.passed]


def test_without_the_tangential_integral_the_foot_no_longer_slides_on_soft_ground(improved):
    """On soft ground the sole is not parallel to the ground, and the paper's tangential integral turns the arm
    after a force the ground gives to: on 1e2 N/m at 10° the foot slides 3.5 mm.  Without it the foot does not
    slide at all, and what the contact point travels is the ground's give, under half of what it was (1e2 and
    3e2 N/m).
    """
    for k in (1e2, 3e2):
        step = {**IMPROVED, "push_rise": 0.0, "initial_extension": 0.05}  # the integral's part alone
        s = Scenario.from_settings(**step, **{"surface.stiffness": k, "surface.inclination_deg": 10.0})
        chased, held = (simulate(s, gains=g).metrics for g in (load_gains(), improved))
        moved = [max(m["slip_distance"], m["ground_give"]) for m in (chased, held)]
        assert held["slip_distance"] == 0.0 < chased["slip_distance"] and moved[1] < 0.6 * moved[0]


def test_a_reference_that_rises_takes_the_overshoot_out_of_springy_soft_ground(improved):
    """A step of F_d on 1e2 N/m at e = 0.9 overshoots to 3.65 N (past 1.2 F_d); rising over 1.5 s, 3.13 N.

    On 1e4 N/m the force follows the ramp: 0.75 s into it, F_d/2 less what a loop of 8 rad/s lags by
    (at most 0.3 s of ramp, 0.6 N).
    """
    springy = {"surface.stiffness": 1e2, "surface.restitution": 0.9, "surface.inclination_deg": 0.0}
    step, ramp = (
        simulate(Scenario.from_settings(**{**IMPROVED, "push_rise": rise}, **springy), gains=improved)
        for rise in (0.0, 1.5)
    )
    assert step.metrics["peak_force"] > 1.2 * 3.0 and ramp.metrics["peak_force"] < 1.05 * 3.0 and ramp.verdict.passed
    r = simulate(Scenario.from_settings(**IMPROVED), gains=improved)
    i = r.t.searchsorted(r.metrics["touchdown_time"] + 0.75)
    assert 1.5 - 0.6 <= r.force[i, 0] <= 1.5 + 0.05
