"""The two-axis compliance's closed loop (``compliance.axes = 2``): the gimbal lays the foot flat, physics holds.

The gimbal's contact, controller and drivers are the paper's, derived again over the gimbal's model
(``derive/closed_loop.py``, functions ``*_axes2``) and compiled into their own library beside the paper's.
"""

from __future__ import annotations

import numpy as np
import pytest

from spacemanip import Robot
from spacemanip.config.scenario import Scenario
from spacemanip.model.layout import variant
from spacemanip.run.simulation import simulate

ACROSS = {"surface.inclination_deg": 15.0, "surface.azimuth_deg": 90.0}  # the slope falls across the arm's plane


def _sole_tilt_deg(result) -> np.ndarray:
    """Per sample, the angle (deg) between the sole's normal and the surface's, from the foot's pose."""
    robot = Robot(result.scenario.params)
    _, rotation = robot.ee_pose(result.q)
    cos = np.clip(rotation[:, :, 2] @ result.scenario.surface.normal, -1.0, 1.0)
    return np.degrees(np.arccos(cos))


def _end_of_push(result) -> int:
    """The last sample of the push phase (before the release ramps the force down)."""
    return int(np.flatnonzero(np.asarray(result.phase) == "push")[-1])


@pytest.fixture(scope="module")
def across_runs():
    """The flight settings on a 15° slope across the arm: with the paper's hinge, and with the gimbal."""
    runs = {axes: Scenario.flight(**{"compliance.axes": axes, **ACROSS}) for axes in (1, 2)}
    return {axes: simulate(scenario) for axes, scenario in runs.items()}  # each flies the flight preset's gains


def test_the_gimbal_lays_the_foot_flat_on_a_slope_across_the_arm(across_runs):
    """The roll hinge turns the sole onto the slope: under 1° from the surface at the end of the push.

    The paper's hinge turns about the arm's pitch axis only, so its sole stays on its edge, at the slope's 15°;
    the gimbal's roll ψ takes up the slope's whole 15° (its spring holds a little of it).
    """
    one, two = across_runs[1], across_runs[2]
    end_one, end_two = _end_of_push(one), _end_of_push(two)
    assert _sole_tilt_deg(one)[end_one] > 14.0
    assert _sole_tilt_deg(two)[end_two] < 1.0
    assert 13.0 < -np.degrees(two.q[end_two, two.variant.q_index("psi")]) < 16.0
    assert two.contacts[end_two] == 8  # every rim point on the ground: flat, not on an edge
    assert two.verdict.passed, two.verdict


def test_a_gimbal_run_changes_the_robots_momentum_by_the_surfaces_impulse(across_runs):
    """Only the surface pushes the robot (τ0 is a torque): P(t) − P(0) = ∫F dt, to RK4's accuracy, as for one axis.

    On the slope across the arm the roll hinge moves 15° and the foot lands rim point by rim point: every part of
    the gimbal's plant (its springs, dampers, the contact through its foot pose) is in the balance.
    """
    r = across_runs[2]
    robot = Robot(r.scenario.params)
    assert robot.nz == 10 and r.q.shape[1] == 11 and r.z.shape[1] == 10
    P0, _ = robot.system_momentum(r.q[0], r.z[0])
    scale = max(np.linalg.norm(r.contact_impulse[-1]), 1e-3)
    for i in range(0, len(r.t), 250):
        P, _ = robot.system_momentum(r.q[i], r.z[i])
        assert np.linalg.norm(P - P0 - r.contact_impulse[i]) <= 1e-6 * scale


@pytest.mark.parametrize(
    "surface",
    [{"surface.inclination_deg": 0.0}, {}, {"surface.inclination_deg": 20.0, "surface.azimuth_deg": 180.0}],
    ids=["level", "the paper's 10 deg along the arm", "20 deg along the arm, falling towards the base"],
)
def test_the_paper_case_with_the_gimbal_behaves_like_the_paper_hinge(surface):
    """Where the slope has no part across the arm, the roll hinge stays at rest: the same run, to rounding.

    By symmetry nothing turns the foot about its own x, so ψ stays at 0 (the spring's rest); the contact force
    and the verdict are the one-axis run's.  Tolerance: 1e-6 N on the force, a millionth of the 3 N push and far
    above the rounding of a model whose extra row is zero (measured: the runs agree to 1e-12 N).
    """
    one = simulate(Scenario.from_settings(**{"compliance.axes": 1, **surface}))
    two = simulate(Scenario.from_settings(**{"compliance.axes": 2, **surface}))
    assert two.verdict.passed == one.verdict.passed
    failed = [[e.name for e in r.verdict.entries if not e.passed] for r in (one, two)]
    assert failed[1] == failed[0]
    np.testing.assert_allclose(two.force, one.force, rtol=0.0, atol=1e-6)
    assert np.abs(two.q[:, two.variant.q_index("psi")]).max() < 1e-9


def test_every_part_of_the_closed_loop_takes_the_gimbal():
    """Every optional part of the closed loop is derived for the gimbal (the rigid model was the last): none
    refuses it, and the rigid contact model takes it."""
    assert all(dict(variant(2).parts).values()), variant(2).parts
    Scenario.from_settings(**{"compliance.axes": 2, "end_effector.sole_compliance": 0.0}, contact_model="rigid")


def test_the_python_controller_and_the_plant_alone_run_the_gimbal():
    """The Python path (``paper_control_axes2`` answering the driver) is the compiled loop's run to rounding, and
    the plant alone steps the gimbal's state [q (11), z (10), impulse (3)].

    Tolerance: 1e-9 of the force's largest magnitude, as tests/test_compiled_loop.py holds the one-axis paths (the
    same expression, evaluated in CasADi; measured here: 4e-16 N).
    """
    from spacemanip import paper_controller
    from spacemanip.hil.plant import plant

    scenario = Scenario.flight(**ACROSS)
    gains = scenario.gains
    compiled = simulate(scenario, gains=gains, duration=2.0)
    python = simulate(scenario, controller=paper_controller(gains), duration=2.0)
    np.testing.assert_allclose(python.force, compiled.force, rtol=0.0, atol=1e-9 * np.abs(compiled.force).max())
    alone = plant(scenario)
    alone.step(np.zeros(5))
    assert alone.x.shape == (compiled.variant.nx,) == (24,)


def test_gimbal_runs_in_simd_lanes_are_their_scalar_runs():
    """The gimbal's runs share SIMD lanes (``*_lanes_aligned_axes2``, ``lanes.c`` built with ``SM_AXES=2``), each
    its own :func:`simulate` run to rounding; a group of lanes holds one variant, so a mixed batch is split.

    The lanes compute the contact in every RK4 stage (exactly zero clear of the surface) where the scalar path
    skips it, as for one axis (tests/test_compiled_loop.py): 1e-7 of each signal bounds it (measured 1e-15).
    """
    from spacemanip.run.simulation import simulate_many
    from tests.test_compiled_loop import _assert_same_run

    gains = Scenario.flight().gains
    scenarios = [
        Scenario.flight(),
        Scenario.flight(**ACROSS),  # the roll hinge turns 15°
        Scenario.flight(**{"surface.stiffness": 1e5}),  # more substeps per sample than its neighbours
        Scenario.flight(push_duration=2.0),  # ends seconds before the others
        Scenario.from_settings(),  # the paper's hinge: a group of its own
    ]
    runs = simulate_many(scenarios, [gains] * len(scenarios))
    for run, s in zip(runs, scenarios):
        alone = simulate(s, gains)
        _assert_same_run(run, alone, rel=1e-7)
        assert run.verdict.passed == alone.verdict.passed
    judged = simulate_many(scenarios, [gains] * len(scenarios), series=False)
    assert {type(j).__name__ for j in judged} == {"Judged"}  # every run went to the lanes, none to simulate()


def test_a_saved_gimbal_run_loads_back_with_its_roll_and_replays(across_runs, tmp_path):
    """A gimbal run's series carry q's 11 and z's 10 columns (the variant's names), to the last bit, and replay."""
    import pyarrow.parquet as pq

    from spacemanip.outcome.results import Result
    from spacemanip.view.plots import dashboard_series
    from spacemanip.view.replay import scene_data

    r = across_runs[2]
    r.save(tmp_path / "run")
    header = pq.read_schema(tmp_path / "run" / "timeseries.parquet").names
    assert "psi" in header and "psi_dot" in header
    back = Result.load(tmp_path / "run")
    for name in ("q", "z", "commands", "force"):
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name), err_msg=name)
    assert back.verdict == r.verdict
    assert scene_data(back)["frames"]["foot"] == scene_data(r)["frames"]["foot"]
    assert "roll hinge ψ" in dashboard_series(back)["joints"]
