"""`spacemanip tune`: refusals, and a check of the default (designed) gains with its JSON report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from spacemanip.cli import main


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--spec", "gm_db=-3"], "--spec gm_db: must be > 0"),
        (["--spec", "bandwidth=3"], "--spec bandwidth: unknown"),
        (["--stiffness", "1e6:1e2"], "--stiffness: expected 0 < low <= high"),
        (["--stiffness", "soft"], "--stiffness 'soft': expected LOW:HIGH"),
        (["--restitution", "0.3,2"], "--restitution: each must be in (0, 1]"),
    ],
)
def test_bad_input_is_refused(args, message, tmp_path, capsys):
    out = tmp_path / "g.toml"
    assert main(["tune", *args, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_default_gains_pass_the_check_and_the_report_lets_anyone_recompute(tmp_path, capsys):
    report = tmp_path / "r.json"
    args = ["tune", "--check", "--stiffness", "1e3:1e5", "--spec", "stiffness_points=2", "--restitution", "0.3"]
    code = main([*args, "--json", str(report)])
    assert code == 0, capsys.readouterr().out
    data = json.loads(report.read_text())
    assert data["passed"] is True and data["hierarchy"]["attitude_below_force_over_10"]
    # The operating points push with every joint well inside its travel: no stop is near the linearization.
    assert data["travel_notes"] == []
    assert all(p["travel_left"]["linear_m"] > 0.01 and p["travel_left"]["rotary_deg"] > 2 for p in data["grid"])
    out = capsys.readouterr().out
    assert "the stops play no part in these loops" in out
    # The nonlinear verdict ran at each grid point, beside the margins, and passed there.
    assert "linear margins: PASS; nonlinear verdict: PASS" in out
    assert data["nonlinear_failures"] == []
    for point in data["grid"]:
        nl = point["nonlinear"]
        assert nl["passed"] is True and nl["failed"] == []
        assert nl["peak_force"] <= 1.3 * 3.0 and nl["settling_time"] <= 2.0 and nl["slip"] <= 1e-3
    for point in data["grid"]:
        for loop in ("force", "attitude"):
            entry = point[loop]
            assert {"gm_db", "pm_deg", "delay_margin_s"} <= set(entry)
            ol = entry["open_loop"]
            A, B, C, D = (np.array(ol[k]) for k in "ABCD")
            # Recompute the phase margin from the stored open loop.
            w = entry["crossover_rad_s"]
            z = np.exp(1j * w * ol["dt"])
            L = complex((C @ np.linalg.solve(z * np.eye(A.shape[0]) - A, B) + D)[0, 0])
            assert abs(L) == pytest.approx(1.0, abs=1e-2)
            assert 180.0 + np.degrees(np.angle(L)) == pytest.approx(entry["pm_deg"], abs=0.5)


def test_the_report_says_when_an_operating_point_is_within_a_stops_margin():
    from spacemanip.gain_design.synthesis import Design, GridPoint, Specs, travel_notes
    from spacemanip.run.control import load_gains

    near = GridPoint(1e6, 0.3, None, None, None, None, travel_left=(0.5, 0.004))  # 4 mm from the stroke's end
    far = GridPoint(1e2, 0.3, None, None, None, None, travel_left=(0.5, 0.1))
    d = Design(load_gains(), Specs(), [near, far], {}, {}, {}, [])
    (note,) = travel_notes(d)
    assert note.startswith("k = 1e+06 N/m, e = 0.3: the linear joint is 0.004 m from its stop")


def test_check_fails_when_the_nonlinear_verdict_fails_though_the_margins_hold(capsys):
    """On rock the linear loops keep their margins, but the foot's flat landing shocks past 1.3 F_d: exit 1."""
    args = ["tune", "--check", "--stiffness", "3e5:1e6", "--spec", "stiffness_points=2", "--restitution", "0.3"]
    assert main(args) == 1
    out = capsys.readouterr().out
    assert "linear margins: PASS; nonlinear verdict: FAIL" in out
    assert "nonlinear verdict at k = 1e+06 N/m, e = 0.3: no_shock" in out
    # and says why no gains can: the touchdown's elastic peak on rock, over fewer than three control periods
    assert "k = 1e+06 N/m, e = 0.3: no_shock: no gains can meet it" in out and "v√(k m) = 7.39 N" in out
