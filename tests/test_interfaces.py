"""What a user touches beyond the physics: named python-control loops, a template controller, quiet logs."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from spacemanip import Scenario, load_gains, simulate
from spacemanip.gain_design.loops import linear_loops, loop_frd, valid_band
from spacemanip.gain_design.synthesis import Specs, design
from spacemanip.run.control import Command, ForceHoldController


@pytest.fixture(scope="module")
def surface_1e4():
    return Scenario.from_settings(**{"surface.stiffness": 1e4, "surface.restitution": 0.3})


def test_linear_loops_are_named_python_control_systems_with_the_reports_margins(surface_1e4):
    s = surface_1e4
    loops = linear_loops(s)
    report = design(s, load_gains(), Specs(stiffness=(1e4, 1e4), stiffness_points=1, restitutions=(0.3,)), False)
    point = report.points[0]
    for name, expected in (("force", point.force), ("attitude", point.attitude)):
        L = loops[name]
        assert isinstance(L, ct.StateSpace) and L.isdtime()
        assert L.input_labels == [{"force": "w_n", "attitude": "tau0_y"}[name]]
        assert L.state_labels[:3] == ["x", "y", "z"] and "phi_dot" in L.state_labels
        gm, pm, _, _, wgc, _ = ct.stability_margins(loop_frd(L, valid_band(s, name)))
        assert 20 * np.log10(gm) == pytest.approx(expected.gm_db, abs=0.5)
        assert pm == pytest.approx(expected.pm_deg, abs=1.0)
        assert wgc == pytest.approx(expected.w_gain_crossover, rel=1e-3)
    # The closed force loop's step: the push settles on its command (the loop's integrator).
    step = ct.step_response(ct.feedback(loops["force"]), T=1.0)
    assert np.squeeze(step.outputs)[-1] == pytest.approx(1.0, abs=0.02)
    assert loops["force_plant"].output_labels == ["F_n"]


def test_the_template_controller_pushes_at_the_desired_force():
    r = simulate(Scenario.paper(), controller=ForceHoldController(), duration=3.0)
    assert r.metrics["touchdown_time"] == pytest.approx(0.5, abs=1e-3)
    assert np.mean(r.force[-500:, 0]) == pytest.approx(3.0, rel=0.02)


class Unlabelled(ForceHoldController):
    """The template, reporting no phase (``Command.phase`` left at its default)."""

    def update(self, t, m):
        return Command(super().update(t, m).u)


def test_a_controller_without_phases_is_measured_from_touchdown():
    r = simulate(Scenario.paper(), controller=Unlabelled(), duration=3.0)
    assert set(r.phase) == {""}
    assert r.metrics["push_start"] == pytest.approx(r.metrics["touchdown_time"], abs=1e-3)


def test_progress_bars_stay_out_of_logs(capsys):
    """Asked for progress with stderr not a terminal (a log, a pipe): nothing is written."""
    simulate(Scenario.paper(), duration=0.2, progress=True)
    simulate(Scenario.from_settings(contact_model="rigid"), duration=0.05, progress=True)
    assert capsys.readouterr().err == ""


def test_the_sensor_noise_is_seeded_white_and_gaussian_with_its_bias():
    """The C driver's counter-based generator: the same (seed, sample) the same numbers, the stated moments."""
    from spacemanip.config.scenario import Sensor
    from spacemanip.run.native import sensor_offset

    sensor = Sensor(force_noise=0.2, torque_noise=0.01, force_bias=(0.1, 0.0, -0.3), noise_seed=42)
    draws = np.array([sensor_offset(sensor, k) for k in range(20_000)])
    assert np.array_equal(draws[123], sensor_offset(sensor, 123))  # any order: a pure function of (seed, k)
    n = len(draws)
    assert np.allclose(draws.mean(axis=0), sensor.bias, atol=4 * sensor.std.max() / np.sqrt(n))
    assert np.allclose(draws.std(axis=0), sensor.std, rtol=0.03)
    lag = np.corrcoef(draws[:-1, 0], draws[1:, 0])[0, 1]
    assert abs(lag) < 4 / np.sqrt(n)  # white: no correlation from one sample to the next
    other = Sensor(force_noise=0.2, noise_seed=43)
    assert not np.allclose(sensor_offset(other, 5)[:3], sensor_offset(sensor, 5)[:3] - sensor.bias[:3])


def test_a_noisy_run_is_a_pure_function_of_its_seed_on_both_controller_paths():
    from spacemanip.run.control import paper_controller

    s = Scenario.from_settings(**{"sensor.force_noise": 0.02, "sensor.noise_seed": 9, "approach_angle_deg": 5.0})
    a, b = simulate(s), simulate(s, controller=paper_controller())
    assert np.max(np.abs(a.q - b.q)) <= 1e-9 * np.max(np.abs(a.q))
    again = simulate(s)
    assert np.array_equal(a.q, again.q)
    other = simulate(
        Scenario.from_settings(**{"sensor.force_noise": 0.02, "sensor.noise_seed": 10, "approach_angle_deg": 5.0})
    )
    assert not np.array_equal(a.q, other.q)
