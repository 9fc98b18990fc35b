"""spacemanip design: the requirement's checks, the certificate's arithmetic, and small designs end to end.

The end-to-end designs are small on purpose (a few candidates over a few draws, a two-surface linear grid) and
on a robot nobody tuned by hand: a main body a third as heavy as the paper's.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import beta, binomtest

from spacemanip.gain_design.certificate import certificate, clopper_pearson_lower, strict_passed
from spacemanip.gain_design.physical_limits import impact, impact_stiffness_limit, touchdown_mass
from spacemanip.gain_design.requirement import load_requirement

pytest.importorskip("cma")

ENVELOPE = """
[campaign]
runs = 8
seed = 11

[base]
"main_body.mass" = 109.3
push_duration = 3.0

[dispersions]
"surface.stiffness" = { dist = "loguniform", low = 1e3, high = 1e5 }
"surface.friction" = { dist = "uniform", low = 0.5, high = 0.8 }

[design]
budget = 6
design_runs = 6
validation_runs = 12
seed = 5

[design.space]
"compliance.damping" = { low = 0.3, high = 2.0 }
"end_effector.sole_compliance" = { low = 0.0, high = 1e-3 }
"""
SPECS = {"items": {"stiffness_points": 2}, "restitutions": (0.3,)}


def _envelope(tmp_path: Path, text: str = ENVELOPE) -> Path:
    path = tmp_path / "light.toml"
    path.write_text(text, encoding="utf-8")
    return path


# ---------------------------------------------------------------- the certificate's arithmetic
@pytest.mark.parametrize(("k", "n"), [(0, 10), (7, 10), (10, 10), (4965, 5000), (2000, 2000), (993, 1000)])
def test_lower_bound_is_scipys_one_sided_clopper_pearson(k, n):
    ours = clopper_pearson_lower(k, n)
    scipy_ci = binomtest(k, n, alternative="greater").proportion_ci(confidence_level=0.95, method="exact")
    assert ours == scipy_ci.low
    closed = 0.0 if k == 0 else beta.ppf(0.05, k, n - k + 1)  # the one-sided bound's Beta quantile
    assert math.isclose(ours, closed, rel_tol=1e-9, abs_tol=1e-12)
    assert ours <= k / n


def test_certificate_counts_the_feasible_draws_and_the_80_percent_limits():
    rows = pd.DataFrame(
        {
            "passed": [True, True, True, False, True, False],
            "infeasible": [False, False, False, False, True, True],
            "failure": ["", "", "", "no_shock", "", "no_slip"],
            "desired_force": [3.0] * 6,
            "peak_force": [3.0, 3.5, 3.0, 4.2, 3.0, 3.0],  # 3.5 N passes 3.9 N, not 0.8 × 3.9 = 3.12 N
            "settling_time": [1.0, 1.0, 1.7, 1.0, 1.0, 1.0],  # 1.7 s passes 2 s, not 1.6 s
            "slip_distance": [0.0, 0.0, 0.0, 0.0, 0.0, 2e-3],
            "max_attitude_error_deg": [0.1] * 6,
            "verdict.no_shock": [True, True, True, False, True, True],
            "verdict.settles": [True] * 6,
        }
    )
    c = certificate(rows)
    assert (c["draws"], c["infeasible"], c["feasible"], c["passed"]) == (6, 2, 4, 3)
    assert c["lower_bound"] == binomtest(3, 4, alternative="greater").proportion_ci(method="exact").low
    assert list(strict_passed(rows)) == [True, False, False, False, True, False]
    assert c["strict_passed"] == 1


# ---------------------------------------------------------------- physical bounds
def test_impact_bound_is_the_elastic_peak_and_its_stiffness_limit():
    from spacemanip import Scenario

    s = Scenario.paper()
    k = impact_stiffness_limit(s)
    at = impact(s, k)
    assert math.isclose(at["peak"], at["limit"], rel_tol=1e-9)  # the limit is where the estimate meets no_shock's
    assert impact(s, 10 * k)["peak"] > at["limit"] > impact(s, k / 10)["peak"]
    m = touchdown_mass(s)
    assert 0 < m < s.params.link2.mass + s.params.end_effector.mass + s.params.link1.mass + s.params.main_body.mass
    padded = Scenario.from_settings(**{"end_effector.sole_compliance": 7e-4})
    assert impact_stiffness_limit(padded) == math.inf  # 1.4e3 N/m in series keeps any ground under the limit


# ---------------------------------------------------------------- refusals before anything runs
@pytest.mark.parametrize(
    ("space", "words"),
    [
        ('"force.no_such_gain" = { low = 0.0, high = 1.0 }', ["design.space.force.no_such_gain", "not a setting"]),
        ('"force.normal_kp" = { low = 0.0, high = 200.0 }', ["design.space.force.normal_kp", "high 200", "[0, 100]"]),
        ('"surface.friction" = { low = 0.3, high = 0.6 }', ["surface.friction", "disperses", "nominal = true"]),
        ('"compliance.axes" = { low = 1, high = 2 }', ["compliance.axes", "values"]),
        ('"compliance.axes" = { values = [1, 3] }', ["compliance.axes", "3"]),
        ('"push_rise" = { low = 0.0, high = 6.0 }', ["push_rise", "6.0", "push_duration"]),
    ],
)
def test_bad_design_space_is_refused_in_one_line(tmp_path, space, words):
    text = ENVELOPE.split("[design.space]")[0] + "[design.space]\n" + space + "\n"
    with pytest.raises(ValueError) as err:
        load_requirement(_envelope(tmp_path, text), specs=SPECS)
    message = str(err.value)
    assert "\n" not in message
    for w in words:
        assert w in message, message


def test_the_command_refuses_a_bad_key_before_it_writes_anything(tmp_path, capsys):
    from spacemanip.cli import main

    text = ENVELOPE.split("[design.space]")[0] + '[design.space]\n"hold.nothing" = { low = 0.0, high = 1.0 }\n'
    out = tmp_path / "never"
    assert main(["design", str(_envelope(tmp_path, text)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "design.space.hold.nothing: not a setting" in err
    assert not out.exists()


def test_an_impossible_requirement_names_the_entry_and_the_bound_and_exits_1(tmp_path, capsys):
    from spacemanip.cli import main

    out = tmp_path / "five_seconds"
    code = main(["design", str(_envelope(tmp_path)), "--set", "push_duration=5.0", "--out", str(out), "--quiet"])
    assert code == 1
    err = capsys.readouterr().err
    assert "push_completed: the push lasts 5 s but the linear joint's stroke allows at most 3.31 s" in err
    report = (out / "report" / "report.md").read_text(encoding="utf-8")
    assert "IMPOSSIBLE" in report and "push_completed" in report and "recoil" in report
    assert not (out / "candidates").exists()  # nothing flown


# ---------------------------------------------------------------- small designs end to end
def _design(tmp_path: Path, name: str):
    from spacemanip.gain_design.search import design_configuration

    req = load_requirement(_envelope(tmp_path), specs=SPECS)
    return design_configuration(req, tmp_path / name, workers=1, quiet=True)


def _ledger(folder: Path) -> dict:
    doc = json.loads((folder / "design.json").read_text(encoding="utf-8"))
    return {k: doc[k] for k in ("candidates", "best_so_far", "chosen", "certificate", "configuration")}


@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("design")
    result = _design(tmp, "a")
    from spacemanip.gain_design.design_report import write_design

    return tmp, result, write_design(result)


def test_small_design_on_a_light_robot_writes_a_loadable_certified_configuration(designed):
    from spacemanip import Scenario, load_gains, simulate

    _tmp, result, report = designed
    folder = result.folder
    assert result.best.scores is not None and result.best.linear["passed"]
    for c in result.candidates:  # every candidate flown met the linear margins on every grid surface
        assert (c.scores is not None) == c.linear["passed"]
    rows = pd.read_parquet(folder / "validation" / "results" / "runs.parquet")
    assert result.certificate == certificate(rows)
    n, k = result.certificate["feasible"], result.certificate["passed"]
    assert result.certificate["lower_bound"] == binomtest(k, n, alternative="greater").proportion_ci().low
    # the validation sample is its own: another seed, no draw of the design sample among its draws
    design_rows = pd.read_parquet(folder / "candidates" / f"{result.best.index:04d}" / "results" / "runs.parquet")
    seen = set(design_rows["in.surface.stiffness"])
    assert not seen & set(rows["in.surface.stiffness"])
    scenario = Scenario.from_settings(folder / "scenario.toml", **{"surface.stiffness": 1e4})
    assert scenario.params.main_body.mass == 109.3
    assert scenario.params.compliance.damping == result.best.values["compliance.damping"]
    gains = load_gains(folder / "gains.toml")
    assert gains == result.gains == scenario.gains  # the scenario file names its gains (its gains key)
    assert simulate(scenario, gains=gains).verdict.passed
    text = report.read_text(encoding="utf-8")
    for words in ("## Certificate", "Clopper-Pearson", "every limit at 80 %", "margins.png", "best_so_far.png"):
        assert words in text
    for png in ("certificate.png", "best_so_far.png", "margins.png"):
        assert (report.parent / png).stat().st_size > 1000


def test_best_so_far_never_gets_worse(designed):
    _, result, _ = designed
    best = result.best_so_far()
    assert all(b >= a for a, b in itertools.pairwise(best))
    assert best == list(np.maximum.accumulate([c.score for c in result.candidates]))
    assert best[-1] == result.best.score
    assert _ledger(result.folder)["best_so_far"] == best


def test_same_seed_same_design_bit_for_bit(designed):
    tmp, result, _ = designed
    again = _design(tmp, "b")
    assert _ledger(again.folder) == _ledger(result.folder)
    for name in ("campaign.toml", "gains.toml"):
        assert (again.folder / "validation" / name).read_bytes() == (result.folder / "validation" / name).read_bytes()


def test_a_design_killed_mid_search_resumes_to_the_same_result(designed):
    tmp, result, _ = designed
    folder = tmp / "killed"
    code = (
        "import sys; from spacemanip.gain_design.requirement import load_requirement; "
        "from spacemanip.gain_design.search import design_configuration; "
        f"req = load_requirement({str(tmp / 'light.toml')!r}, specs={SPECS!r}); "
        f"design_configuration(req, {str(folder)!r}, workers=1, quiet=True)"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], start_new_session=True)
    deadline = time.monotonic() + 600
    try:
        while not list(folder.glob("candidates/*/score.json")) and time.monotonic() < deadline:
            if proc.poll() is not None:
                break
            time.sleep(0.2)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # kill -9, mid-search
        proc.wait()
    assert list(folder.glob("candidates/*/score.json")), "the killed design wrote no candidate"
    assert not (folder / "validation").exists() or proc.returncode != 0
    resumed = _design(tmp, "killed")
    assert _ledger(resumed.folder) == _ledger(result.folder)


def test_tune_says_which_failures_no_gains_can_remove():
    from types import SimpleNamespace

    from spacemanip import Scenario
    from spacemanip.gain_design.physical_limits import nonlinear_reasons

    def point(k, failed):
        return SimpleNamespace(stiffness=k, restitution=0.3, nonlinear={"passed": not failed, "failed": failed})

    lines = nonlinear_reasons(Scenario.paper(), [point(1e6, ["no_shock"]), point(1e3, ["settles"]), point(1e4, [])])
    assert len(lines) == 2
    assert lines[0].startswith("k = 1e+06 N/m, e = 0.3: no_shock: no gains can meet it") and "v√(k m)" in lines[0]
    assert "settles: no physical bound rules it out" in lines[1]
