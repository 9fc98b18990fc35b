"""The machine's own limits: a run's time budget from the compiled loop's cost measured here, not a constant."""

from __future__ import annotations

import json

import pytest

from spacemanip.config.robot import Robot
from spacemanip.config.scenario import Scenario
from spacemanip.model import machine
from spacemanip.model.machine import measured
from spacemanip.run import case


def test_the_step_cost_is_measured_once_per_library_and_read_back(tmp_path, monkeypatch):
    monkeypatch.setattr(machine, "cache_dir", lambda: tmp_path)  # the library stays the one in use
    calls = []

    def measure():
        calls.append(1)
        return 2.5e-6

    assert measured.__wrapped__("probe", measure) == 2.5e-6  # past the process's own cache: the file's
    assert measured.__wrapped__("probe", measure) == 2.5e-6
    assert len(calls) == 1  # the second read it back
    (saved,) = (tmp_path / "machine").glob("*.json")
    assert json.loads(saved.read_text()) == {"probe": 2.5e-6}
    saved.write_text("not json")  # a torn file is measured again, not trusted
    assert measured.__wrapped__("probe", measure) == 2.5e-6 and len(calls) == 2


def test_the_measured_cost_is_the_compiled_loops_and_its_order_of_magnitude():
    cost = case.substep_seconds()
    assert 1e-8 < cost < 1e-4  # a substep of a 22-state RK4 with its contact update: microseconds
    assert case.substep_seconds() == cost  # measured once


def test_the_refusal_states_the_cost_it_was_predicted_with(monkeypatch):
    scenario, robot = Scenario.paper(), Robot()
    assert case.check_run(scenario, scenario.duration, robot) == 1
    monkeypatch.setattr(case, "substep_seconds", lambda: 1.0)  # a machine a million times slower
    with pytest.raises(ValueError, match=r"would take ~7\.5e\+03 s at 1e\+06 µs a substep, measured on this machine"):
        case.check_run(scenario, scenario.duration, robot)
