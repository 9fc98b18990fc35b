"""The closed loop of Section 4: verdict, events, momentum bookkeeping, golden trajectory, API."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from spacemanip import Robot
from spacemanip.config.scenario import Scenario
from spacemanip.run.control import Command, load_gains
from spacemanip.run.simulation import SimulationDiverged, simulate

GOLDEN = Path(__file__).parent / "golden" / "paper_default.json"


@pytest.fixture(scope="module")
def paper_run():
    return simulate(Scenario.paper())


@pytest.mark.parametrize("stiffness", [1e3, 1e5])
def test_verdict_over_surface_stiffness(stiffness):
    r = simulate(Scenario.from_settings(**{"surface.stiffness": stiffness}))
    assert r.verdict.passed, r.verdict


def test_paper_case_verdict(paper_run):
    m = paper_run.metrics
    assert paper_run.verdict.passed, paper_run.verdict
    assert m["settling_time"] <= 2.0
    assert m["peak_force"] <= 1.3 * 3.0
    assert m["slip_distance"] <= 1e-3 and m["ground_give"] <= 1e-3
    assert m["max_attitude_error_deg"] <= 0.5
    assert m["steady_error"] < 0.01


def test_the_compliance_turns_the_foot_flat_onto_the_slope(paper_run):
    """The foot starts 10° off the slope and ends flat on it (within the spring's residual twist, < 1°)."""
    tilt = np.degrees(paper_run.ee_tilt)
    assert tilt[0] == pytest.approx(-10.0, abs=1e-6)
    pushing = paper_run.phase == "push"
    assert abs(tilt[pushing][-1]) < 1.0
    assert paper_run.metrics["flat_time"] is not None


def test_a_slope_across_the_arm_needs_the_friction_the_bound_says():
    """Across the arm's plane the push needs ``T = N tan β`` of friction whatever the law (``across_the_arm``).

    On rock tilted 10° across the arm, the tangential force while pushing is
    at least ``N tan 10°`` and within 2 % of it once the push has settled (the
    main body's attitude, held to 0.02°, lets the arm's root sway a little;
    3.0 % measured at the settling's end, 2 s after touchdown, 1.4 % from
    2.5 s on); with μ below tan β the foot slides, as the bound flags.
    """
    s = {"surface.azimuth_deg": 90.0, "surface.stiffness": 1e5}
    r = simulate(Scenario.from_settings(**s))
    pushing = (r.phase == "push") & (r.t > r.metrics["touchdown_time"] + 2.0)
    tangential = np.hypot(r.force[pushing, 1], r.force_lateral[pushing])
    ratio = r.metrics["friction_needed_across"]
    assert ratio == pytest.approx(np.tan(np.radians(10.0)), rel=1e-9)
    bound = ratio * r.force[pushing, 0]
    assert np.all(tangential >= 0.999 * bound) and np.all(tangential <= 1.035 * bound)
    settled = r.t[pushing] > r.metrics["touchdown_time"] + 2.5
    assert np.all(tangential[settled] <= 1.02 * bound[settled])
    assert r.verdict.passed and not r.metrics["infeasible"]
    slides = simulate(Scenario.from_settings(**s, **{"surface.friction": 0.9 * ratio}))
    assert slides.metrics["infeasible"] and slides.metrics["friction_short_across"]
    assert not slides.verdict["no_slip"].passed


def test_a_draw_short_of_the_friction_margin_is_infeasible_not_a_controller_failure():
    """μ = 1.05 tan β across the arm: above the static bound, inside the 10 % the push's dynamic peak needs."""
    s = {"surface.azimuth_deg": 90.0, "surface.inclination_deg": 15.0}
    needed = float(np.tan(np.radians(15.0)))
    for mu, infeasible in ((1.05 * needed, True), (1.15 * needed, False)):
        m = simulate(Scenario.from_settings(**s, **{"surface.friction": mu}), duration=0.05).metrics
        assert m["infeasible"] is infeasible and not m["friction_short_across"]


def test_touchdown_is_an_event_at_the_analytic_time():
    """5 mm at 1 cm/s with nothing pushing: touchdown at 0.5 s, whatever the sensor rate."""
    times = []
    for rate in (1000.0, 3000.0):
        r = simulate(Scenario.from_settings(**{"rates.force_sensor": rate}), duration=0.52)
        times.append([e.t for e in r.events if e.kind == "touchdown"][0])
    assert times[0] == pytest.approx(0.5, abs=1e-6)
    assert times[1] == pytest.approx(0.5, abs=1e-6)


def test_surface_impulse_equals_the_change_of_momentum(paper_run):
    """Only the surface pushes the robot (τ0 is a torque): P(t) − P(0) = ∫F dt, to RK4's accuracy."""
    robot = Robot(paper_run.scenario.params)
    P0, _ = robot.system_momentum(paper_run.q[0], paper_run.z[0])
    for i in range(0, len(paper_run.t), 500):
        P, _ = robot.system_momentum(paper_run.q[i], paper_run.z[i])
        impulse = paper_run.contact_impulse[i]
        assert np.linalg.norm(P - P0 - impulse) <= 1e-6 * max(np.linalg.norm(paper_run.contact_impulse[-1]), 1e-3)


def test_golden_trajectory(paper_run):
    """The default case against a stored run, every 0.25 s.

    Tolerances: 2e-3 N on the force and 2e-6 m on positions, about a thousand
    times the spread between compiled builds (FMA contraction) seen here, and
    far below anything a controller change would leave unchanged.
    """
    r = paper_run
    idx = np.searchsorted(r.t, np.arange(0.0, r.t[-1], 0.25))
    now = {
        "t": r.t[idx].tolist(),
        "force_normal": r.force[idx, 0].tolist(),
        "force_tangential": r.force[idx, 1].tolist(),
        "base_position": r.base_position[idx].tolist(),
        "ee_position": r.ee_position[idx].tolist(),
        "joints": r.joints[idx].tolist(),
    }
    if os.environ.get("SPACEMANIP_REGOLDEN") == "1":
        GOLDEN.write_text(json.dumps(now, indent=1) + "\n")
    gold = json.loads(GOLDEN.read_text())
    assert np.allclose(now["t"], gold["t"], atol=1e-12)
    np.testing.assert_allclose(now["force_normal"], gold["force_normal"], atol=2e-3)
    np.testing.assert_allclose(now["force_tangential"], gold["force_tangential"], atol=2e-3)
    np.testing.assert_allclose(now["base_position"], gold["base_position"], atol=2e-6)
    np.testing.assert_allclose(now["ee_position"], gold["ee_position"], atol=2e-6)
    np.testing.assert_allclose(now["joints"], gold["joints"], atol=2e-5)


def test_result_api(paper_run, tmp_path):
    r = paper_run
    assert r.force.shape == (len(r.t), 2) and r.base_attitude.shape == (len(r.t), 4)
    assert r.scenario.desired_force == 3.0 and r.scenario.push_duration == 5.0
    df = r.to_dataframe()
    assert {"force_normal", "x", "ee_z", "theta1", "phase"} <= set(df.columns)
    assert df.index.name == "t" and df.attrs["units"]["force_normal"] == "N" and df.attrs["units"]["t"] == "s"
    assert repr(r).startswith("Result(compliant, k = 1e+04 N/m, 7.5 s, 7501 samples")
    written = r.save(tmp_path / "run")
    names = {p.name for p in written}
    assert names == {"timeseries.parquet", "run.json", "force.png", "positions.png", "dashboard.png"}
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    assert record["scenario"]["surface"]["inclination_deg"] == pytest.approx(10.0)
    assert record["scenario"]["params"]["main_body"]["mass"] == 328.0
    assert "verdict" not in record["metrics"] and all(e["passed"] for e in record["verdict"])
    assert [e["name"] for e in record["verdict"]] == [e.name for e in r.verdict]
    # The saved scenario reproduces the run's scenario.
    again = Scenario.from_settings(
        **{
            "surface.stiffness": record["scenario"]["surface"]["stiffness"],
            "desired_force": record["scenario"]["desired_force"],
        }
    )
    assert again == r.scenario


def test_a_saved_result_loads_back_the_same(paper_run, tmp_path):
    """Time series to the last bit (17 digits), scenario, parameters, gains, metrics and events."""
    from spacemanip.outcome.results import Result

    r = paper_run
    r.save(tmp_path / "run")
    back = Result.load(tmp_path / "run")
    assert back.scenario == r.scenario and back.gains == r.gains
    for name in ("t", "q", "z", "commands", "force", "force_lateral", "ee_position", "ee_tilt", "slid", "stop_peak"):
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name), err_msg=name)
    for name in ("contacts", "slipping", "saturated", "phase"):
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name), err_msg=name)
    assert back.events == r.events
    assert back.metrics == r.metrics  # JSON keeps a float's every digit; infinities come back as floats
    assert back.verdict == r.verdict and back.verdict.passed and back.peak_force == r.peak_force


class ZeroController:
    """A user's controller: the protocol's smallest implementation (it commands nothing)."""

    rate = 500.0

    def reset(self, robot, scenario, q0):
        self.calls = 0

    def update(self, t, measurement):
        self.calls += 1
        return Command(u=np.zeros(5), phase="approach")


def test_a_user_controller_plugs_in():
    c = ZeroController()
    r = simulate(Scenario.paper(), controller=c, duration=0.2)
    assert c.calls == 100  # 0.2 s at 500 Hz
    assert np.all(r.commands == 0.0)
    # No torque, no force: the robot coasts at the approach speed.
    assert np.allclose(r.z[-1, 0:3], r.z[0, 0:3], atol=1e-12)


def test_unstable_gains_fail_the_verdict():
    """A force loop far past the Routh bound Ki < b (1 + Kp)/m oscillates between the actuator's limits."""
    gains = load_gains(**{"force.normal_ki": 5e4, "force.normal_damping": 0.0, "force.normal_kp": 0.0})
    r = simulate(Scenario.paper(), gains=gains, duration=3.0)
    assert not r.verdict.passed
    assert r.metrics["saturation_time"] > 0.5


class NaNController(ZeroController):
    def update(self, t, measurement):
        return Command(u=np.full(5, np.nan) if t > 0.1 else np.zeros(5))


def test_a_diverging_run_ends_in_a_clear_error():
    with pytest.raises(SimulationDiverged, match=r"controller command at t=0\.1\d* s is not 5 finite numbers"):
        simulate(Scenario.paper(), controller=NaNController(), duration=0.5)
