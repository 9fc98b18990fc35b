"""The compiled closed loop (issue: speed): its two paths, its specializations, batches and failures."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spacemanip import Robot, simulate_batch
from spacemanip.config.scenario import Scenario
from spacemanip.model.backend import load_function
from spacemanip.model.contact import surface_vector
from spacemanip.model.layout import NFRIC, SURFACE_LAYOUT, offsets
from spacemanip.run.control import load_gains, paper_controller
from spacemanip.run.simulation import SimulationDiverged, simulate

# Both paths run the same C plant; they differ in the controller's arithmetic (generated C vs numpy), a few
# ulps per sample that the stable loop does not amplify: 1e-9 of each signal's magnitude is far above that
# and far below anything physical (1e-9 of 3 N is a nanonewton).
REL = 1e-9


def _close(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference relative to the signal's largest magnitude (the lateral ones stay ~1e-20 by symmetry)."""
    return float(np.max(np.abs(a - b)) / np.max(np.abs(a)))


def _assert_same_run(a, b, rel=REL):
    for name in ("q", "z", "force", "commands", "ee_position", "contact_impulse"):
        assert _close(getattr(a, name), getattr(b, name)) < rel, name
    assert np.array_equal(a.phase, b.phase) and np.array_equal(a.contacts, b.contacts)
    assert [(e.kind, e.detail) for e in a.events] == [(e.kind, e.detail) for e in b.events]
    assert np.allclose([e.t for e in a.events], [e.t for e in b.events], rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "overrides",
    [
        {},  # the paper's case: one RK4 substep per 1 kHz sample
        {"surface.stiffness": 1e5},  # three substeps per sample
        {"rates.force_sensor": 2000.0},  # two sensor samples averaged per control sample
    ],
)
def test_the_compiled_and_the_python_controller_paths_give_the_same_trajectory(overrides):
    s = Scenario.from_settings(**overrides)
    gains = load_gains()
    compiled = simulate(s, gains)
    python = simulate(s, controller=paper_controller(gains))
    _assert_same_run(compiled, python)
    kinds = {e.kind for e in compiled.events}
    assert {"touchdown", "phase"} <= kinds
    assert compiled.verdict.passed


@pytest.mark.parametrize(
    ("overrides", "kinds"),
    [
        ({"push_duration": 60.0}, {"stroke exhausted"}),  # the stroke ends the push early
        ({"main_body.mass": 1e6}, {"stroke exhausted", "end stop"}),  # an immovable base drives d into its stop
    ],
)
def test_both_paths_agree_when_the_travel_runs_out(overrides, kinds):
    s = Scenario.from_settings(**overrides)
    compiled = simulate(s)
    python = simulate(s, controller=paper_controller())
    _assert_same_run(compiled, python)
    assert kinds <= {e.kind for e in compiled.events}
    assert compiled.metrics["push_end_reason"] == "stroke exhausted (linear joint)"


def test_the_aligned_specialization_is_the_general_model():
    """The functions specialized to the paper's geometry give the general functions' trajectory.

    A 1e-12 m offset of link 1's centre of mass takes the general path; it moves the trajectory by ~1e-12.
    """
    s = Scenario.paper()
    shifted = Scenario.from_settings(**{"link1.com": [1e-12, 0.0, 0.0]})
    assert Robot(s.params).aligned_geometry and not Robot(shifted.params).aligned_geometry
    _assert_same_run(simulate(s), simulate(shifted))


def test_a_batch_returns_each_scenarios_own_run_in_order():
    """Each run of a batch is its scenario's :func:`simulate` run, to rounding where it ran in SIMD lanes.

    The 3e4 N/m case needs two substeps per sample and runs alone; the others share a group of lanes.
    """
    stiffnesses = [1e3, 1e4, 3e4, 1e3]
    scenarios = [Scenario.from_settings(**{"surface.stiffness": k}) for k in stiffnesses]
    batch = simulate_batch(scenarios, workers=2)
    assert [r.scenario.surface.stiffness for r in batch] == stiffnesses
    for r, s in zip(batch, scenarios):
        _assert_same_run(r, simulate(s))
    assert np.array_equal(batch[0].q, batch[3].q)
    assert not np.allclose(batch[1].force, batch[2].force)


def test_a_batch_takes_one_gain_set_per_scenario_and_keeps_failures_in_place():
    s = Scenario.paper()
    good = load_gains()
    gains = [good, load_gains(**{"force.normal_kp": 2.0})]  # Kp ≥ 1: the force loop oscillates (issue 3)
    runs = simulate_batch([s, s], gains=gains, duration=2.0)
    assert runs[0].gains == good and runs[1].gains.normal_kp == 2.0
    with pytest.raises(ValueError, match="gains: 1 sets for 2 scenarios"):
        simulate_batch([s, s], gains=[good])
    soft = Scenario.from_settings(**{"surface.stiffness": 1.0, "approach_speed": 0.1})
    out = simulate_batch([s, soft], duration=1.0, errors="keep")
    assert out[0].t[-1] == pytest.approx(1.0) and isinstance(out[1], SimulationDiverged)
    with pytest.raises(SimulationDiverged, match="scenario 1: foot too deep"):
        simulate_batch([s, soft], duration=1.0)


def test_runs_in_simd_lanes_are_their_scalar_runs():
    """A group of lanes whose runs differ in length, surface, sensor noise and outcome: each is its own run.

    The lanes compute the contact in every RK4 stage (exactly zero clear of the surface) where the scalar
    path skips it, so they agree to rounding, with the same events; a run that sinks stops alone, with
    :func:`simulate`'s error; runs with three substeps per sample share a group; one with two sensor
    samples per control sample cannot run in lanes and runs on its own.  Measured: 1e-13 of each signal
    in most runs, 1e-8 in one whose foot lands again and again (e = 0.1, 27 events: each landing is
    located by a bisection that rounding can tip by one step); 1e-7 bounds that, far below anything physical.
    """
    from spacemanip.run.native import lanes
    from spacemanip.run.simulation import simulate_many

    scenarios = [
        Scenario.paper(),
        Scenario.from_settings(push_duration=2.0),  # ends 3 s earlier than its neighbours
        Scenario.from_settings(**{"surface.friction": 0.3, "surface.inclination_deg": 15.0}),
        Scenario.from_settings(**{"sensor.force_noise": 0.05, "sensor.noise_seed": 7}),
        Scenario.from_settings(**{"surface.stiffness": 1.0, "approach_speed": 0.1}),  # sinks 5 cm at ~0.6 s
        Scenario.from_settings(**{"surface.stiffness": 1e5}),  # three substeps per sample: a group of their own
        Scenario.from_settings(**{"surface.stiffness": 1e5, "surface.restitution": 0.8}),
        Scenario.from_settings(**{"rates.force_sensor": 2000.0}),  # two sensor samples per control sample: not a lane
        *[Scenario.from_settings(**{"surface.restitution": e}) for e in (0.1, 0.5, 0.9)],  # past one group of lanes
    ]
    assert len(scenarios) > lanes()
    gains = load_gains()
    runs = simulate_many(scenarios, [gains] * len(scenarios))
    for i, (run, s) in enumerate(zip(runs, scenarios)):
        if i == 4:
            assert isinstance(run, SimulationDiverged) and "foot too deep" in str(run)
            continue
        _assert_same_run(run, simulate(s, gains), rel=1e-7)


def test_the_compiled_path_stops_with_a_clear_error_when_the_foot_sinks():
    """At 10 cm/s onto 1 N/m the foot (≈2.4 kg) would sink v √(m/k) ≈ 15 cm: the run stops at 5 cm, naming when."""
    soft = Scenario.from_settings(**{"surface.stiffness": 1.0, "approach_speed": 0.1})
    with pytest.raises(SimulationDiverged, match=r"foot too deep into the surface at t=0\.6\d+ s \(0\.05"):
        simulate(soft, duration=3.0)


def test_a_full_event_log_is_grown_not_lost(monkeypatch):
    """With room for 2 events the driver stops, and the run is redone with more: the same events in the end."""
    import spacemanip.run.simulation as simulation

    s = Scenario.paper()
    normal, in_lanes = simulate(s), simulation.simulate_many([s], [load_gains()])[0]
    monkeypatch.setattr(simulation, "INITIAL_EVENTS", 2)
    small, small_in_lanes = simulate(s), simulation.simulate_many([s], [load_gains()])[0]
    assert len(normal.events) > 8
    assert [(e.t, e.kind, e.detail) for e in small.events] == [(e.t, e.kind, e.detail) for e in normal.events]
    assert [(e.t, e.kind, e.detail) for e in small_in_lanes.events] == [
        (e.t, e.kind, e.detail) for e in in_lanes.events
    ]


@pytest.mark.parametrize("aligned", [True, False])
def test_the_contact_is_skipped_only_where_no_rim_point_can_touch(aligned):
    """An RK4 stage computes the surface's forces only when the sole's centre is within its radius of the plane.

    Feet tilted at random are put just into (1 nm to 0.1 mm) and just out of the surface: touching, a stage's
    force is the contact update's (fresh contacts, at rest: normal springs only); clear, it is exactly zero.
    """
    robot = Robot(Scenario.paper().params)
    suffix = "_aligned" if aligned else ""
    derivative = load_function("closed_loop_derivative" + suffix, pinned={"p": robot.p})
    update = load_function("contact_update" + suffix, pinned={"p": robot.p})
    surface = surface_vector(Scenario.paper().surface, robot.params)
    offset = offsets(SURFACE_LAYOUT)["offset"]
    rng = np.random.default_rng(5)
    fric, u = np.zeros(NFRIC), np.zeros(5)
    for depth in (1e-9, 1e-6, 1e-4, -1e-9, -1e-6, -1e-4):
        for _ in range(5):
            q = robot.rest_configuration.copy()
            q[3:7] = Rotation.from_rotvec(rng.normal(scale=0.3, size=3)).as_quat(scalar_first=True)
            q[9] = rng.uniform(-0.5, 0.5)
            x = np.concatenate([q, np.zeros(12)])
            s = surface.copy()
            s[offset] = 0.0
            lowest = update(x, fric, s)[3].item()  # the lowest rim point's height over the plane through the origin
            s[offset] = lowest + depth
            _, wrench, _, gap, *_ = update(x, fric, s)
            force = derivative(x, fric, u, s)[0][19:22]
            assert gap.item() == pytest.approx(-depth, abs=1e-15)
            if depth > 0:
                assert np.linalg.norm(wrench[:3]) > 0
                # atol: a depth is a difference of heights ~0.5 m, good to ~1e-16 m; × 8 points × 1e4 N/m
                np.testing.assert_allclose(force, wrench[:3], rtol=1e-12, atol=1e-11)
            else:
                assert np.all(force == 0.0) and np.all(wrench == 0.0)


def test_finer_substeps_converge_on_the_same_run_and_coarser_ones_are_refused():
    """RK4's error falls as h⁴: a run at 4× the substeps agrees with the default one within the bench's bound.

    The bound is the accuracy ``make bench`` states for the default case against 10× finer substeps
    (1e-3 N on the force, 1e-6 m on the end effector); over the first 2 s (touchdown and the foot's turn onto
    the slope, where that error builds) the difference is well inside it.
    """
    from spacemanip import simulate
    from spacemanip.run.case import check_run

    s, robot = Scenario.paper(), Robot()
    n = check_run(s, 2.0, robot)
    coarse = simulate(s, duration=2.0, robot=robot)
    fine = simulate(s, duration=2.0, robot=robot, substeps=4 * n)
    assert np.abs(fine.force - coarse.force).max() < 1e-3
    assert np.abs(fine.q[:, :3] - coarse.q[:, :3]).max() < 1e-6
    with pytest.raises(ValueError, match="substeps: expected a whole number from the case's own"):
        simulate(s, duration=0.1, robot=robot, substeps=n - 1 if n > 1 else 0)
    with pytest.raises(ValueError, match="realtime: paces the paper's compiled controller only"):
        simulate(s, duration=0.1, robot=robot, controller=paper_controller(load_gains()), realtime=True)
