"""The gallery's scripts (``examples/plot_*.py``) run on short horizons (``SPACEMANIP_EXAMPLES_SHORT=1``), each
in a process of its own from an empty folder, and write nothing outside a temporary one."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = sorted((ROOT / "examples").glob("plot_*.py"))
# What each prints that shows it ran its case through (a table header, the verdict).
SHOWS = {
    "plot_1_paper_case.py": "verdict:",
    "plot_2_gain_design.py": "GM [dB] | PM [deg]",
    "plot_3_envelope_campaign.py": "Clopper–Pearson",
    "plot_4_latency_study.py": "| latency | predicted PM",
    "plot_5_realtime_run.py": "the offline run's, bit for bit",
    "plot_6_design.py": "one-sided 95 % lower bound",
}


def _tracked_state() -> str:
    out = subprocess.run(["git", "status", "--porcelain", "--", "examples", "docs"], cwd=ROOT, capture_output=True)
    return out.stdout.decode()


def test_every_script_is_in_the_gallery_and_has_a_check():
    assert {p.name for p in SCRIPTS} == set(SHOWS)


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_a_gallery_script_runs_on_a_short_horizon(script, tmp_path):
    before = _tracked_state()
    env = {**os.environ, "SPACEMANIP_EXAMPLES_SHORT": "1", "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    run = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-3000:]
    assert SHOWS[script.name] in run.stdout, run.stdout[-2000:]
    assert list(tmp_path.iterdir()) == []  # nothing written where it ran
    assert _tracked_state() == before  # nor into the repository
