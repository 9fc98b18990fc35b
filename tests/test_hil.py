"""The plant outside Python (issue: Section 5 hardware simulation): the plant API, the simulator table, C alone."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from spacemanip import Scenario, simulate
from spacemanip.backend import compiler
from spacemanip.hil import plant
from spacemanip.hil.build import build_plant, write_case
from spacemanip.native import DriverError

ROOT = Path(__file__).resolve().parent.parent


def _drive(scenario, result, feed=None):
    """The full plant driven by ``result``'s commands; with ``feed``, also the table fed ``feed(readings, k)``."""
    full = plant(scenario)
    xs, readings = [full.x], [full.reading]
    for k in range(len(result.t) - 1):
        full.step(result.commands[k + 1])  # a sample's record holds the command applied up to it
        xs.append(full.x)
        readings.append(full.reading)
    xs, readings = np.array(xs), np.array(readings)
    if feed is None:
        return xs, None
    table = plant(scenario, mode="table")
    table_xs = [table.x]
    for k in range(len(result.t) - 1):
        table.step(result.commands[k + 1], feed(readings, k))
        table_xs.append(table.x)
    return xs, np.array(table_xs)


def test_the_plant_driven_by_the_commands_of_a_run_is_that_run():
    """The plant API runs the simulation's own C: driven by a run's commands, it gives the run's state exactly."""
    s = Scenario.paper()
    r = simulate(s)
    xs, _ = _drive(s, r)
    assert np.array_equal(xs[:, :10], r.q) and np.array_equal(xs[:, 10:19], r.z)


def test_the_simulator_table_fed_the_sensor_reproduces_the_base_trajectory():
    """The table, fed the force sensor's readings of a full run (trapezoidal hold over each period) and its
    commands, moves the main body as the full run did.

    The difference is the hold's: measured 1.7e-5 m and 2.4e-5 (quaternion) at 1 kHz over the 7.5 s case,
    2.2e-6 m at 2 kHz; a second-order hold's error falls ~4× per halving, so the bound at 2 kHz is a third of
    1 kHz's (a model error would not fall).
    """

    def trapezoid(readings, k):
        return 0.5 * (readings[k] + readings[k + 1])

    errors = []
    for rate in (1000.0, 2000.0):
        s = Scenario.paper(**{"rates.force_sensor": rate})
        full, table = _drive(s, simulate(s), trapezoid)
        errors.append(np.abs(table[:, :3] - full[:, :3]).max())
        assert np.abs(table[:, 3:7] - full[:, 3:7]).max() < 5e-5
        assert np.abs(table[:, 10:13] - full[:, 10:13]).max() < 2e-5  # m/s
    assert errors[0] < 3e-5 and errors[1] < errors[0] / 3


def test_the_plant_refuses_a_wrong_mode_or_input():
    with pytest.raises(ValueError, match="mode"):
        plant(mode="hardware")
    with pytest.raises(TypeError, match="reading"):
        plant().step(np.zeros(5), np.zeros(6))
    with pytest.raises(TypeError, match="reading"):
        plant(mode="table").step(np.zeros(5))
    with pytest.raises(DriverError, match="command"):
        plant().step(np.array([0.0, 0.0, 0.0, np.nan, 0.0]))


@pytest.mark.skipif(compiler() is None, reason="needs a C compiler")
def test_the_paper_case_from_c_alone_is_simulates(tmp_path):
    """examples/paper_case: the static plant library and the generated controller, no Python; its force and
    positions are simulate()'s to round-off (1e-9 N and m asked; ~1e-12 N seen)."""
    static, _ = build_plant(tmp_path / "plant")
    write_case(tmp_path / "case.txt")
    exe = tmp_path / "paper_case"
    cc = compiler()
    main = ROOT / "examples" / "paper_case" / "main.c"
    subprocess.run([cc, "-O2", f"-I{tmp_path / 'plant'}", str(main), str(static), "-lm", "-o", str(exe)], check=True)
    subprocess.run([str(exe), str(tmp_path / "case.txt"), str(tmp_path / "out.csv")], check=True)
    d = np.loadtxt(tmp_path / "out.csv", delimiter=",", skiprows=1)
    r = simulate(Scenario.paper())
    push = d[:, 1:4] @ r.scenario.surface.frame.T * np.array([-1.0, -1.0, 1.0])
    assert np.array_equal(d[:, 0], r.t)
    assert np.abs(np.stack([push[:, 2], push[:, 0]], axis=1) - r.force).max() < 1e-9
    assert np.abs(d[:, 4:7] - r.base_position).max() < 1e-9
    assert np.abs(d[:, 7:10] - r.ee_position).max() < 1e-9
