"""The rigid contact model: the paper's constraint multipliers, impacts, and the verdict it can reach.

The model is compiled (``derive/rigid.py``, ``spacemanip/run/native/rigid_loop.c``).
It replaced a Python loop (``spacemanip/run/rigid_contact.py`` up to commit
a5c37e5) whose runs of five cases are ``golden/rigid_python_loop.npz``:
every 25th state (every one for ``stop``) and every event.  The compiled
loop reproduces them to 1.5e-12 (the two sides' linear algebra rounds
differently: numpy's pivoted LU against the generated LDLᵀ and LU), so the
states are held to 1e-9 and the events to their kind, detail and time
within 1e-9 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from spacemanip import Robot
from spacemanip.config.scenario import Scenario
from spacemanip.model.contact import rim_offsets
from spacemanip.model.layout import RIGID_MODE_LAYOUT, offsets, size
from spacemanip.run.control import Command
from spacemanip.run.simulation import simulate

GOLDEN = Path(__file__).parent / "golden" / "rigid_python_loop.npz"


class _ExtendThenRetract:
    """5 N out on the linear joint for 0.2 s, then 5 N back: into its upper stop and away from it."""

    rate = 1000.0

    def reset(self, robot, scenario, q0):
        pass

    def update(self, t, m):
        return Command(np.array([0.0, 0.0, 0.0, 0.0, 5.0 if t < 0.2 else -5.0]), phase="push")


#: The golden cases: scenario settings, controller (None: the paper's), duration (s).
GOLDEN_CASES = {
    "paper": ({}, None, 7.5),  # touchdown bounces, edge slips and sticks, flat, tips, lift-off
    "bounce": ({"surface.restitution": 0.8}, None, 3.0),  # a chatter of bounces at 0.6 s
    "slide": ({"surface.friction": 0.05, "surface.inclination_deg": 15.0}, None, 4.0),  # sliding; stop bounces
    "stroke": ({"push_duration": 60.0}, None, 9.5),  # the push ends early, the stroke exhausted
    "stop": ({"initial_gap": 1.0, "initial_extension": 0.2495}, _ExtendThenRetract, 0.4),  # bounces, held, let go
}


def _golden_run(name: str):
    settings, controller, duration = GOLDEN_CASES[name]
    s = Scenario.from_settings(contact_model="rigid", **settings)
    return s, simulate(s, controller=controller() if controller else None, duration=duration)


def _rim_gaps(s: Scenario, robot: Robot, q: np.ndarray) -> np.ndarray:
    """Each rim point's height over the surface at each sample (negative: into it)."""
    pos, R3 = robot.ee_pose(q)
    points = pos[:, None, :] + np.einsum("nij,kj->nki", R3, rim_offsets(s.params))
    return s.surface.gap(points.reshape(-1, 3)).reshape(len(q), -1)


@pytest.mark.parametrize("name", GOLDEN_CASES)
def test_compiled_rigid_loop_reproduces_the_python_loop(name):
    """Up to the Python loop's first edge impact outside the friction cone, where it capped the sticking impulse.

    There the compiled loop takes the sliding impulse that meets the normal target instead (the capped one left
    the point moving into the surface: 0.23 mm deep in the paper's case).  So the runs are the same event for
    event, state for state, up to that impact: the same time, kind and rim point, another impulse.  The
    ``stop`` case has none and is the Python loop's up to its last event, the stop let go one sample earlier.
    """
    g = np.load(GOLDEN)
    _, r = _golden_run(name)
    every = int(g[f"{name}_every"])
    new = [(e.t, e.kind, e.detail) for e in r.events]
    old = list(zip(g[f"{name}_event_t"], g[f"{name}_event_kind"], g[f"{name}_event_detail"]))
    same = [abs(a[0] - b[0]) < 1e-9 and a[1:] == b[1:] for a, b in zip(new, old)]
    k = same.index(False) if False in same else None
    if k is None:
        assert len(new) == len(old)
        until = np.inf
    elif name == "stop":
        # Complementarity at the sample's start, with the command just applied: the stop whose multiplier the
        # retract's command turns to pull lets go in the sample where it would pull (0.200 s), not one later.
        (t_new, kind_new, _), (t_old, kind_old, _) = new[k], old[k]
        assert kind_new == kind_old == "end stop left" and abs(t_old - t_new - 1e-3) < 1e-9
        until = t_new
    else:
        (t_new, kind_new, detail_new), (t_old, kind_old, detail_old) = new[k], old[k]
        assert kind_new == kind_old == "touchdown" and abs(t_new - t_old) < 1e-9
        assert detail_new.split(", impulse")[0] == detail_old.split(", impulse")[0]  # the same rim point
        assert detail_new != detail_old  # another impulse
        until = t_new
    x = np.column_stack([r.q, r.z, r.contact_impulse])[::every]
    assert x.shape == g[f"{name}_x"].shape
    before = r.t[::every] < until
    assert before.sum() >= 20  # half a second of the run at least: the touchdown and its first bounces
    assert np.abs(x[before] - g[f"{name}_x"][before]).max() < 1e-9
    assert name != "stop" or k == len(old) - 1


@pytest.mark.parametrize("name", GOLDEN_CASES)
def test_no_rim_point_goes_into_the_surface(name):
    """A rigid surface: every rim point stays on or above it, to the impacts' location (2^-24 of a step at a few
    cm/s, ~1e-12 m), the held rows' Baumgarte drift and the time steps where the modes chatter (their error
    O(h²)): measured 4.7e-12 m at most (slide), the issue's bound 1e-6 m.  The capped impacts had left
    2.3e-4 m."""
    s, r = _golden_run(name)
    assert _rim_gaps(s, Robot(s.params), r.q).min() > -1e-9
    assert r.metrics["max_penetration"] == pytest.approx(max(-_rim_gaps(s, Robot(s.params), r.q).min(), 0.0))
    assert r.metrics["pulling_samples"] == 0
    assert all(r.verdict[name].passed for name in ("no_pull", "no_penetration") if name in r.verdict)


@pytest.fixture(scope="module")
def rigid_run():
    return simulate(Scenario.from_settings(contact_model="rigid"))


def test_rigid_case_settles_without_slip_and_holds_attitude(rigid_run):
    m, v = rigid_run.metrics, rigid_run.verdict
    assert not {"push_completed", "settles", "no_slip", "attitude_held"} & set(v.failed), v
    assert m["steady_error"] < 0.01
    assert m["flat_time"] is not None and abs(m["ee_tilt_final_deg"]) < 1e-6  # held flat by λθ


def test_a_run_that_pulls_or_enters_the_surface_fails_the_verdict(rigid_run):
    """The verdict reads the records: a sample whose impulse pulls (−0.01 N s more in one sample: −7 N) fails
    ``no_pull``, a sample with the robot 2e-6 m further into the surface fails ``no_penetration``; the run as
    simulated passes both."""
    import copy

    from spacemanip.outcome.metrics import evaluate

    assert rigid_run.verdict["no_pull"].passed and rigid_run.verdict["no_penetration"].passed
    n = rigid_run.scenario.surface.normal
    pulled = copy.copy(rigid_run)
    pulled.contact_impulse = rigid_run.contact_impulse.copy()
    pulled.contact_impulse[3000:] -= 0.01 * n
    m, v = evaluate(pulled)
    assert m["pulling_samples"] == 1 and v["no_pull"].measured == 1
    assert m["min_normal_force"] == pytest.approx(rigid_run.normal_force[3000] - 10.0, abs=1e-6)
    assert v.failed == ["no_shock", "no_pull"] and not v.passed
    entered = copy.copy(rigid_run)
    entered.q = rigid_run.q.copy()
    k = int(np.argmax(rigid_run.contacts == 8))  # a sample with the sole flat on the surface
    entered.q[k, :3] -= 2e-6 * n
    m, v = evaluate(entered)
    assert m["max_penetration"] == pytest.approx(2e-6, rel=0.01) == v["no_penetration"].measured
    assert v.failed == ["no_shock", "no_penetration"] and v["no_penetration"].limit == 1e-6


def test_rigid_touchdown_is_an_impulse_so_no_shock_is_out_of_reach(rigid_run):
    """At 1 cm/s a rigid surface stops the foot in an instant: the impulse, not a force, is the shock.

    Its mean over one 1 ms sensor sample is ~10 F_d; no gain can change it
    because it happens before the first sample that sees the contact.
    """
    m = rigid_run.metrics
    assert not rigid_run.verdict["no_shock"].passed
    touch = next(e for e in rigid_run.events if e.kind == "touchdown")
    impulse = float(touch.detail.split("impulse ")[1].split(" ")[0])
    assert 0.01 < impulse < 0.1  # N s: (1 + e) m_eff v with m_eff of a few kg at 1 cm/s
    assert m["peak_force"] == pytest.approx(impulse * 1000.0, rel=0.05)


def test_rigid_impulses_are_the_change_of_momentum(rigid_run):
    """Impacts included: P(t) − P(0) = the surface's impulse."""
    robot = Robot(rigid_run.scenario.params)
    P0, _ = robot.system_momentum(rigid_run.q[0], rigid_run.z[0])
    for i in range(0, len(rigid_run.t), 400):
        P, _ = robot.system_momentum(rigid_run.q[i], rigid_run.z[i])
        assert np.linalg.norm(P - P0 - rigid_run.contact_impulse[i]) < 1e-6 * np.linalg.norm(
            rigid_run.contact_impulse[-1]
        )


@pytest.mark.parametrize(
    ("inclination", "azimuth", "into_surface"),
    [(0.0, 0.0, True), (10.0, 90.0, True), (20.0, 45.0, False)],
)
def test_a_stop_impact_while_the_foot_is_held_never_pulls(inclination, azimuth, into_surface):
    """5 mm of stroke out: the travel ends the push at once and the base, still coming at ~1.9 cm/s, runs the
    linear joint into its lower stop (~0.5 s) with the foot held on an edge.  Where the stop's impulse pushes the
    foot into the surface (level; 10° across the arm) the surface takes it (~9 N s: 330 kg turned from 1.9 cm/s
    towards it to 0.9 cm/s away); on 20° at 45° the surface's share would pull (−48 N s before issue 26), so the
    foot lets go instead and the surface takes only what pushes.  Momentum balances (the surface's impulse
    counts the share), no sample pulls and no rim point goes in."""
    s = Scenario.from_settings(
        contact_model="rigid",
        **{
            "surface.inclination_deg": inclination,
            "surface.azimuth_deg": azimuth,
            "approach_speed": 0.02,
            "initial_extension": 0.005,
        },
    )
    robot = Robot(s.params)
    r = simulate(s, robot=robot)
    stop = next(e for e in r.events if e.kind == "end stop")
    assert stop.detail.startswith("linear joint, lower end") and "bounced" in stop.detail
    i = int(stop.t * 1000)  # the sample the impact falls in
    assert r.contacts[i] >= 1  # the foot held when the stop hits
    P0, _ = robot.system_momentum(r.q[0], r.z[0])
    P, _ = robot.system_momentum(r.q, r.z)
    jump = np.linalg.norm(r.contact_impulse[i + 1] - r.contact_impulse[i])
    assert (7.0 < jump < 12.0) if into_surface else (jump < 0.5)
    # RK4 keeps P − impulse to its local error (P is not linear in the state): 1e-13 to 1e-8 of the largest
    # impulse measured; left out, the stop's share would be most of it.
    assert np.abs(P - P0 - r.contact_impulse).max() < 1e-6 * np.abs(r.contact_impulse).max()
    assert r.normal_force.min() >= -1e-6
    assert r.metrics["max_penetration"] <= 1e-6  # measured 2.1e-10 m at most


#: Issue 26's slopes (inclination °, azimuth °, μ): before it, the last four pulled (1,073-1,974 samples, up to
#: −138 N s) and went 3.6e-5 to 3.0e-4 m into the surface; 10° at 0° with μ = 0.05 pulled in one stop impact.
ISSUE_SLOPES = [(10, 0, 0.5), (10, 90, 0.5), (5, 30, 0.1), (15, 135, 0.3), (20, 45, 0.5), (20, 20, 0.5), (25, 60, 0.6)]


@pytest.mark.parametrize(("inclination", "azimuth", "friction"), ISSUE_SLOPES)
def test_the_rigid_surface_never_pulls_and_is_never_entered(inclination, azimuth, friction):
    """Complementarity on every slope, checked from the records alone (``contact_impulse``, ``q`` and the rim's
    geometry), not from the driver's modes: no sample's mean normal force pulls, no rim point goes 1e-6 m in
    (measured 3.7e-7 m at most), momentum is the surface's impulse, and the push's mean normal force is the
    compliant model's on the same slope within 5 % (measured −0.5 % to +3.3 %: the same controller holding the
    same F_d, the contacts' dynamics apart)."""
    settings = {"surface.inclination_deg": inclination, "surface.azimuth_deg": azimuth, "surface.friction": friction}
    s = Scenario.from_settings(contact_model="rigid", **settings)
    robot = Robot(s.params)
    r = simulate(s, robot=robot)
    normal = np.diff(r.contact_impulse, axis=0) @ s.surface.normal / (r.t[1] - r.t[0])
    assert normal.min() >= -1e-6 and r.metrics["pulling_samples"] == 0 and r.verdict["no_pull"].passed
    depth = -_rim_gaps(s, robot, r.q).min()
    assert depth <= 1e-6 and r.metrics["max_penetration"] == pytest.approx(max(depth, 0.0))
    P0, _ = robot.system_momentum(r.q[0], r.z[0])
    P, _ = robot.system_momentum(r.q, r.z)
    assert np.abs(P - P0 - r.contact_impulse).max() < 1e-6 * np.abs(r.contact_impulse).max()
    c = simulate(Scenario.from_settings(**settings), robot=robot)
    means = []
    for run in (r, c):
        push = (run.t >= run.metrics["push_start"]) & (run.t <= run.metrics["push_end"])
        means.append(run.normal_force[push].mean())
    assert means[0] == pytest.approx(means[1], rel=0.05)


def test_a_sole_on_an_oblique_slope_rests_on_its_edge_without_chatter():
    """5° at 30°, μ = 0.1: the sole comes to rest along one side of its rim polygon, two rim points (the line
    mode), and stays there.  Without that mode it chattered between flat and tipped onto one point: 10,311
    events in the run; now 388 (measured; mostly the edge's slip and stick before it settles), 4 tips, and the
    line holds most of the push."""
    s = Scenario.from_settings(
        contact_model="rigid",
        **{"surface.inclination_deg": 5.0, "surface.azimuth_deg": 30.0, "surface.friction": 0.1},
    )
    r = simulate(s)
    push = (r.t >= r.metrics["push_start"]) & (r.t <= r.metrics["push_end"])
    assert np.mean(r.contacts[push] == 2) > 0.7
    assert len(r.events) < 1000 and sum(e.kind in ("tip", "flat") for e in r.events) <= 10
    assert r.metrics["max_penetration"] <= 1e-6 and r.metrics["pulling_samples"] == 0


@pytest.mark.parametrize(("inclination", "azimuth", "friction"), [(15, 135, 0.3), (20, 45, 0.5), (25, 60, 0.6)])
def test_a_foot_that_rocked_on_a_side_of_its_rim_rests(inclination, azimuth, friction):
    """The slopes on which the foot rocked between two neighbouring rim points (each plastic impact on one lifted
    the other, the push kept it going: 9,930, 1,068 and 6,445 events a run, 6,696, 643 and 4,510 of them
    touchdowns, one every 0.7-10 ms) now rest: after two impacts each way about a side the samples go in time
    steps of the rim's complementarity until the event-driven modes can hold the foot again.  Measured 85, 79 and
    69 events (4, 4 and 10 touchdowns; the rest the edge's slip and stick in its first slide, as on the other
    slopes), none over the push's last 2.5 s, and no rim point over 1e-6 m in (9e-11 m at most).  The compliant
    foot on the same slopes: 12-14 events."""
    s = Scenario.from_settings(
        contact_model="rigid",
        **{"surface.inclination_deg": inclination, "surface.azimuth_deg": azimuth, "surface.friction": friction},
    )
    r = simulate(s)
    touchdowns = [e for e in r.events if e.kind in ("touchdown", "tip", "flat")]
    assert len(r.events) < 200 and len(touchdowns) < 30
    # The push's last 2.5 s (before: the edge's first slide and the second point's landing, a real impact: on
    # 25 deg at 60 deg it bounces the foot off for 13 ms, on 20 deg at 45 deg it comes at 2.93 s): on the surface
    # in every sample, not one contact event.
    start, end = r.metrics["push_end"] - 2.5, r.metrics["push_end"]
    assert (r.contacts[(r.t >= start) & (r.t <= end)] > 0).all()
    assert not [e for e in r.events if e.kind in ("touchdown", "tip", "flat", "lift-off") and start <= e.t <= end]
    assert r.final_contact_state.time_steps > 1000  # the rest in time steps (whole samples in 8 pieces)
    assert r.metrics["max_penetration"] <= 1e-6 and r.metrics["pulling_samples"] == 0


#: The envelope's unknown surface (campaigns/paper_envelope.toml), run 50 of its first 200 with rigid contact.
JAM = {
    "approach_speed": 0.010303,
    "surface.azimuth_deg": 23.59019,
    "surface.friction": 0.544439,
    "surface.inclination_deg": 5.67561,
    "surface.restitution": 0.463339,
    "surface.stiffness": 74446.674081,
}


@pytest.mark.parametrize(
    "settings",
    [
        {"surface.azimuth_deg": 45.0},  # bounced 8 times a step and sank 5 cm (too deep at 1.48 s)
        {"surface.azimuth_deg": 20.0, "surface.inclination_deg": 20.0},  # 390 rad/s at 0.687 s
        {"surface.azimuth_deg": 45.0, "surface.friction": 1.5},  # sliding with no consistent force: 1e40 m/s
    ],
)
def test_an_oblique_slope_keeps_the_rigid_run_physical(settings):
    """A slope oblique to the arm: the foot lands on its edge and slides across, near Painlevé's paradox.

    The sliding normal compliance ``n W (n − μ s)`` dips towards zero (to 8 % of ``n W n`` at 45°, the normal
    force to 135 N) or below it (−0.11: no sliding force keeps the point on the surface).  Whole RK4 steps had
    integrated that into 400 rad/s, momentum off by 1.6 %, a state of 1e40; and bounces without end inside one
    step had driven a foot 5 cm into the ground.  Now the steps near it go in pieces and a slide with no
    consistent force lets go: momentum balances to RK4's error, the rates stay the arm's, and no rim point goes
    deeper than the flat-and-tipped chatter's drift (a known limit, 0.13 mm measured).
    """
    s = Scenario.from_settings(contact_model="rigid", **settings)
    robot = Robot(s.params)
    r = simulate(s, robot=robot)
    P0, _ = robot.system_momentum(r.q[0], r.z[0])
    P, _ = robot.system_momentum(r.q, r.z)
    assert np.abs(P - P0 - r.contact_impulse).max() < 1e-5 * np.abs(r.contact_impulse).max()
    assert np.abs(r.joint_rates).max() < 2.0
    assert _rim_gaps(s, robot, r.q).min() > -2e-4


def test_a_slide_that_jammed_runs_to_its_end():
    """A jam before issue 26: the sliding compliance falls to 7e-4 of the frictionless one (0.626 s), the push
    grows without bound and the event-driven model has no consistent force (the run stopped with Painlevé's
    reason).  Now those steps are time steps of the rim's complementarity (Stewart–Trinkle / Anitescu–Potra),
    and the run ends: physical (momentum to the surface's impulse, the arm's rates), no pull, no penetration."""
    s = Scenario.from_settings(contact_model="rigid", **JAM)
    robot = Robot(s.params)
    r = simulate(s, robot=robot)
    assert r.t[-1] >= s.duration - 1e-3
    P0, _ = robot.system_momentum(r.q[0], r.z[0])
    P, _ = robot.system_momentum(r.q, r.z)
    assert np.abs(P - P0 - r.contact_impulse).max() < 1e-6 * np.abs(r.contact_impulse).max()
    assert np.abs(r.joint_rates).max() < 20.0
    assert r.metrics["pulling_samples"] == 0 and r.metrics["max_penetration"] <= 1e-6


def _mode(
    point=(0.0, 0.0, 0.0), rows=None, forces=None, active=(), anchor=(0.0, 0.0, 0.0), rotation=None, angular=None
):
    """A RIGID_MODE_LAYOUT vector: ``active`` lists the rows held (0-2 linear, 3-5 angular, 6-8 the stops).

    ``rows``, ``forces``, ``rotation`` and ``angular`` default to the identity (a stuck point, a level foot).
    """
    rows, forces, rotation, angular = (np.eye(3) if m is None else m for m in (rows, forces, rotation, angular))
    v, o = np.zeros(size(RIGID_MODE_LAYOUT)), offsets(RIGID_MODE_LAYOUT)
    v[o["point"] : o["point"] + 3] = point
    v[o["rows"] : o["rows"] + 9] = np.asarray(rows).ravel()
    v[o["forces"] : o["forces"] + 9] = np.asarray(forces).ravel()
    v[[o["active"] + i for i in active]] = 1.0
    v[o["anchor"] : o["anchor"] + 3] = anchor
    v[o["anchor_rotation"] : o["anchor_rotation"] + 9] = np.asarray(rotation).ravel()
    v[o["angular"] : o["angular"] + 9] = np.asarray(angular).ravel()
    return v


@pytest.fixture(scope="module")
def moving():
    """The paper's robot on a 10° slope, its arm out and every rate perturbed, under a mixed command."""
    s = Scenario.from_settings(contact_model="rigid", **{"surface.inclination_deg": 10.0})
    robot = Robot(s.params)
    q, z = s.initial_state(robot)
    q = q.copy()
    q[8] = 0.1
    z = z + 0.01 * np.random.default_rng(3).normal(size=9)
    return s, robot, q, z, np.array([0.1, -0.2, 0.05, 0.3, 2.0])


def test_flat_mode_is_the_papers_constrained_dynamics(moving):
    """The paper's 6-row constraint: the general masked solve equals ``constrained_dynamics`` of Eqs. (3)–(7)."""
    _, robot, q, z, u = moving
    pos, R3 = robot.ee_pose(q)
    anchor = pos + 1e-4
    x = np.concatenate([q, z, np.zeros(3)])
    xdot, wrench, stop_force = robot.function("rigid_derivative")(x, u, _mode(active=range(6), anchor=anchor))
    J = robot.ee_jacobian(q)
    twist = J @ z
    err = np.concatenate([pos - anchor, np.zeros(3)])
    a_ref = -2 * 50.0 * twist - 50.0**2 * err  # Baumgarte at ω_b = 50 rad/s
    zdot, lam = robot.constrained_dynamics(q, z, u, a_ref)
    assert np.allclose(xdot[10:19], zdot, rtol=1e-10, atol=1e-12)
    assert np.allclose(wrench, np.concatenate([R3 @ lam[:3], R3 @ lam[3:]]), rtol=1e-10, atol=1e-10)
    assert np.array_equal(stop_force, np.zeros(3))


def test_free_mode_is_the_forward_dynamics_and_rows_off_are_exactly_zero(moving):
    _, robot, q, z, u = moving
    x = np.concatenate([q, z, np.zeros(3)])
    xdot, wrench, stop_force = robot.function("rigid_derivative")(x, u, _mode())
    assert np.allclose(xdot[10:19], robot.forward_dynamics(q, z, u), rtol=1e-12, atol=1e-14)
    assert not wrench.any() and not stop_force.any()


def test_a_sliding_edge_pushes_mu_times_its_normal_against_the_slip(moving):
    """Coulomb: the tangential force of a sliding rim point is μ λn, opposite its slip, whatever the command."""
    s, robot, q, z, u = moving
    n, mu = s.surface.normal, s.surface.friction
    rim = rim_offsets(s.params)[2]
    pos, R3 = robot.ee_pose(q)
    slip = np.cross(n, [0.0, 1.0, 0.0])
    slip /= np.linalg.norm(slip)
    p = pos + R3 @ rim
    rows, forces = np.zeros((3, 3)), np.zeros((3, 3))
    rows[0], forces[0] = n, n - mu * slip
    mode = _mode(point=rim, rows=rows, forces=forces, active=[0], anchor=p - s.surface.gap(p) * n)
    x = np.concatenate([q, z, np.zeros(3)])
    xdot, wrench, _ = robot.function("rigid_derivative")(x, u, mode)
    fn = wrench[:3] @ n
    assert np.allclose(wrench[:3] - fn * n, -mu * fn * slip, rtol=1e-12, atol=1e-12)
    assert np.allclose(wrench[3:], np.cross(R3 @ rim, wrench[:3]), rtol=1e-12, atol=1e-12)  # applied at the rim
    # and the constraint holds: the point's normal acceleration is the Baumgarte law's
    J, Jb = robot.ee_jacobian(q), robot.ee_bias_acceleration(q, z)
    r = R3 @ rim
    twist, accel = J @ z, J @ xdot[10:19] + Jb
    omega = twist[3:]
    a_point = accel[:3] + np.cross(accel[3:], r) + np.cross(omega, np.cross(omega, r))
    v_point = twist[:3] + np.cross(omega, r)
    assert a_point @ n == pytest.approx(-2 * 50.0 * (v_point @ n) - 50.0**2 * s.surface.gap(p), rel=1e-9)
