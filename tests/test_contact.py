"""The contact laws against analytic cases (issue: the paper's closed loop, Tests)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from spacemanip.contact import (
    FrictionState,
    Surface,
    compliant_forces,
    hunt_crossley_lambda,
    normal_force,
    update_friction,
)


def surface(incl_deg=0.0, k=1e4, e=0.3, mu=0.5, v_ref=0.01):
    return Surface(math.radians(incl_deg), 0.0, k, e, mu, v_ref, k)


@pytest.mark.parametrize(("e", "mass", "k"), [(0.3, 3.4, 1e4), (0.3, 0.5, 1e6), (0.7, 10.0, 1e3), (0.95, 1.0, 1e5)])
def test_a_dropped_mass_rebounds_with_the_set_restitution(e, mass, k):
    """A mass hitting the surface at the reference speed leaves it at e times that speed (within 2 %)."""
    v_in = 0.01
    lam = hunt_crossley_lambda(k, e, v_in)

    def rhs(_t, y):
        gap, rate = y
        return [rate, normal_force(np.array([gap]), np.array([rate]), k, lam)[0] / mass]

    def leaves(_t, y):
        return y[0] - 1e-9

    leaves.terminal, leaves.direction = True, 1
    period = 2 * math.pi * math.sqrt(mass / k)
    sol = solve_ivp(rhs, (0, 20 * period), [0.0, -v_in], events=leaves, rtol=1e-10, atol=1e-14, max_step=period / 200)
    v_out = sol.y_events[0][0][1]
    assert v_out / v_in == pytest.approx(e, rel=0.02)


def test_the_surface_never_pulls():
    f = normal_force(np.array([-1e-3, -1e-3, 1e-3]), np.array([0.5, 0.0, -1.0]), 1e4, 1e8)
    assert np.all(f >= 0.0) and f[2] == 0.0 and f[0] == 0.0


def _block_on_slope(incl_deg: float, mu: float, t_end: float = 2.0, g: float = 1.0):
    """A point mass on the slope under gravity g (downwards): returns its travel along the fall line."""
    s = surface(incl_deg, k=1e4, e=0.5, mu=mu)
    m = 1.0
    x = s.origin - s.normal * (m * g * math.cos(s.inclination) / s.stiffness)  # resting depth
    v = np.zeros(3)
    fs = update_friction(s, x[None], FrictionState.empty(1), 1)
    h = 2e-4
    start = x.copy()
    gravity = np.array([0.0, 0.0, -m * g])
    for _ in range(int(t_end / h)):
        # semi-implicit Euler: ample at ω h = 0.02
        F, _, _ = compliant_forces(s, x[None], v[None], fs, 1, effective_mass=m)
        v = v + h * (F[0] + gravity) / m
        x = x + h * v
        fs = update_friction(s, x[None], fs, 1)
    return float((x - start) @ s.fall_line), fs


def test_a_block_sticks_below_the_friction_angle():
    mu = 0.5  # friction angle 26.6°
    travel, fs = _block_on_slope(20.0, mu)
    assert abs(travel) < 2e-4  # the elastic pre-slide of the stuck contact only: m g sin α / k_t = 3.4e-5 m
    assert not fs.slipping.any()


def test_a_block_slides_above_the_friction_angle_at_coulomb_acceleration():
    mu = 0.5
    g = 1.0
    incl = 35.0
    travel, fs = _block_on_slope(incl, mu, t_end=2.0, g=g)
    a = g * (math.sin(math.radians(incl)) - mu * math.cos(math.radians(incl)))
    assert fs.slipping.all()
    assert travel == pytest.approx(0.5 * a * 2.0**2, rel=0.05)
