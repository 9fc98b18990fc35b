"""The joints' end stops: in the plant (compliant and rigid), in the controller, in the verdict (issue: hard stops).

Tolerances: free flight is integrated by DOP853 at rtol = atol = 1e-12 with
steps no longer than a tenth of a stop's contact (~20 ms), so the invariants
hold to a few 1e-11; 1e-9 (momentum) and 1e-8 (energy) leave a margin of 100.
The Hunt–Crossley restitution is exact for a constant effective mass; over an
impact of ~20 ms the arm's configuration (and so its inertia) changes by
well under 1 %, so 2 % holds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from spacemanip import Robot, load_params
from spacemanip.cli import main
from spacemanip.config.scenario import Scenario
from spacemanip.run.case import loop_inputs
from spacemanip.run.control import paper_controller
from spacemanip.run.native import Driver
from spacemanip.run.rigid_contact import rigid_vector
from spacemanip.run.simulation import simulate

# (joint, its coordinate in q, its rate in z, the parameter section, the actuator input in u or None)
JOINTS = [("rotary", 7, 7, "link1", 3), ("linear", 8, 3, "link2", 4), ("hinge", 9, 8, "compliance", None)]


def _free_flight(robot: Robot, q0, z0, u, t_end: float):
    """Integrate free flight under a constant ``u``; also ∫ the stops' dissipated power and the actuators' work.

    The stop force has a kink where a joint reaches an end: the integration
    stops there (an event on each end) and restarts, so no step straddles it.
    """

    nq, nz = robot.nq, robot.nz

    def rhs(_t, x):
        q, z = x[:nq], x[nq : nq + nz]
        _, _, power, _ = robot.end_stops(q, z)
        work = u[3] * z[7] + u[4] * z[3]  # τ1 θ̇1 + f2 ḋ
        return np.concatenate([robot.qdot(q, z), robot.forward_dynamics(q, z, u), [power, work]])

    def end(iq, limit):
        def crossing(_t, x):
            return x[iq] - limit

        crossing.terminal = True
        return crossing

    stops = robot.variant.joint_stops  # every joint's, a gimbal's roll hinge included
    ends = [
        end(iq, limit)
        for _, section, travel, iq, _ in stops
        for limit in getattr(robot.params, section).__dict__[travel]
    ]
    t, x = 0.0, np.concatenate([q0, z0, [0.0, 0.0]])
    ts, xs = [t], [x]
    while t < t_end:
        sol = solve_ivp(rhs, (t, t_end), x, method="DOP853", rtol=1e-12, atol=1e-12, max_step=2e-3, events=ends)
        assert sol.success, sol.message
        ts.extend(sol.t[1:])
        xs.extend(sol.y.T[1:])
        t, x = sol.t[-1], sol.y[:, -1]
        if sol.status == 1:  # at an end: step just past the kink's root before going on
            t_next = min(t + 1e-9, t_end)
            x = x + (t_next - t) * rhs(t, x)
            t = t_next
    return np.array(ts), np.array(xs)


def _travel(params, joint: str) -> tuple[float, float]:
    _, _, _, section, _ = next(j for j in JOINTS if j[0] == joint)
    return params.link2.stroke if joint == "linear" else getattr(params, section).angle_limits


def _start(robot: Robot, joint: str, offset: float, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """The rest configuration with ``joint`` ``offset`` inside its upper end, moving towards it at ``rate``."""
    _, iq, iz, _, _ = next(j for j in JOINTS if j[0] == joint)
    q = robot.rest_configuration.copy()
    q[iq] = _travel(robot.params, joint)[1] - offset
    z = np.zeros(9)
    z[0:3] = [0.02, -0.01, 0.005]  # the whole robot drifting, so that momentum is not trivially zero
    z[iz] = rate
    return q, z


@pytest.mark.parametrize("restitution", [0.5, 1.0])
def test_free_flight_into_the_stops_keeps_momentum_and_balances_energy(restitution):
    """A constant force and torque drive the linear and rotary joints into their upper stops, again and again.

    The stops are internal forces: P and H do not change.  Energy: what the
    actuators put in equals the change of kinetic and stored energy plus what
    the stops dissipate (nothing when they are elastic).
    """
    params = load_params(
        **{"compliance.damping": 0.0}, **{f"{s}.stop_restitution": restitution for s in ("link1", "link2")}
    )
    robot = Robot(params)
    q0, z0 = _start(robot, "linear", 0.01, 0.0)
    q0[7] = params.link1.angle_limits[1] - 0.02
    u = np.array([0.0, 0.0, 0.0, 0.5, 5.0])  # τ1, f2: both towards the upper ends
    _, x = _free_flight(robot, q0, z0, u, 1.0)
    depth = robot.end_stops(x[:, :10], x[:, 10:19])[3]
    assert depth[:, 0].max() > 0 and depth[:, 1].max() > 0  # both stops were reached
    P0, H0 = robot.system_momentum(q0, z0)
    P, H = robot.system_momentum(x[:, :10], x[:, 10:19])
    assert np.max(np.linalg.norm(P - P0, axis=1)) / np.linalg.norm(P0) < 1e-9
    assert np.max(np.linalg.norm(H - H0, axis=1)) / np.linalg.norm(H0) < 1e-9
    energy = robot.total_energy(x[:, :10], x[:, 10:19])
    dissipated, work = x[:, 19], x[:, 20]
    balance = energy - energy[0] - work + dissipated
    assert np.max(np.abs(balance)) < 1e-8 * np.max(np.abs(work))
    if restitution == 1.0:
        assert np.max(np.abs(dissipated)) == 0.0
    else:
        assert dissipated[-1] > 1e-3 * work[-1]  # the bumpers took a real share


def test_a_gimbals_roll_hinge_into_its_stop_keeps_momentum_and_balances_energy():
    """The two-axis compliance's foot rolls freely into its upper stop (restitution 0.5) in free flight, no damper else.

    The roll stop is internal: P and H do not change; the energy lost is what its Hunt–Crossley damping dissipated.
    """
    params = load_params(
        **{"compliance.axes": 2, "compliance.damping": 0.0, "roll.damping": 0.0, "roll.stiffness": 0.0},
        **{"roll.stop_restitution": 0.5},
    )
    robot = Robot(params)
    q0 = robot.rest_configuration.copy()
    roll = robot.variant.q_index("psi")
    q0[roll] = params.roll.angle_limits[1] - 0.01
    z0 = np.zeros(robot.nz)
    z0[0:3] = [0.02, -0.01, 0.005]
    z0[robot.variant.velocities.index("psi_dot")] = 0.5  # rad/s towards the upper end
    _, x = _free_flight(robot, q0, z0, np.zeros(5), 0.5)
    nq, nz = robot.nq, robot.nz
    depth = robot.end_stops(x[:, :nq], x[:, nq : nq + nz])[3]
    assert depth[:, -1].max() > 0  # the roll stop was reached
    P0, H0 = robot.system_momentum(q0, z0)
    P, H = robot.system_momentum(x[:, :nq], x[:, nq : nq + nz])
    assert np.max(np.linalg.norm(P - P0, axis=1)) / np.linalg.norm(P0) < 1e-9
    assert np.max(np.linalg.norm(H - H0, axis=1)) / np.linalg.norm(H0) < 1e-9
    energy = robot.total_energy(x[:, :nq], x[:, nq : nq + nz])
    dissipated = x[:, nq + nz]
    rolling = np.zeros(robot.nz)
    rolling[robot.variant.velocities.index("psi_dot")] = z0[robot.variant.velocities.index("psi_dot")]
    assert dissipated[-1] > 0.5 * robot.kinetic_energy(q0, rolling)  # e = 0.5 takes 3/4 of the roll's own
    assert np.max(np.abs(energy - energy[0] + dissipated)) < 1e-8 * energy[0]


@pytest.mark.parametrize("joint", ["rotary", "linear", "hinge"])
def test_a_joint_rebounds_from_its_stop_with_the_stops_restitution(joint):
    """At ``stop_speed`` into the stop, out at ``stop_restitution`` times that (Hunt–Crossley's exact β)."""
    params = load_params(**{"compliance.damping": 0.0, "compliance.stiffness": 0.0})
    robot = Robot(params)
    _, iq, iz, section, _ = next(j for j in JOINTS if j[0] == joint)
    stop = getattr(params, section)
    q0, z0 = _start(robot, joint, 1e-4, stop.stop_speed)

    def rhs(_t, x):
        return np.concatenate([robot.qdot(x[:10], x[10:19]), robot.forward_dynamics(x[:10], x[10:19], np.zeros(5))])

    limit = q0[iq] + 1e-4

    def at_the_end(_t, x):
        return x[iq] - limit

    # The rates as the joint reaches its end (upwards crossing) and leaves it again (downwards).
    sol = solve_ivp(
        rhs, (0.0, 0.1), np.concatenate([q0, z0]), method="DOP853", rtol=1e-11, atol=1e-13, events=at_the_end
    )
    assert len(sol.t_events[0]) >= 2, "the joint never came back out of its stop"
    v_in, v_out = sol.y_events[0][0][10 + iz], sol.y_events[0][1][10 + iz]
    assert -v_out / v_in == pytest.approx(stop.stop_restitution, rel=0.02)


def test_the_60s_push_ends_by_stroke_exhausted_inside_the_travel():
    """3 N for 60 s would move the base 16 m: the controller ends the push, every joint stays inside its travel."""
    s = Scenario.from_settings(push_duration=60.0)
    r = simulate(s)
    m, v = r.metrics, r.verdict
    exhausted = [e for e in r.events if e.kind == "stroke exhausted"]
    assert exhausted and exhausted[0].detail == "linear joint"
    assert not v["push_completed"].passed and v["within_travel"].passed and not v.passed
    assert m["push_end_reason"] == "stroke exhausted (linear joint)"
    p = s.params
    for (lo, hi), give, x in (
        (p.link1.angle_limits, p.link1.stop_give, r.q[:, 7]),
        (p.link2.stroke, p.link2.stop_give, r.q[:, 8]),
        (p.compliance.angle_limits, p.compliance.stop_give, r.q[:, 9]),
    ):
        assert lo - give <= x.min() and x.max() <= hi + give
    assert m["linear_travel_left"] > 0  # the controller stopped short of the stop, not the stop itself
    # The momentum prediction of the longest push: the controller ends a little earlier (its margin).
    push = exhausted[0].t - m["touchdown_time"]
    assert push == pytest.approx(s.longest_push, rel=0.1) and push < s.longest_push


def test_the_60s_push_with_rigid_contact_ends_the_same_way():
    s = Scenario.from_settings(contact_model="rigid", push_duration=60.0)
    r = simulate(s, duration=9.5)  # past the early end, the release and the retract's start
    m, v = r.metrics, r.verdict
    assert m["push_end_reason"] == "stroke exhausted (linear joint)"
    assert not v["push_completed"].passed and v["within_travel"].passed
    assert m["linear_travel_left"] > 0


def test_cli_exit_code_follows_the_verdict_and_warns_before_running(capsys):
    assert main(["simulate", "--set", "push_duration=60", "--quiet"]) == 1
    captured = capsys.readouterr()
    assert "exceeds the longest push the linear joint's stroke allows" in captured.err
    assert "push_completed                           FAIL" in captured.out


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("initial_extension=0.3", "initial_extension: must be within link2.stroke"),
        ("initial_extension=-0.01", "initial_extension: must be within link2.stroke"),
        ("compliance.rest_angle_deg=40", "compliance.rest_angle_deg: must be within compliance.angle_limits_deg"),
        ("link1.angle_limits_deg=[5, 40]", "link1.angle_limits_deg: must contain 0"),
        ("link1.angle_limits_deg=[-1, 1]", "travel.rotary_margin_deg: must be < half the joint's travel"),
        ("link2.stop_stiffness=0", "link2.stop_stiffness: must be > 0"),
        ("compliance.stop_restitution=1.5", "compliance.stop_restitution: must be in (0, 1]"),
        ("link1.stop_give_deg=-1", "link1.stop_give_deg: must be > 0"),
    ],
)
def test_a_run_that_cannot_start_inside_the_travel_is_refused(setting, message, capsys):
    assert main(["simulate", "--set", setting, "--quiet"]) == 2
    assert message in capsys.readouterr().err


def test_the_stops_hold_an_immovable_base_with_the_verdict_reading_them():
    """A base of 1e6 kg keeps coming at 1 cm/s: the stroke runs out at its lower end and the hold cannot stop it.

    The foot is then pinned between surface and base; the lower stop carries
    the load (its depth bounded by its stiffness), and the verdict says how far.
    """
    r = simulate(Scenario.from_settings(**{"main_body.mass": 1e6}))
    m = r.metrics
    assert any(e.kind == "end stop" and e.detail == "linear joint, lower end" for e in r.events)
    depth = m["linear_past_stop"]
    assert depth >= -r.q[:, 8].min() > 0  # the samples' deepest, or deeper between them
    assert r.verdict["within_travel"].passed == (depth <= r.scenario.params.link2.stop_give)


def test_a_python_controller_that_drives_into_the_stop_is_stopped_by_it():
    """A user controller that pushes the linear joint out at full force: the plant's stop holds it."""

    class Extend:
        rate = 1000.0

        def reset(self, robot, scenario, q0):
            pass

        def update(self, t, m):
            from spacemanip.run.control import Command

            return Command(np.array([0.0, 0.0, 0.0, 0.0, 20.0]), phase="push")

    s = Scenario.from_settings(initial_gap=1.0)  # the surface out of reach: the arm extends in free flight
    r = simulate(s, controller=Extend(), duration=1.0)
    hi, give = s.params.link2.stroke[1], s.params.link2.stop_give
    assert any(e.kind == "end stop" for e in r.events)
    assert r.q[:, 8].max() > hi  # into the stop ...
    assert r.stop_peak[1] < give  # ... and held there: 20 N on 1e5 N/m plus the impact
    assert r.verdict["within_travel"].passed


# ------------------------------------------------------------------ the rigid model's stops
@pytest.fixture(scope="module")
def far_case():
    """The rigid model with the surface 100 m away: free flight with impulsive stops."""
    s = Scenario.from_settings(contact_model="rigid", **{"surface.height": -100.0})
    return s, Robot(s.params)


def _rigid_plant(s: Scenario, robot: Robot, q0, z0) -> Driver:
    """The compiled rigid plant started at (q0, z0), stepped by :meth:`Driver.plant_step`."""
    case = loop_inputs(s, robot, None, duration=1.0)
    args = list(case.args())
    args[4] = np.concatenate([q0, z0, np.zeros(3)])  # x0
    return Driver(*args, external=True, aligned=robot.aligned_geometry, rigid=rigid_vector(robot, 0.5))


def test_rigid_stop_impact_reverses_the_joint_with_restitution_and_keeps_momentum(far_case):
    s, robot = far_case
    q0, z0 = _start(robot, "linear", 0.002, 0.05)
    plant = _rigid_plant(s, robot, q0, z0)
    P0, H0 = robot.system_momentum(q0, z0)
    rates = []
    for _ in range(100):
        plant.plant_step(np.zeros(5))
        x = np.array(plant.sim.x)
        rates.append(x[13])
        P, H = robot.system_momentum(x[:10], x[10:19])
        assert np.linalg.norm(P - P0) / np.linalg.norm(P0) < 1e-9
        assert np.linalg.norm(H - H0) / np.linalg.norm(H0) < 1e-9
    hits = [(t, kind, detail) for t, kind, detail in plant.events if kind == "end stop"]
    assert len(hits) == 1 and hits[0][2] == 2 * 1 + 1 + 256  # the linear joint's upper end, bounced (BOUNCED)
    assert hits[0][0] == pytest.approx(0.002 / 0.05, rel=0.02)  # free flight: ḋ stays ≈ constant before it
    e = robot.params.link2.stop_restitution
    v_in = robot.params.link2.stop_speed
    assert min(rates) == pytest.approx(-e * v_in, rel=0.01)  # reversed by the impulse, exactly e up to the drift
    assert x[8] <= robot.params.link2.stroke[1]


def test_rigid_stop_holds_a_driven_joint_and_lets_it_go_when_the_drive_reverses(far_case):
    s, robot = far_case
    q0, z0 = _start(robot, "linear", 1e-6, 0.0)  # 5 N over 1 µm: it arrives at 1.7 mm/s, a plastic impact
    plant = _rigid_plant(s, robot, q0, z0)
    hi = robot.params.link2.stroke[1]
    for k in range(300):
        plant.plant_step(np.array([0, 0, 0, 0, 5.0 if k < 200 else -5.0]))
        x = np.array(plant.sim.x)
        if 20 < k < 200:
            assert tuple(plant.sim.contact.held) == (0, 1, 0)  # held (a slow, plastic impact)
            assert abs(x[8] - hi) < 1e-9 and abs(x[13]) < 1e-6
    assert [kind for _, kind, _ in plant.events] == ["end stop", "end stop left"]
    assert plant.events[1][0] == pytest.approx(0.2, abs=2e-3)
    assert tuple(plant.sim.contact.held) == (0, 0, 0) and x[8] < hi


def test_longest_push_follows_the_momentum_balance():
    """Analytic limit: a base that does not approach (v_a → 0) extends d by F t² cos α / (2 m_b) under the push."""
    s = Scenario.from_settings(approach_speed=1e-9, release_duration=1e-6)
    p = s.params
    m_b = p.main_body.mass + p.link1.mass
    room = p.link2.stroke[1] - s.initial_extension
    expected = math.sqrt(2 * m_b * room / (s.desired_force * math.cos(s.surface.inclination)))
    assert s.longest_push == pytest.approx(expected, rel=1e-4)
    assert (
        Scenario.from_settings(approach_speed=0.1).longest_push == 0.0
    )  # the approach alone overruns the stroke's start


def test_python_controller_and_rigid_controller_share_the_travel_logic():
    """PaperController ends a push the same way on its own (the rigid loop's controller)."""
    ctrl = paper_controller()
    s = Scenario.from_settings(push_duration=60.0)
    r = simulate(s, controller=ctrl)
    assert ctrl.exhausted == "linear" and ctrl.push_length < s.push_duration
    assert r.metrics["push_end_reason"] == "stroke exhausted (linear joint)"
