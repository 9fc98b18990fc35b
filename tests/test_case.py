"""One path from a case to its result: checked and assembled once (spacemanip.run.case), every consumer taking it."""

from __future__ import annotations

import numpy as np
import pytest

import spacemanip.run.case as case_module
from spacemanip import Case, Scenario, load_gains, prepare, simulate
from spacemanip.cli import main
from spacemanip.config.scenario import Scenario as ScenarioClass
from spacemanip.hil.plant import plant
from spacemanip.run.case import loop_inputs, plant_case


def _count(monkeypatch):
    """Count the initial state's and check_run's computations from here on."""
    counts = {"initial_state": 0, "check_run": 0}
    initial_state, check_run = ScenarioClass.initial_state, case_module.check_run

    def counted_initial_state(self, robot):
        counts["initial_state"] += 1
        return initial_state(self, robot)

    def counted_check_run(*args, **kwargs):
        counts["check_run"] += 1
        return check_run(*args, **kwargs)

    monkeypatch.setattr(ScenarioClass, "initial_state", counted_initial_state)
    monkeypatch.setattr(case_module, "check_run", counted_check_run)
    return counts


def test_a_cli_run_checks_its_case_and_computes_its_initial_state_once(monkeypatch, capsys):
    counts = _count(monkeypatch)
    assert main(["simulate", "--duration", "0.6", "--quiet"]) == 1  # touched down, the push not done
    assert counts == {"initial_state": 1, "check_run": 1}
    assert capsys.readouterr().out.startswith("verdict:")


def test_a_python_controller_run_computes_its_initial_state_once(monkeypatch):
    from spacemanip import paper_controller

    counts = _count(monkeypatch)
    simulate(controller=paper_controller(load_gains()), duration=0.2)
    assert counts == {"initial_state": 1, "check_run": 1}


def test_a_prepared_case_runs_as_the_scenario_does_bit_for_bit():
    s = Scenario.from_settings(**{"surface.stiffness": 1e5})
    case = prepare(s, duration=1.0)
    a, b = simulate(case), simulate(s, duration=1.0)
    for name in ("q", "z", "commands", "force", "slid", "contacts"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.metrics == b.metrics and a.verdict == b.verdict


def test_a_prepared_case_carries_its_own_gains_duration_robot_and_substeps():
    case = prepare(duration=0.5)
    with pytest.raises(TypeError, match=r"^duration, substeps: a prepared Case carries its own"):
        simulate(case, duration=1.0, substeps=2)
    with pytest.raises(TypeError, match="robot: a prepared Case carries its own"):
        plant(case, robot=case.robot)


def test_the_case_assembles_the_drivers_inputs_as_loop_inputs_does():
    s = Scenario.from_settings(**{"surface.stiffness": 1e6})
    case = prepare(s, duration=2.0)
    direct = loop_inputs(s, case.robot, load_gains(), 2.0)
    for a, b in zip(case.inputs().args(), direct.args()):
        np.testing.assert_array_equal(a, b)
    assert case.n_sub == 8 and case.n_samples == direct.n_samples == 2000
    stepped = case.inputs(stepped=True)
    assert (stepped.n_samples, stepped.per_ctrl) == (0, 1) and not stepped.control.any()


def test_the_plant_alone_has_no_horizon_to_size():
    """A plant stepped by its caller is not refused for a duration it never records (a whole run of it is)."""
    s = Scenario.from_settings(push_duration=1e5, **{"rates.force_sensor": 1e4, "rates.manipulator": 1e4})  # 400 GB
    with pytest.raises(ValueError, match=r"^duration: .* records .* GiB"):
        prepare(s)
    case = plant_case(s)
    assert isinstance(case, Case) and case.external and case.duration == 0.0
    p = plant(case)
    p.step(np.zeros(5))
    assert p.t == pytest.approx(1e-4)
