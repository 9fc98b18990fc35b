"""The envelope's corners, flown with the flight configuration (issue 25; ``campaigns/envelope_flight.toml``).

The flight configuration (``spacemanip/data/flight.toml``, ``Scenario.flight``):
a sole pad (7e-4 m/N), the approach along the arm with the arm 7 cm out, the
push's reference rising over 1.5 s from a 0.03 N reading, no tangential force integral
(``spacemanip/data/flight_gains.toml``, named by its ``gains`` key), and the two-axis compliance (a gimbal) with
its hinges 1 cm above the sole, softer (0.05 N m/rad in pitch, 0.1 in roll) and less damped than the paper's so
that soft ground lays the sole flat.  Every corner passes.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from spacemanip import Scenario, simulate
from spacemanip.campaign import load_campaign
from spacemanip.cli import preset_scenario
from spacemanip.config.scenario import flight_settings
from spacemanip.model.contact import foot_contact
from spacemanip.run.control import load_gains

CAMPAIGN = load_campaign(Path(__file__).parent.parent / "campaigns" / "envelope_flight.toml")
IMPROVED = CAMPAIGN.base  # the file's own: what the corners fly is what the campaign flies
# The flight configuration's hinges and pad before soft ground was measured (the paper's hinge springs and damper,
# the roll damped at 1.5, a 1e-4 m/N pad, a 0.1 N touchdown reading): soft ground left their sole tilted.
STIFF_HINGES = {
    "compliance.stiffness": 0.2,
    "compliance.damping": 1.0,
    "roll.stiffness": 0.2,
    "roll.damping": 1.5,
    "end_effector.sole_compliance": 1e-4,
    "touchdown_force": 0.1,
}

# Stiffness, restitution, inclination (deg), azimuth (deg: 90 falls across the arm's plane), at 0.5 and 2 cm/s.
CORNERS = [
    (k, e, incl, az, speed)
    for k, e, incl, az in [
        (1e2, 0.1, 0.0, 0.0),
        (1e2, 0.1, 20.0, 0.0),
        (1e2, 0.9, 0.0, 0.0),
        (1e2, 0.9, 20.0, 0.0),
        (1e6, 0.1, 0.0, 0.0),
        (1e6, 0.1, 20.0, 0.0),
        (1e6, 0.9, 0.0, 0.0),
        (1e6, 0.9, 20.0, 0.0),
        (1e4, 0.3, 10.0, 90.0),
        (1e4, 0.3, 20.0, 90.0),
    ]
    for speed in (0.005, 0.02)
]


def test_the_flight_campaign_flies_the_flight_configuration():
    """envelope_flight.toml's base is data/flight.toml's settings, key for key, and its gains are the preset's."""
    assert CAMPAIGN.base == flight_settings()
    scenario = preset_scenario("flight", None, {})
    assert scenario == Scenario.flight() and scenario.gains == CAMPAIGN.load_gains()
    assert scenario.gains.source == CAMPAIGN.load_gains().source == "flight_gains.toml"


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


def test_without_the_tangential_integral_the_contact_point_travels_less_on_soft_ground(improved):
    """On soft ground a sole the paper's hinge springs hold tilted is not parallel to the ground, and the paper's
    tangential integral turns the arm after a force the ground gives to: the contact point travels further along
    the ground (1.33 against 0.98 mm on 1e2 N/m at 10°, 0.72 against 0.35 mm on 3e2 N/m).  Neither slides: the
    friction holds μ times the whole normal force (before it held μ times its elastic part, and the chased foot
    slid 2 mm).
    """
    for k in (1e2, 3e2):
        step = {**IMPROVED, **STIFF_HINGES, "push_rise": 0.0, "initial_extension": 0.05}  # the integral's part alone
        s = Scenario.from_settings(**step, **{"surface.stiffness": k, "surface.inclination_deg": 10.0})
        chased, held = (simulate(s, gains=g).metrics for g in (load_gains(), improved))
        assert chased["slip_distance"] == held["slip_distance"] == 0.0
        assert held["ground_give"] < 0.8 * chased["ground_give"]


def test_soft_ground_lays_the_flight_foot_flat_and_it_stays(improved):
    """A tilted sole on soft ground rests where the hinge spring's moment balances the ground's.

    Tilted by γ from the ground, the sole's rim points (the ground's stiffness k shared on a disc of radius r)
    give back a moment (k r²/2) γ; the hinge spring k_h, turned by β − γ from the arm (β: the slope the foot
    met), holds back k_h (β − γ).  Settled, γ = k_h β / (k_h + k r²/2) (less while the push still turns it).
    Envelope draw 1585 (132 N/m, e = 0.27, μ = 0.43, 19.6° nearly in the arm's plane): the paper's springs
    (0.2 N m/rad > k r²/2 = 0.16) leave the sole 9.2° from the ground, near that balance (10.8°); the flight's
    hinges (0.05 N m/rad) leave under 3°, within their balance (4.9°).  Neither slides (before the friction held
    μ times the whole normal force, the tilted sole slid 14 mm here).
    """
    draw = CAMPAIGN.inputs(1585)
    for hinges, slid_mm in ((STIFF_HINGES, (0.0, 1.0)), ({}, (0.0, 1.0))):
        s = Scenario.from_settings(**{**IMPROVED, **hinges}, **draw)
        m = simulate(s, gains=improved).metrics
        k, r = foot_contact(s.surface, s.params)[0], s.params.end_effector.foot_half_length
        k_h = s.params.compliance.stiffness
        balance = k_h * abs(m["ee_tilt_initial_deg"]) / (k_h + k * r**2 / 2)
        assert 0.5 * balance < abs(m["ee_tilt_final_deg"]) <= balance, (m["ee_tilt_final_deg"], balance)
        assert slid_mm[0] <= 1e3 * m["slip_distance"] < slid_mm[1]
    assert abs(m["ee_tilt_final_deg"]) < 3.0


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
