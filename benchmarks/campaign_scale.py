"""The envelope campaign's 100,000-row figures (issue: campaigns at scale): a no-op resume and the report.

``python -m benchmarks.campaign_scale [--from FOLDER]`` takes a finished 2,000-run folder of
``campaigns/paper_envelope.toml`` (runs one when none is given), and makes from it the folder of a finished
100,000-run campaign of the same file: its rows repeated 50 times, each copy renumbered and given the seed the
campaign draws for its new index, written as the runner writes them (chunks of 1,024 runs, then merged).  The
rows' inputs are then not the draws of their indices (the chunk check reads seeds and column names, not inputs):
a folder for timing what 100,000 rows cost, not for reading.  Then it times, in fresh processes:

- ``spacemanip campaign run`` of that folder again: the no-op resume (every chunk checked, nothing to run);
- ``spacemanip campaign report`` of it.

Both against the issue's bounds (5 s and 10 s), with the machine's load average beside them.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parent.parent
ENVELOPE = ROOT / "campaigns" / "paper_envelope.toml"
CLI = [sys.executable, "-m", "spacemanip.cli", "campaign"]


def build(source: Path, target: Path, runs: int) -> None:
    """``target``: a finished ``runs``-run folder of the envelope from the rows of ``source`` (module docstring)."""
    from spacemanip.campaign import load_campaign, run_campaign
    from spacemanip.campaign.store import TASK, Store, task_ranges

    campaign = load_campaign(ENVELOPE, runs=runs)
    rows = pq.read_table(source / "runs.parquet").to_pylist()
    store = Store.open(target, campaign)
    for first, end in task_ranges(runs, TASK):
        chunk = []
        for i in range(first, end):
            row = dict(rows[i % len(rows)])
            row["run"], row["seed"] = i, str(campaign.run_seed(i))
            chunk.append(row)
        store.add(first, end, chunk)
    run_campaign(campaign, target, workers=1, progress=False)  # the merge and the retained series, as a run ends


def timed(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    """Print the two figures."""
    ap = argparse.ArgumentParser(prog="python -m benchmarks.campaign_scale", description=__doc__)
    ap.add_argument("--from", dest="source", help="a finished 2,000-run folder of campaigns/paper_envelope.toml")
    ap.add_argument("--runs", type=int, default=100_000, help="rows of the folder to time")
    ap.add_argument("--keep", help="copy the made folder here")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        source = Path(args.source) if args.source else Path(scratch) / "envelope"
        if not args.source:
            subprocess.run([*CLI, "run", str(ENVELOPE), "--out", str(source)], check=True, cwd=ROOT)
        target = Path(scratch) / "big"
        t0 = time.perf_counter()
        build(source.absolute(), target, args.runs)
        made = time.perf_counter() - t0
        rows = pq.read_metadata(target / "runs.parquet").num_rows
        resume = min(
            timed([*CLI, "run", str(ENVELOPE), "--runs", str(args.runs), "--out", str(target)]) for _ in range(3)
        )
        report = min(timed([*CLI, "report", str(target)]) for _ in range(2))
        size = sum(p.stat().st_size for p in target.rglob("*") if p.is_file())
        load = os.getloadavg()[0]
        print(
            f"campaigns/paper_envelope.toml, {rows:,} rows ({made:.0f} s to make), {size / 2**20:.0f} MB on disk; "
            f"load average {load:.1f} on {os.cpu_count()} cores"
        )
        print(
            f"  no-op resume (a new process, every chunk checked): {resume:.2f} s  "
            f"{'met' if resume <= 5 else 'MISSED'} (≤ 5 s)"
        )
        print(
            f"  report (a new process):                            {report:.2f} s  "
            f"{'met' if report <= 10 else 'MISSED'} (≤ 10 s)"
        )
        if args.keep:
            shutil.copytree(target, args.keep)
        shutil.rmtree(target)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
