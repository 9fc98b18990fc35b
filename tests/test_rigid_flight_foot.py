"""The flight foot (the gimbal, ``compliance.axes = 2``) in the rigid contact model (issue 35).

The roll hinge ψ is a joint of the rigid model like the others: its rate is in every mode's rows and in the
rim's impulse solve and time steps, and its end stops are impacts or, once plastic, rows that hold it
(``derive/rigid.py``, ``spacemanip/run/native/rigid_*.c``, built for the gimbal as ``*_axes2``).  The runs are the
flight configuration (``Scenario.flight()``: ``data/flight.toml`` with the gains it names) with
``contact_model = "rigid"`` and no sole pad: the pad is a compliance, which the rigid model's constraints do not
have.  Each claim is checked from the records alone (``contact_impulse``, ``q``, ``z`` and the rim's geometry),
not from the driver's modes; the compliant reference is the flight configuration as it flies, pad included.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from spacemanip import Robot
from spacemanip.campaign import load_campaign
from spacemanip.config.scenario import Scenario, flight_settings
from spacemanip.model.contact import rim_offsets
from spacemanip.run.simulation import simulate
from tests.test_rigid_contact import ISSUE_SLOPES

RIGID = {"contact_model": "rigid", "end_effector.sole_compliance": 0.0}  # over the flight configuration


def _rim_gaps(s: Scenario, robot: Robot, q: np.ndarray) -> np.ndarray:
    """Each rim point's height over the surface at each sample (negative: into it)."""
    pos, R3 = robot.ee_pose(q)
    points = pos[:, None, :] + np.einsum("nij,kj->nki", R3, rim_offsets(s.params))
    return s.surface.gap(points.reshape(-1, 3)).reshape(len(q), -1)


def _push_mean(r) -> float:
    push = (r.t >= r.metrics["push_start"]) & (r.t <= r.metrics["push_end"])
    return float(r.normal_force[push].mean())


def _assert_physical(s: Scenario, robot: Robot, r) -> None:
    """No sample's mean normal force pulls, no rim point 1e-6 m in, the momentum is the surface's impulse."""
    normal = np.diff(r.contact_impulse, axis=0) @ s.surface.normal / (r.t[1] - r.t[0])
    assert normal.min() >= -1e-6 and r.metrics["pulling_samples"] == 0 and r.verdict["no_pull"].passed
    depth = -_rim_gaps(s, robot, r.q).min()
    assert depth <= 1e-6 and r.metrics["max_penetration"] == pytest.approx(max(depth, 0.0))
    P0, _ = robot.system_momentum(r.q[0], r.z[0])
    P, _ = robot.system_momentum(r.q, r.z)
    assert np.abs(P - P0 - r.contact_impulse).max() < 1e-6 * np.abs(r.contact_impulse).max()


@cache
def _compliant(settings: tuple) -> float:
    """The compliant flight configuration's mean normal force over its push on the same surface."""
    return _push_mean(simulate(Scenario.flight(**dict(settings))))


def test_the_rigid_envelope_campaign_flies_the_flight_configuration():
    """envelope_flight_rigid.toml's base is the flight configuration's, rigid and without the pad, same gains."""
    c = load_campaign("campaigns/envelope_flight_rigid.toml")
    assert c.base == {**flight_settings(), **RIGID}
    assert c.gains == load_campaign("campaigns/envelope_flight.toml").gains


@pytest.mark.parametrize(("inclination", "azimuth", "friction"), ISSUE_SLOPES)
def test_the_rigid_flight_foot_never_pulls_and_is_never_entered(inclination, azimuth, friction):
    """Issue 26's seven slopes with the gimbal foot: complementarity, the momentum balance, and the push's mean
    normal force the compliant flight foot's within 5 %."""
    surface = {"surface.inclination_deg": inclination, "surface.azimuth_deg": azimuth, "surface.friction": friction}
    s = Scenario.flight(**RIGID, **surface)
    robot = Robot(s.params)
    r = simulate(s, robot=robot)
    assert r.q.shape[1] == 11 and r.z.shape[1] == 10  # the gimbal's state: ψ and ψ̇
    _assert_physical(s, robot, r)
    assert _push_mean(r) == pytest.approx(_compliant(tuple(surface.items())), rel=0.05)


#: The envelope's corners (tests/test_envelope.py's, less the stiffness, which a rigid surface does not have):
#: restitution × level and 20° along the arm, and 10° and 20° across it, at 0.5 and 2 cm/s.
RIGID_CORNERS = [
    (e, incl, az, speed)
    for e, incl, az in [
        (0.1, 0.0, 0.0),
        (0.1, 20.0, 0.0),
        (0.9, 0.0, 0.0),
        (0.9, 20.0, 0.0),
        (0.3, 10.0, 90.0),
        (0.3, 20.0, 90.0),
    ]
    for speed in (0.005, 0.02)
]


@pytest.mark.parametrize(("e", "incl", "az", "speed"), RIGID_CORNERS)
def test_the_rigid_flight_foot_at_the_envelopes_corners(e, incl, az, speed):
    """Complementarity and the momentum balance at every corner; the push's mean normal force within 5 % of the
    compliant flight foot's on the stiffest and on the softest ground of the envelope (1e6 and 1e2 N/m)."""
    surface = {
        "surface.restitution": e,
        "surface.inclination_deg": incl,
        "surface.azimuth_deg": az,
        "approach_speed": speed,
    }
    s = Scenario.flight(**RIGID, **surface)
    robot = Robot(s.params)
    r = simulate(s, robot=robot)
    _assert_physical(s, robot, r)
    for k in (1e6, 1e2):
        assert _push_mean(r) == pytest.approx(_compliant((*surface.items(), ("surface.stiffness", k))), rel=0.05)


def test_the_roll_hinge_lays_the_rigid_sole_flat_across_the_arm():
    """On 15° across the arm the roll hinge turns the rigid sole onto the slope, as it turns the compliant one:
    all the rim's points on the surface and ψ within 2° of −15° at the push's end (its spring holds a little)."""
    s = Scenario.flight(**RIGID, **{"surface.inclination_deg": 15.0, "surface.azimuth_deg": 90.0})
    r = simulate(s)
    end = int(np.flatnonzero(np.asarray(r.phase) == "push")[-1])
    assert r.contacts[end] == 8
    assert 13.0 < -np.degrees(r.q[end, r.variant.q_index("psi")]) < 16.0


def test_the_roll_hinges_end_stop_holds_in_the_rigid_model():
    """A roll travel of ±5° on 15° across the arm: the hinge reaches its lower stop while the foot turns flat, the
    stop takes the impact (an ``end stop`` event of the roll joint) and then holds it; the sole, stopped 10° short
    of the slope, rests on its edge.  ψ never passes its travel by more than the constraint's drift (1e-6 rad),
    and the run stays physical."""
    settings = {"surface.inclination_deg": 15.0, "surface.azimuth_deg": 90.0, "roll.angle_limits_deg": [-5.0, 5.0]}
    s = Scenario.flight(**RIGID, **settings)
    robot = Robot(s.params)
    r = simulate(s, robot=robot)
    stops = [e for e in r.events if e.kind == "end stop" and e.detail.startswith("roll joint, lower end")]
    assert stops
    psi = r.q[:, r.variant.q_index("psi")]
    assert psi.min() >= np.radians(-5.0) - 1e-6
    end = int(np.flatnonzero(np.asarray(r.phase) == "push")[-1])
    assert psi[end] == pytest.approx(np.radians(-5.0), abs=1e-6) and r.contacts[end] < 8
    _assert_physical(s, robot, r)


@pytest.mark.parametrize(
    "surface",
    [{"surface.inclination_deg": 0.0}, {}, {"surface.inclination_deg": 20.0, "surface.azimuth_deg": 180.0}],
    ids=["level", "the paper's 10 deg along the arm", "20 deg along the arm, falling towards the base"],
)
def test_the_rigid_gimbal_on_a_slope_along_the_arm_is_the_paper_hinge(surface):
    """Where nothing turns the foot about its own x, ψ stays at rest and the gimbal's rigid push is the paper
    hinge's: the same mean normal force (to 1e-4 of it; measured 3e-11 to 1.8e-5) and the same verdict.

    Not the same run to rounding, as it is in the compliant model: a sole landing on several rim points at once
    is statically indeterminate, and the rim's impulse solve (Gauss-Seidel, point by point) shares the impulse
    among them a little unevenly; the paper hinge takes that as a wrench, the gimbal's free roll as a turn of
    1e-8 to 3e-6 rad (measured), which then decides which rim point of a tied pair lands first.
    """
    one = simulate(Scenario.from_settings(contact_model="rigid", **surface))
    two = simulate(Scenario.from_settings(contact_model="rigid", **{"compliance.axes": 2, **surface}))
    assert np.abs(two.q[:, two.variant.q_index("psi")]).max() < 1e-5
    assert _push_mean(two) == pytest.approx(_push_mean(one), rel=1e-4)
    assert sorted(two.verdict.failed) == sorted(one.verdict.failed)
    # The first contact is the touchdown, also where the sole lands flat at once (level ground: every rim point
    # together), which the driver logs as "flat"; before, such a run had no touchdown and failed the verdict.
    for r in (one, two):
        first = next(e for e in r.events if e.kind in ("touchdown", "flat"))
        assert r.metrics["touchdown_time"] == first.t
