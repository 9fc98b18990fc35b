"""The contact laws (``derive.closed_loop``, the compiled simulation's) against analytic cases."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from derive import closed_loop
from derive.closed_loop import SURFACE_LAYOUT
from spacemanip.model.contact import Surface, hunt_crossley_beta, hunt_crossley_lambda
from spacemanip.model.layout import N_RIM


def surface(incl_deg=0.0, k=1e4, e=0.3, mu=0.5, v_ref=0.01):
    return Surface(math.radians(incl_deg), 0.0, k, e, mu, v_ref, k)


def one_point_laws(s: Surface, mass: float):
    """The force on one contact point and its stick/slip update, as numeric functions (the surface all on it)."""
    values = {
        "normal": s.normal,
        "fall_line": s.fall_line,
        "lateral": s.lateral,
        "offset": s.origin @ s.normal,
        "stiffness": s.stiffness,
        "damping": s.damping_coefficient,
        "friction": s.friction,
        "tangential_stiffness": s.tangential_stiffness,
        "tangential_damping": 2.0 * math.sqrt(s.tangential_stiffness * mass),
        "radius": 0.0,
    }
    vec = ca.DM(np.hstack([np.atleast_1d(values[n]) for n, _ in SURFACE_LAYOUT]))
    laws = closed_loop.unpack(SURFACE_LAYOUT, vec)
    pt, vel, fric = ca.SX.sym("pt", 3), ca.SX.sym("v", 3), ca.SX.sym("fric", closed_loop.NFRIC)
    frame = ca.DM(np.stack([s.normal, s.fall_line, s.lateral]))
    local = frame @ pt - ca.vertcat(laws["offset"], 0, 0)  # (gap, along the fall line, across)
    rate = frame @ vel
    fn, ft = closed_loop.point_force(
        local[0], rate[0], local[1:] - fric[0:2], rate[1:], fric[closed_loop.TOUCHING], laws
    )
    force = frame.T @ ca.vertcat(fn, ft)
    # point 0 of the layout: anchor, touching, slipping, slid
    update = closed_loop.friction_update([local], fric, laws, [rate])
    f_force = ca.Function("force", [pt, vel, fric], [force])
    f_update = ca.Function("update", [pt, vel, fric], [update])
    slots = [0, 1, closed_loop.TOUCHING, closed_loop.SLIPPING, closed_loop.SLID]

    def force_on(x, v, st):
        return np.asarray(f_force(x, v, st)).ravel()

    def updated(x, st, v=None):
        v = np.zeros(3) if v is None else v
        new = st.copy()
        new[slots] = np.asarray(f_update(x, v, st)).ravel()
        return new

    return force_on, updated


@pytest.mark.parametrize(("e", "mass", "k"), [(0.3, 3.4, 1e4), (0.3, 0.5, 1e6), (0.7, 10.0, 1e3), (0.95, 1.0, 1e5)])
def test_a_dropped_mass_rebounds_with_the_set_restitution(e, mass, k):
    """A mass hitting the surface at the reference speed leaves it at e times that speed (within 2 %)."""
    v_in = 0.01
    s = surface(k=k, e=e, v_ref=v_in)
    force_on, _ = one_point_laws(s, mass)
    fric = np.zeros(closed_loop.NFRIC)

    def rhs(_t, y):
        return [y[1], force_on([0.0, 0.0, y[0]], [0.0, 0.0, y[1]], fric)[2] / mass]

    def leaves(_t, y):
        return y[0] - 1e-9

    leaves.terminal, leaves.direction = True, 1
    period = 2 * math.pi * math.sqrt(mass / k)
    sol = solve_ivp(rhs, (0, 20 * period), [0.0, -v_in], events=leaves, rtol=1e-10, atol=1e-14, max_step=period / 200)
    v_out = sol.y_events[0][0][1]
    assert hunt_crossley_lambda(k, e, v_in) == pytest.approx(s.damping_coefficient)
    assert v_out / v_in == pytest.approx(e, rel=0.02)


def test_the_surface_never_pulls():
    force_on, _ = one_point_laws(surface(k=1e4), 1.0)
    fric = np.zeros(closed_loop.NFRIC)
    leaving_fast = force_on([0, 0, -1e-3], [0, 0, 0.5], fric)  # Hunt–Crossley damping would pull: clipped
    above = force_on([0, 0, 1e-3], [0, 0, -1.0], fric)
    pressed = force_on([0, 0, -1e-3], [0, 0, 0.0], fric)
    assert np.all(leaving_fast == 0.0) and np.all(above == 0.0)
    assert pressed[2] == pytest.approx(10.0)  # k δ


def _block_on_slope(incl_deg: float, mu: float, t_end: float = 2.0, g: float = 1.0):
    """A point mass on the slope under gravity g (downwards): returns its travel along the fall line."""
    s = surface(incl_deg, k=1e4, e=0.5, mu=mu)
    m = 1.0
    force_on, updated = one_point_laws(s, m)
    x = s.origin - s.normal * (m * g * math.cos(s.inclination) / s.stiffness)  # resting depth
    v = np.zeros(3)
    fric = updated(x, np.zeros(closed_loop.NFRIC))
    h = 2e-4
    start = x.copy()
    gravity = np.array([0.0, 0.0, -m * g])
    for _ in range(int(t_end / h)):
        # semi-implicit Euler: ample at ω h = 0.02
        v = v + h * (force_on(x, v, fric) + gravity) / m
        x = x + h * v
        fric = updated(x, fric, v)
    return float((x - start) @ s.fall_line), fric[closed_loop.SLIPPING] > 0.5


def test_a_block_sticks_below_the_friction_angle():
    mu = 0.5  # friction angle 26.6°
    travel, slipping = _block_on_slope(20.0, mu)
    assert abs(travel) < 2e-4  # the elastic pre-slide of the stuck contact only: m g sin α / k_t = 3.4e-5 m
    assert not slipping


def test_a_block_slides_above_the_friction_angle_at_coulomb_acceleration():
    mu = 0.5
    g = 1.0
    incl = 35.0
    travel, slipping = _block_on_slope(incl, mu, t_end=2.0, g=g)
    a = g * (math.sin(math.radians(incl)) - mu * math.cos(math.radians(incl)))
    assert slipping
    assert travel == pytest.approx(0.5 * a * 2.0**2, rel=0.05)


@pytest.mark.parametrize("e", [0.05, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99])
def test_the_first_integral_gives_the_impact_s_own_restitution(e):
    """β from the first integral of ``x'' + β x x' + x = 0`` against integrating that impact (DOP853).

    The integration's own error is ~1e-12 at these tolerances; 1e-9 leaves room and would catch a
    wrong integral (a sign or a factor changes e by percent).
    """
    beta = hunt_crossley_beta(e)

    def rhs(_t, y):
        return [y[1], -max(y[0] * (1.0 + beta * y[1]), 0.0) if y[0] > 0 else 0.0]

    def leaves(_t, y):
        return y[0]

    leaves.terminal, leaves.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 20.0), [0.0, 1.0], events=leaves, method="DOP853", rtol=1e-12, atol=1e-14, max_step=0.01)
    assert -sol.y_events[0][0][1] == pytest.approx(e, abs=1e-9)


def _impact(force, mass: float, v: float, extra: list[float] | None = None) -> tuple[float, float]:
    """Restitution and peak force of ``mass`` hitting at ``v``; ``force(y)`` → (force, rates of the extra states)."""

    def rhs(_t, y):
        f, extra_rates = force(y)
        return [y[1], -f / mass, *extra_rates]

    def leaves(_t, y):
        return y[0]

    leaves.terminal, leaves.direction = True, -1
    y0 = [1e-9, v, *(extra or [])]
    sol = solve_ivp(rhs, (0.0, 10.0), y0, method="Radau", events=leaves, rtol=1e-10, atol=1e-14, max_step=1e-4)
    peak = max(force(y)[0] for y in sol.y.T)
    return -sol.y_events[0][0][1] / v, peak


@pytest.mark.parametrize("k_ground", [1e2, 1e4, 1e6])
@pytest.mark.parametrize("e_ground", [0.1, 0.9])
@pytest.mark.parametrize("v", [0.005, 0.02])
def test_a_sole_pad_in_series_is_the_two_element_contact_it_stands_for(k_ground, e_ground, v):
    """The pad and the ground as two Hunt–Crossley elements in series, integrated with the split between them.

    The foot's rim mass (0.536 kg) hits at the envelope's slowest and fastest
    approach.  The one contact of :func:`foot_contact` carries the same
    static force per deflection exactly (compliances add); its impact peak is
    within −5 % / +20 % of the two-element one (it errs high, on the side of
    the verdict's ``no_shock``) and its restitution within 0.12: the energy
    split is exact at rest, not at speed.  Those bounds are the worst over
    this grid of a finer sweep (1e2–1e6 N/m, e 0.1–0.9, 5–20 mm/s).
    """
    from spacemanip import load_params
    from spacemanip.model.contact import foot_contact, surface_vector

    params = load_params(**{"end_effector.sole_compliance": 5e-5})
    pad = params.end_effector
    mass, kp, ep, v_ref = 0.536, 1.0 / pad.sole_compliance, pad.sole_restitution, 0.01
    ground = surface(k=k_ground, e=e_ground, v_ref=v_ref)
    lg, lp = hunt_crossley_lambda(k_ground, e_ground, v_ref), hunt_crossley_lambda(kp, ep, v_ref)

    def two_elements(y):  # y = [δ, δ̇, s]: the ground's part s, the pad's δ − s; one force through both
        d = y[0] - y[2]
        s_rate = (kp * d + lp * d * y[1] - k_ground * y[2]) / (lp * d + lg * y[2])
        return k_ground * y[2] + lg * y[2] * s_rate, [s_rate]

    k, e = foot_contact(ground, params)
    lam = hunt_crossley_lambda(k, e, v_ref)
    e_two, peak_two = _impact(two_elements, mass, v, [1e-9 * kp / (k_ground + kp)])
    e_one, peak_one = _impact(lambda y: (max(k * y[0] + lam * y[0] * y[1], 0.0), []), mass, v)

    assert 1.0 / k == pytest.approx(1.0 / k_ground + 1.0 / kp, rel=1e-12)
    per_point = closed_loop.unpack(SURFACE_LAYOUT, ca.DM(surface_vector(ground, params)))
    assert float(per_point["stiffness"]) * N_RIM == pytest.approx(k, rel=1e-12)
    assert -0.05 <= peak_one / peak_two - 1.0 <= 0.20
    assert abs(e_one - e_two) <= 0.12


def test_no_pad_is_the_ground_itself():
    from spacemanip import load_params
    from spacemanip.model.contact import foot_contact

    ground = surface(k=3e4, e=0.4)
    assert foot_contact(ground, load_params()) == (3e4, 0.4)


def test_a_sole_sinking_into_damped_ground_sticks_while_its_pull_is_within_mu_times_the_normal_force():
    """Coulomb holds the tangential force to μ times the whole normal force the ground presses with.

    A flat sole sinks at 1 cm/s into 1e2 N/m ground (e = 0.2), 1 cm deep: each rim point's normal force is
    k δ (1 + (λ/k) δ̇), 5.9 times its elastic part k δ.  Pulled from their anchors by a spring force between
    μ k δ and μ Fn, the points stick, and the sole's tangential force is their springs' (0.29 of the normal).
    """
    from spacemanip import Robot
    from spacemanip.config.scenario import Scenario
    from spacemanip.model.backend import load_function
    from spacemanip.model.contact import rim_offsets, surface_vector
    from spacemanip.model.layout import FRIC, NFRIC, offsets

    s = Scenario.from_settings(**{"surface.stiffness": 1e2, "surface.restitution": 0.2, "surface.inclination_deg": 0.0})
    robot = Robot(s.params)
    update = load_function("contact_update", pinned={"p": robot.p})
    q, z, sink, depth = robot.rest_configuration, np.zeros(robot.nz), 0.01, 0.01
    z[robot.variant.z_index("vz")] = -sink  # the whole robot moves into the ground
    pos, R3 = robot.ee_pose(q)
    rim = pos + rim_offsets(s.params) @ R3.T
    laws, at = surface_vector(s.surface, s.params), offsets(SURFACE_LAYOUT)
    laws[at["offset"]] = float(rim[:, 2].min()) + depth
    k, lam, kt = (laws[at[n]] for n in ("stiffness", "damping", "tangential_stiffness"))  # per point
    elastic, whole = k * depth, k * depth + lam * depth * sink
    assert whole > 5 * elastic
    pull = 0.5 * s.surface.friction * (elastic + whole) / kt  # m from each anchor, along the fall line (+x)
    fric = np.zeros(NFRIC)
    fric[FRIC["anchor"] : FRIC["anchor"] + 2 * N_RIM] = (rim[:, :2] - [pull, 0.0]).ravel()
    fric[FRIC["touching"] : FRIC["touching"] + N_RIM] = 1.0
    fric_next, wrench, *_ = update(np.concatenate([q, z, np.zeros(3)]), fric, laws)
    fric_next, wrench = np.asarray(fric_next).ravel(), np.asarray(wrench).ravel()
    assert wrench[2] == pytest.approx(N_RIM * whole, rel=1e-9)
    assert not fric_next[FRIC["slipping"] : FRIC["slipping"] + N_RIM].any()
    assert wrench[0] == pytest.approx(-N_RIM * kt * pull, rel=1e-9)
