"""Scenario.paper (the paper's case) and Scenario.from_settings (any case)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spacemanip import Robot
from spacemanip.config.scenario import Scenario


def test_paper_defaults_and_attributes():
    s = Scenario.paper()
    assert s.surface.inclination == pytest.approx(math.radians(10.0))
    assert s.approach_speed == 0.01 and s.desired_force == 3.0
    assert s.surface.stiffness == 1e4 and s.contact_model == "compliant"
    assert (s.rates.force_sensor, s.rates.manipulator, s.rates.attitude) == (1000.0, 1000.0, 10.0)
    assert s.params.main_body.mass == 328.0


def test_dotted_overrides():
    s = Scenario.from_settings(
        **{
            "surface.stiffness": 1e5,
            "surface.friction": 0.3,
            "surface.inclination_deg": 5.0,
            "approach_speed": 0.02,
            "desired_force": 5.0,
            "push_duration": 3.0,
            "main_body.mass": 300.0,
        }
    )
    assert s.surface.stiffness == 1e5 and s.surface.tangential_stiffness == 1e5
    assert s.surface.friction == 0.3 and s.surface.inclination == pytest.approx(math.radians(5.0))
    assert (s.approach_speed, s.desired_force, s.push_duration) == (0.02, 5.0, 3.0)
    assert s.params.main_body.mass == 300.0


def test_config_file(tmp_path):
    f = tmp_path / "case.toml"
    f.write_text("desired_force = 2.0\n[surface]\nstiffness = 1e3\n[main_body]\nmass = 350.0\n")
    s = Scenario.from_settings(f, push_duration=2.0)
    assert (s.desired_force, s.surface.stiffness, s.params.main_body.mass, s.push_duration) == (2.0, 1e3, 350.0, 2.0)


def test_top_level_api():
    import spacemanip

    assert spacemanip.Scenario is Scenario
    assert callable(spacemanip.simulate) and callable(spacemanip.load_gains)


def test_an_approach_along_the_arm_brings_no_velocity_across_it():
    """Along the arm (the linear joint's axis) the main body arrives with nothing across the arm's plane."""
    s = Scenario.from_settings(approach_along="arm", **{"surface.azimuth_deg": 90.0})
    robot = Robot(s.params)
    _, z = s.initial_state(robot)
    arm = np.array(s.params.link2.joint_axis)  # the base starts level: base and inertial frames agree
    assert np.allclose(z[0:3], s.approach_speed * arm, atol=1e-15)
    assert z[0:3] @ np.array(s.params.link1.joint_axis) == 0.0  # across the arm's plane
    closing = s.approach_speed * np.cos(np.radians(10.0))
    assert s.duration == pytest.approx(s.initial_gap / closing + 7.0, rel=1e-12)
    normal = Scenario.from_settings(**{"surface.azimuth_deg": 90.0})
    assert np.allclose(normal.approach_velocity, -normal.approach_speed * normal.surface.normal, atol=1e-18)
    with pytest.raises(ValueError, match=r"approach_along: the approach runs 70\.0° off the surface's normal"):
        Scenario.from_settings(approach_along="arm", approach_angle_deg=60.0, approach_azimuth_deg=0.0)
