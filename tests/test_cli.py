"""The command line: refusals before anything runs, and a short run that writes its files."""

from __future__ import annotations

import pytest

from spacemanip.cli import main, parse_assignment


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "surface.wetness=1"], "surface.wetness: unknown key"),
        (["--set", "colour=blue"], "colour: unknown key"),
        (["--set", "surface.inclination_deg=95"], "surface.inclination_deg: must be within ±30°"),
        (["--set", "desired_force=-3"], "desired_force: must be > 0, got -3"),
        (["--set", "desired_force=50"], "desired_force: must be <= link2.force_limit"),
        (["--set", "main_body.mass=-1"], "main_body.mass: must be > 0"),
        (["--set", "contact_model=magnetic"], "contact_model: must be one of"),
        (["--set", "surface.friction=nan"], "surface.friction: must be finite"),
        (["--set", "rates.attitude=300"], "rates.manipulator: must be a whole multiple of rates.attitude"),
        (["--set", "novalue"], "expected key=value"),
        (["--preset", "flight", "--set", "contact_model=rigid"], "end_effector.sole_compliance: must be 0 with"),
        (["--set", "compliance.axes=3"], "compliance.axes: expected a whole number in [1, 2], got 3"),
        (["--preset", "flight", "--config", "c.toml"], "--config with --preset flight"),
    ],
)
def test_bad_input_is_refused_before_anything_runs(args, message, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["simulate", *args, "--out", str(out)])
    assert code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_bad_config_file_is_refused(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("desired_force = 3.0\n[surface]\nstiffness = -5.0\n")
    assert main(["simulate", "--config", str(cfg)]) == 2
    assert "surface.stiffness: must be > 0, got -5.0" in capsys.readouterr().err


def test_a_short_run_prints_metrics_and_writes_files(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["simulate", "--set", "surface.stiffness=1e3", "--duration", "0.6", "--out", str(out), "--quiet"])
    text = capsys.readouterr().out
    assert code == 1  # 0.6 s: touched down but the push is not done, so the verdict cannot pass
    assert "touchdown_time" in text and "verdict:" in text
    files = {"timeseries.parquet", "run.json", "force.png", "positions.png", "dashboard.png"}
    assert {p.name for p in out.iterdir()} == files


def test_the_flight_preset_runs_its_settings_with_its_gains(tmp_path):
    """--preset flight: data/flight.toml over the paper's case, flown with the gains it names (flight_gains.toml)."""
    import json

    out = tmp_path / "run"
    assert main(["simulate", "--preset", "flight", "--duration", "0.6", "--out", str(out), "--quiet"]) == 1
    record = json.loads((out / "run.json").read_text())
    assert record["scenario"]["approach_along"] == "arm" and record["scenario"]["push_rise"] == 1.5
    assert record["gains"]["force"]["tangential_ki"] == 0.0


def test_values_are_read_as_toml():
    assert parse_assignment("surface.stiffness=1e5") == ("surface.stiffness", 1e5)
    assert parse_assignment("contact_model=rigid") == ("contact_model", "rigid")
    assert parse_assignment("link1.joint_axis=[0, 1, 0]") == ("link1.joint_axis", [0, 1, 0])
