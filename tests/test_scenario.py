"""Scenario.paper and its overrides."""

from __future__ import annotations

import math

import pytest

from spacemanip.scenario import Scenario


def test_paper_defaults_and_attributes():
    s = Scenario.paper()
    assert s.surface.inclination == pytest.approx(math.radians(10.0))
    assert s.approach_speed == 0.01 and s.desired_force == 3.0
    assert s.surface.stiffness == 1e4 and s.contact_model == "compliant"
    assert (s.rates.force_sensor, s.rates.manipulator, s.rates.attitude) == (1000.0, 1000.0, 10.0)
    assert s.params.main_body.mass == 328.0


def test_dotted_overrides():
    s = Scenario.paper(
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
    s = Scenario.paper(f, push_duration=2.0)
    assert (s.desired_force, s.surface.stiffness, s.params.main_body.mass, s.push_duration) == (2.0, 1e3, 350.0, 2.0)


def test_top_level_api():
    import spacemanip

    assert spacemanip.Scenario is Scenario
    assert callable(spacemanip.simulate) and callable(spacemanip.load_gains)
