"""The envelope's corners, flown as ``campaigns/envelope_improved.toml`` flies them (issue: robust over the surface).

The improved configuration: a sole pad (1e-4 m/N), the approach along the arm,
and the hybrid tangential law (``campaigns/hybrid_gains.toml``).  Each corner
that still fails is marked with the physics that fails it (strict: a corner
that starts to pass fails the test, so the list stays true).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from spacemanip import Scenario, simulate
from spacemanip.control import load_gains

CAMPAIGNS = Path(__file__).parent.parent / "campaigns"
IMPROVED = {"end_effector.sole_compliance": 1e-4, "approach_along": "arm"}

SOFT_STEEP = "1e2 N/m turns the foot flat too weakly (k r²/2 = 0.125 N m/rad against the hinge's 0.2): it gives 2 mm"
SPRINGY_SOFT = "1e2 N/m at e = 0.9: the force loop overshoots to 4.1 N on the springy ground, and the foot gives 4 mm"
ACROSS = "20° across the arm: the one-axis hinge cannot lay the foot flat, it rests on its edge and sways"
CORNERS = [
    pytest.param(k, e, incl, az, marks=pytest.mark.xfail(strict=True, reason=why) if why else ())
    for k, e, incl, az, why in [
        (1e2, 0.1, 0.0, 0.0, None),
        (1e2, 0.1, 20.0, 0.0, SOFT_STEEP),
        (1e2, 0.9, 0.0, 0.0, None),
        (1e2, 0.9, 20.0, 0.0, SPRINGY_SOFT),
        (1e6, 0.1, 0.0, 0.0, None),
        (1e6, 0.1, 20.0, 0.0, None),
        (1e6, 0.9, 0.0, 0.0, None),
        (1e6, 0.9, 20.0, 0.0, None),
        (1e4, 0.3, 10.0, 90.0, None),
        (1e4, 0.3, 20.0, 90.0, ACROSS),
    ]
]


@pytest.fixture(scope="module")
def hybrid():
    return load_gains(CAMPAIGNS / "hybrid_gains.toml")


@pytest.mark.parametrize(("k", "e", "incl", "az"), CORNERS)
@pytest.mark.parametrize("speed", [0.005, 0.02])
def test_a_corner_of_the_envelope_passes_the_verdict(k, e, incl, az, speed, hybrid):
    """Stiffness 1e2 and 1e6 × restitution 0.1 and 0.9 × level and 20°, and a slope across, at both approach speeds."""
    surface = {"surface.stiffness": k, "surface.restitution": e, "surface.inclination_deg": incl}
    s = Scenario.paper(**IMPROVED, **surface, **{"surface.azimuth_deg": az}, approach_speed=speed)
    m = simulate(s, gains=hybrid).metrics
    assert m["passed"], {name: ok for name, ok in m["verdict"].items() if not ok}


def test_the_hybrid_law_holds_the_foot_where_the_force_integral_chases_it(hybrid):
    """On soft ground the sole is not parallel to it, and the tangential integral turns the arm after a force the
    ground gives to: on 1e2 N/m at 20° the foot slides 0.17 m and the push ends early; held, it stays within 3 mm
    (the push's part along the ground, 3 N × sin 12°, over the ground's and the hold's springs in parallel, 400 N/m,
    is 1.6 mm).  At 6° with μ 0.4 the paper's law lets the contact point travel 2.3 mm; the hybrid one under 1 mm.
    """
    steep = {"surface.stiffness": 1e2, "surface.restitution": 0.1, "surface.inclination_deg": 20.0}
    steep = Scenario.paper(**IMPROVED, **steep)
    chased, held = (simulate(steep, gains=g).metrics for g in (load_gains(), hybrid))
    assert chased["slip_distance"] > 0.1 and not chased["verdict"]["push_completed"]
    assert held["slip_distance"] < 3e-3 and held["verdict"]["push_completed"] and held["verdict"]["settles_within_2s"]
    gentle = Scenario.paper(
        **IMPROVED, **{"surface.stiffness": 1e2, "surface.inclination_deg": 6.0, "surface.friction": 0.4}
    )
    chased, held = (simulate(gentle, gains=g).metrics for g in (load_gains(), hybrid))
    assert not chased["verdict"]["no_slip"] and held["passed"]
