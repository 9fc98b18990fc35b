"""Robustness campaigns: checked files, reproducible runs, resumable stores, local and Dask alike, a report."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import beta

from spacemanip.campaign import load_campaign, rerun, run_campaign, write_report
from spacemanip.campaign.report import (
    beyond_the_arm,
    compare,
    feasible_failures,
    ground_give,
    pass_rate_interval,
    pass_rate_lower_bound,
)
from spacemanip.cli import main

SMALL = """
[campaign]
runs = 12
seed = 7
retain_worst = 2

[dispersions]
"surface.stiffness" = { dist = "loguniform", low = 1e3, high = 1e5 }
"surface.restitution" = { dist = "uniform", low = 0.3, high = 0.9 }
"main_body.mass" = { dist = "normal", mean = 328.0, std = 30.0, low = 300.0 }
"link2.inertia" = { dist = "uniform", low = [0.03, 0.03, 0.004], high = [0.035, 0.035, 0.0042] }
"contact_model" = { dist = "choice", values = ["compliant"] }
"""


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    folder = tmp_path_factory.mktemp("campaign")
    path = folder / "small.toml"
    path.write_text(SMALL)
    return path


@pytest.fixture(scope="module")
def serial(small, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "results"
    run_campaign(load_campaign(small), out, workers=1, progress=False, task=5)  # three chunks: 5, 5 and 2 runs
    return out


def _rows(folder: Path) -> pd.DataFrame:
    return pd.read_parquet(Path(folder) / "runs.parquet").sort_values("run").reset_index(drop=True)


@pytest.mark.parametrize(
    ("dispersion", "message"),
    [
        ('"surface.wetness" = { dist = "uniform", low = 0, high = 1 }', "surface.wetness: unknown key"),
        (
            '"surface.restitution" = { dist = "uniform", low = 0.5, high = 1.2 }',
            "surface.restitution: its high 1.2 is refused",
        ),
        (
            '"surface.stiffness" = { dist = "uniform", low = -1e3, high = 1e5 }',
            "surface.stiffness: its low -1000.0 is refused",
        ),
        ('"surface.stiffness" = { dist = "gamma", shape = 2 }', "surface.stiffness: unknown dispersion 'gamma'"),
        (
            '"surface.stiffness" = { dist = "uniform", low = 1e3 }',
            "surface.stiffness: a uniform dispersion takes high, low",
        ),
        ('"desired_force" = { dist = "choice", values = [3.0, 50.0] }', "desired_force: its value 50.0 is refused"),
    ],
)
def test_a_bad_campaign_file_is_refused_before_any_run(dispersion, message, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(f"[campaign]\nruns = 4\n\n[dispersions]\n{dispersion}\n")
    out = tmp_path / "results"
    assert main(["campaign", "run", str(path), "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_a_run_is_a_pure_function_of_the_seed_and_its_index(small):
    c = load_campaign(small)
    assert c.inputs(5) == c.inputs(5) == load_campaign(small).inputs(5)
    assert c.inputs(5) != c.inputs(6)
    assert load_campaign(small, seed=8).inputs(5) != c.inputs(5)
    # The normal draw is truncated at its low (and at what the key accepts): no run below 300 kg.
    assert all(c.inputs(i)["main_body.mass"] >= 300.0 for i in range(c.runs))


def test_local_workers_give_the_rows_of_one(small, serial, tmp_path):
    """Two processes and two tasks of 6 (lanes filled otherwise than in three tasks): the same rows, bit for bit."""
    run_campaign(load_campaign(small), tmp_path / "two", workers=2, progress=False)
    pd.testing.assert_frame_equal(_rows(serial), _rows(tmp_path / "two"))


def test_a_dask_local_cluster_gives_the_same_rows(small, serial, tmp_path):
    pytest.importorskip("distributed")
    run_campaign(load_campaign(small), tmp_path / "dask", scheduler="local:2", progress=False)
    pd.testing.assert_frame_equal(_rows(serial), _rows(tmp_path / "dask"))


def test_a_stopped_campaign_resumes_where_it_stopped(small, serial, tmp_path):
    import shutil

    out = tmp_path / "resumed"
    shutil.copytree(serial, out)
    parts = sorted((out / "chunks").glob("part-*.parquet"))
    parts[0].unlink()  # as if it had been killed before that chunk finished
    (out / "runs.parquet").unlink()
    from spacemanip.campaign.store import Store

    store = Store.open(out, load_campaign(small))
    assert store.task == 5 and store.done_tasks == {5, 10}
    run_campaign(load_campaign(small), out, workers=1, progress=False)
    pd.testing.assert_frame_equal(_rows(serial), _rows(out))


def test_rows_hold_inputs_metrics_verdicts_and_the_metadata(serial, small):
    import pyarrow.parquet as pq

    df = _rows(serial)
    assert list(df["run"]) == list(range(12))
    assert {
        "in.surface.stiffness",
        "in.link2.inertia[2]",
        "peak_force",
        "verdict.no_shock",
        "passed",
        "failure",
    } <= set(df.columns)
    assert df["seed"].nunique() == 12
    meta = pq.read_schema(serial / "runs.parquet").metadata
    assert meta[b"spacemanip.campaign"].decode() == small.read_text()
    assert b"generated_sha256" in meta[b"spacemanip.identity"]
    raised = df["failure"].str.contains(":", regex=False)  # recorded with its reason, no time series to keep
    assert raised.any() and df.loc[raised, "failure"].str.contains("link2.inertia").all()
    # Kept: the 2 worst by each of the five default metrics (NaN never), the first 3 failures of each entry.
    worst = set()
    for m in ("peak_force", "settling_time", "slip_distance", "ground_give", "max_attitude_error_deg"):
        worst |= set(df.dropna(subset=[m]).sort_values([m, "run"], ascending=[False, True])["run"].head(2))
    for v in (c for c in df.columns if c.startswith("verdict.")):
        worst |= set(df.loc[df[v] == False, "run"].head(3))  # noqa: E712 (None: not judged)
    retained = json.loads((serial / "retained.json").read_text())
    assert {int(i) for i in retained} == worst
    assert {int(p.stem.split("-")[1]) for p in (serial / "series").glob("run-*.parquet")} == worst
    one = pd.read_parquet(serial / "series" / f"run-{min(worst):07d}.parquet")
    assert one["t"].dtype == np.float64 and one["force_normal"].dtype == np.float32


def test_rerun_reproduces_a_run_bit_for_bit(serial, tmp_path):
    df = _rows(serial)
    i = int(df.dropna(subset=["peak_force"]).sort_values("peak_force")["run"].iloc[-1])
    result = rerun(serial, i, tmp_path / "again")
    assert result.reproduced and result.differences == []
    row = df[df["run"] == i].iloc[0]
    for key in ("peak_force", "settling_time", "max_attitude_error_deg", "base_drift"):
        assert result.metrics[key] == row[key] or (math.isinf(row[key]) and math.isinf(result.metrics[key]))
    assert (tmp_path / "again" / "timeseries.parquet").exists() and (tmp_path / "again" / "force.png").exists()


def test_a_retained_series_is_the_run_rounded_to_float32(serial):
    """series/ keeps float32: each value within half a float32 ulp (2⁻²⁴ relative) of the run's own float64."""
    path = sorted((serial / "series").glob("run-*.parquet"))[0]
    kept = pd.read_parquet(path)
    full = rerun(serial, int(path.stem.split("-")[1])).to_dataframe().reset_index()
    assert list(kept.columns) == list(full.columns) and np.array_equal(kept["t"], full["t"])
    for name in full.columns:
        if full[name].dtype == np.float64 and name != "t":
            a, b = kept[name].to_numpy(np.float64), full[name].to_numpy()
            assert np.all(np.abs(a - b) <= 2.0**-24 * np.abs(b) + 1e-45), name  # 1e-45: float32's least subnormal
        else:
            assert np.array_equal(kept[name].astype(full[name].dtype), full[name]), name


def test_the_pass_rate_interval_is_clopper_pearson():
    """The exact interval's closed forms at the ends (0 or n of n passed) and its Beta quantiles in between."""
    lo, hi = pass_rate_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(1 - 0.025 ** (1 / 10), rel=1e-9)
    lo, hi = pass_rate_interval(2000, 2000)
    assert hi == 1.0 and lo == pytest.approx(0.025 ** (1 / 2000), rel=1e-9)
    assert pass_rate_lower_bound(2000, 2000) == pytest.approx(0.05 ** (1 / 2000), rel=1e-9)  # ~99.85 %, no failure
    lo, hi = pass_rate_interval(4965, 5000)
    assert lo == pytest.approx(beta.ppf(0.025, 4965, 36), rel=1e-9)
    assert hi == pytest.approx(beta.ppf(0.975, 4966, 35), rel=1e-9)
    assert pass_rate_lower_bound(4965, 5000) == pytest.approx(beta.ppf(0.05, 4965, 36), rel=1e-9)
    assert lo < pass_rate_lower_bound(4965, 5000) < 4965 / 5000  # one-sided at 95 %: above the two-sided's 97.5 %
    assert pass_rate_interval(0, 0) == (0.0, 1.0) and pass_rate_lower_bound(0, 0) == 0.0


def test_infeasible_draws_are_counted_apart_and_the_ground_give_fails_none():
    """μ < 1.1 tan β is infeasible (counted apart, with the bound μ < tan β inside it); the rest's rate and its
    exact bound are the controller's; the ground's give is a line of its own with its prediction beside it."""
    df = pd.DataFrame(
        {
            "run": range(6),
            "passed": [True, True, False, False, False, True],
            "infeasible": [False, False, False, True, True, False],
            "friction_short_across": [False, False, False, False, True, False],
            "ground_give": [1e-4, 2.5e-3, 0.0, 1e-3, 4e-3, 5e-4],
            "ground_give_predicted": [1e-4, 2.4e-3, 0.0, 1e-3, 4e-3, 5e-4],
        }
    )
    text = "\n".join(beyond_the_arm(df))
    lo, hi = pass_rate_interval(3, 4)
    assert "infeasible draws: 2 of 6" in text and "1 below the bound μ < tan β itself" in text
    assert "2 of them fail (they are 66.7 % of the 3 failures)" in text
    assert f"75.00 % pass** (3 of 4); 95 % Clopper–Pearson interval [{100 * lo:.2f} %, {100 * hi:.2f} %]" in text
    assert f"one-sided 95 % lower bound {100 * pass_rate_lower_bound(3, 4):.2f} %" in text
    give = "\n".join(ground_give(df))
    assert "worst 4 mm (run 4, predicted 4 mm)" in give and "2 of 6 runs give more than 1 mm" in give
    df["slope_across_arm_deg"] = [1.0, 2.0, 17.0, 19.0, 19.5, 3.0]
    df["in.surface.stiffness"] = [1e2, 2e2, 3e2, 1e5, 1e5, 1e6]
    df["verdict.settles"] = [True, True, False, False, True, True]
    df["settling_time"] = [1.0, 1.0, 4.5, 3.0, 1.0, 1.0]
    df["in.surface.friction"] = [0.5, 0.5, 0.4, 0.1, 0.1, 0.5]
    df["friction_needed_across"] = np.tan(np.radians(df["slope_across_arm_deg"]))
    df["in.surface.restitution"] = 0.5
    df["slip_distance"] = [0.0, 0.0, 2e-4, 0.0, 0.0, 0.0]
    df["failure"] = ["", "", "settles", "settles, no_slip", "no_slip", ""]
    where = "\n".join(feasible_failures(df))  # run 2 alone is feasible and failed
    assert "| settles | 1 | 4.5 s | 1e2: 1 | 15–20: 1 |" in where
    margin = 0.4 / np.tan(np.radians(17.0))  # each failure listed with its friction margin across the arm
    assert f"| 2 | settles | 0.20 | 4.50 | 300 | 0.50 | 0.40 | 17.0 | {margin:.2f} |" in where
    assert "| 3 |" not in where and "| 4 |" not in where  # the infeasible ones are counted apart, not listed


def test_the_report_says_what_drives_failure(serial):
    report = write_report(serial)
    text = report.read_text()
    assert "95 % Clopper–Pearson interval" in text and "Spearman rank correlation" in text
    assert (report.parent / "histograms.png").exists() and (report.parent / "envelope.png").exists()


def test_a_sobol_design_gets_sobol_indices(tmp_path):
    pytest.importorskip("SALib")
    path = tmp_path / "sobol.toml"
    path.write_text(
        '[campaign]\nruns = 16\nseed = 3\ndesign = "sobol"\nretain_worst = 0\n\n[dispersions]\n'
        '"surface.stiffness" = { dist = "loguniform", low = 1e3, high = 1e5 }\n'
        '"desired_force" = { dist = "uniform", low = 2.0, high = 4.0 }\n'
    )
    c = load_campaign(path)
    assert c.runs == 16  # N = 4 base samples × (2 inputs + 2)
    run_campaign(c, tmp_path / "results", workers=1, progress=False)
    text = write_report(tmp_path / "results").read_text()
    assert "Sobol indices" in text and "| desired_force | peak_force |" in text


def test_ctrl_c_stops_a_campaign_and_leaves_it_resumable(tmp_path):
    path = tmp_path / "long.toml"
    path.write_text(SMALL.replace("runs = 12", "runs = 600"))  # six tasks of 100 runs
    out = tmp_path / "results"
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "spacemanip.cli",
            "campaign",
            "run",
            str(path),
            "--out",
            str(out),
            "--workers",
            "2",
            "--task",
            "100",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    started = time.monotonic()
    deadline = started + 60
    while not list((out / "chunks").glob("part-*.parquet")) and time.monotonic() < deadline:
        time.sleep(0.2)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=20)
    # Prompt: within 1.5 s (process teardown on 2 cores), or, on a loaded machine, no longer than the start and the
    # first task took — well short of the five tasks left, which a stop that waited for them would take.
    assert p.returncode == 130 and time.monotonic() - t0 < max(1.5, t0 - started)
    from spacemanip.campaign.store import Store

    store = Store.open(out, load_campaign(path))
    assert 0 < len(store.done_tasks) < 6
    rows = store.runs()
    done = [i for first in store.done_tasks for i in range(first, first + 100)]
    assert np.array_equal(np.sort(rows["run"]), np.sort(done))


def test_report_puts_a_baseline_side_by_side_and_names_the_runs_that_changed(small, serial, tmp_path, capsys):
    """The same dispersions on a slippery steep base: the paired runs that broke are named, the rates side by side."""
    text = small.read_text().replace("[dispersions]", '[base]\n"surface.friction" = 0.05\n\n[dispersions]')
    changed = tmp_path / "slippery.toml"
    changed.write_text(text)
    run_campaign(load_campaign(changed), tmp_path / "slippery", workers=1, progress=False)
    assert main(["campaign", "report", str(tmp_path / "slippery"), "--against", str(serial)]) == 0
    report = (tmp_path / "slippery" / "report" / "report.md").read_text()
    a, b = pd.read_parquet(serial / "runs.parquet"), pd.read_parquet(tmp_path / "slippery" / "runs.parquet")
    broke = sorted(set(a.loc[a["passed"], "run"]) - set(b.loc[b["passed"], "run"]))
    fixed = sorted(set(b.loc[b["passed"], "run"]) - set(a.loc[a["passed"], "run"]))
    assert broke, "the slippery base should break runs that passed"
    assert f"Both drew the same inputs for 12 runs (same seed and dispersions): {len(fixed)} failed" in report
    assert f"- broken: {', '.join(map(str, broke))}" in report
    failed = [int((df["verdict.no_slip"] == False).sum()) for df in (a, b)]  # noqa: E712 (None: not judged)
    assert f"| failed no_slip | {failed[0]} | {failed[1]} |" in report
    # Another seed draws other inputs: the two are compared as populations only.
    other = tmp_path / "other-seed"
    run_campaign(load_campaign(small, runs=4, seed=8), other, workers=1, progress=False)
    assert "compared as populations only" in "\n".join(compare(serial, other))


def test_a_campaign_that_extends_another_changes_only_what_it_sets(small, tmp_path):
    """Same inputs run for run, its base on top; the results folder keeps both files, so a rerun reads them."""
    child = small.parent / "padded.toml"
    child.write_text('[campaign]\nextends = "small.toml"\nruns = 3\n\n[base]\n"end_effector.sole_compliance" = 5e-5\n')
    parent, c = load_campaign(small), load_campaign(child)
    assert c.runs == 3 and c.seed == parent.seed and c.retain_worst == parent.retain_worst
    assert [c.inputs(i) for i in range(3)] == [parent.inputs(i) for i in range(3)]
    assert c.scenario(0).params.end_effector.sole_compliance == 5e-5
    out = tmp_path / "padded"
    run_campaign(c, out, workers=1, progress=False)
    assert (out / "small.toml").read_text() == SMALL
    row = _rows(out).iloc[1]
    assert rerun(out, 1).metrics["peak_force"] == row["peak_force"]
    with pytest.raises(ValueError, match=r"campaign\.extends: padded\.toml extends another file"):
        chain = small.parent / "chain.toml"
        chain.write_text('[campaign]\nextends = "padded.toml"\n')
        load_campaign(chain)
    with pytest.raises(ValueError, match=r"campaign\.extends: expected the name of another campaign file"):
        away = small.parent / "away.toml"
        away.write_text('[campaign]\nextends = "../small.toml"\n')
        load_campaign(away)


def test_a_campaign_runs_the_rigid_model_beside_the_compliant_one(tmp_path):
    """Compiled, the rigid model runs in campaigns: its touchdown is an impulse, so it never passes no_shock."""
    path = tmp_path / "both.toml"
    path.write_text(
        "[campaign]\nruns = 6\nseed = 11\nretain_worst = 0\n\n[dispersions]\n"
        '"contact_model" = { dist = "choice", values = ["compliant", "rigid"] }\n'
        '"surface.friction" = { dist = "uniform", low = 0.4, high = 0.55 }\n'
    )
    out = tmp_path / "results"
    run_campaign(load_campaign(path), out, workers=1, progress=False)
    df = _rows(out)
    rigid = df[df["in.contact_model"] == "rigid"]
    assert 0 < len(rigid) < len(df)
    assert not rigid["verdict.no_shock"].any()
    assert (rigid["peak_force"] > 1.3 * rigid["desired_force"]).all()  # the impulse's mean over its 1 ms sample
    i = int(rigid["run"].iloc[0])
    assert rerun(out, i, tmp_path / "again").metrics["peak_force"] == rigid["peak_force"].iloc[0]
