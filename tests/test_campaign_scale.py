"""Campaigns at scale (issue: campaigns at scale): memory that does not grow with the runs, bounded disk, a resume
that reads what is done once, progress a log can read.

The 20,000-run campaign runs in a subprocess, so that its resident memory is measured from inside it: the peak
of the parent (``RUSAGE_SELF``) and of its largest worker (``RUSAGE_CHILDREN``), against the figure the runner
states (:func:`spacemanip.campaign.runner.memory_bound`).  Its runs are short (0.2 s: the approach, no
touchdown) so that 20,000 of them take about half a minute on two cores; the per-run part of the bound is its
records, so a short run is the case where growth with the number of runs would show first.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from spacemanip.campaign import load_campaign, run_campaign
from spacemanip.campaign.runner import memory_bound
from spacemanip.campaign.store import Store
from spacemanip.outcome.storage import content_seal, seal_text

SHORT = """
[campaign]
runs = 20000
seed = 5
duration = 0.2

[dispersions]
"surface.stiffness" = { dist = "loguniform", low = 1e3, high = 1e5 }
"surface.restitution" = { dist = "uniform", low = 0.1, high = 0.9 }
"""

MEASURE = """
import json, resource, sys
from spacemanip.campaign import load_campaign, run_campaign
c = load_campaign(sys.argv[1])
run_campaign(c, sys.argv[2], workers=2, progress=False)
print(json.dumps({"self": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
                  "child": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024}))
"""


@pytest.fixture(scope="module")
def big(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scale")
    path = folder / "short.toml"
    path.write_text(SHORT)
    out = folder / "results"
    t0 = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-c", MEASURE, str(path), str(out)], capture_output=True, text=True, timeout=900
    )
    assert done.returncode == 0, done.stderr[-2000:]
    peaks = json.loads(done.stdout.strip().splitlines()[-1])
    return path, out, peaks, time.monotonic() - t0


def test_twenty_thousand_runs_stay_within_the_stated_memory(big):
    path, _, peaks, _ = big
    bound = memory_bound(load_campaign(path), 2)
    # The parent and two workers at their peaks (a worker's includes the pages it shares with the parent).
    total = peaks["self"] + 2 * peaks["child"]
    assert total <= bound, f"{total / 2**20:.0f} MB resident, bound {bound / 2**20:.0f} MB"
    assert bound <= 1.5 * 2**30  # the figure for two workers


def test_the_envelope_campaign_is_bounded_by_1_5_gb_on_two_workers():
    envelope = load_campaign(Path(__file__).parent.parent / "campaigns" / "paper_envelope.toml")
    assert memory_bound(envelope, 2) <= 1.5 * 2**30
    assert memory_bound(
        load_campaign(Path(__file__).parent.parent / "campaigns" / "paper_envelope.toml", runs=100_000), 2
    ) == memory_bound(envelope, 2)


def test_disk_holds_the_rows_and_the_retained_series_only(big):
    path, out, _, _ = big
    campaign = load_campaign(path)
    rows = pq.read_metadata(out / "runs.parquet").num_rows
    assert rows == 20_000
    retained = json.loads((out / "retained.json").read_text())
    series = sorted((out / "series").glob("run-*.parquet"))
    entries = [c for c in pq.read_schema(out / "runs.parquet").names if c.startswith("verdict.")]
    assert len(series) == len(retained) <= len(campaign.retain_metric) * campaign.retain_worst + len(entries) * 3
    # Rows: chunks and the merged file, each under 200 bytes a row (zstd); series: 0.2 s at 1 kHz, under 30 KB each.
    table_bytes = sum(p.stat().st_size for p in (out / "chunks").iterdir()) + (out / "runs.parquet").stat().st_size
    assert table_bytes < 2 * 200 * rows
    assert all(p.stat().st_size < 30_000 for p in series)
    one = pd.read_parquet(series[0])
    assert one["t"].dtype == "float64" and (one.drop(columns="t").dtypes != "float64").all()


def test_a_no_op_resume_reads_each_chunk_once_and_writes_nothing(big, monkeypatch):
    path, out, _, _ = big
    before = {p.name: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    import spacemanip.campaign.store as store_module

    reads: dict[str, int] = {}
    real = store_module.read_bytes

    def counted(source, *args, **kwargs):  # every file the store reads, its bytes read once, then checked
        reads[Path(source).name] = reads.get(Path(source).name, 0) + 1
        return real(source, *args, **kwargs)

    monkeypatch.setattr(store_module, "read_bytes", counted)
    store = run_campaign(load_campaign(path), out, workers=2, progress=False)
    chunks = sorted(p.name for p in (out / "chunks").iterdir())
    assert len(chunks) == 20 and store.done_tasks == set(range(0, 20_000, 1024))
    assert all(reads.get(name, 0) == 1 for name in chunks), reads
    after = {p.name: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    changed = {name for name in after if before.get(name) != after[name]}
    assert not changed, changed  # runs.parquet, retained.json, every chunk and series left as they were


def test_a_log_gets_a_progress_line_every_few_seconds(tmp_path, capfd, monkeypatch):
    import spacemanip.campaign.runner as runner

    monkeypatch.setattr(runner, "PROGRESS_EVERY", 0.0)  # every task
    path = tmp_path / "c.toml"
    path.write_text(SHORT.replace("runs = 20000", "runs = 30"))
    run_campaign(load_campaign(path), tmp_path / "out", workers=1, progress=True, task=10)
    err = capfd.readouterr().err  # stderr is not a terminal here
    lines = [line for line in err.splitlines() if "/30 runs" in line]
    assert len(lines) >= 3 and "\r" not in err
    assert lines[-1].startswith("30/30 runs (100 %)") and "runs/min" in lines[-1] and "ETA" in lines[-1]
    assert "pass 0.0 %" in lines[-1]  # 0.2 s: no run reaches the surface


def test_store_checks_each_chunk_it_resumes_from(big, tmp_path):
    import shutil

    path, out, _, _ = big
    copy = tmp_path / "copy"
    shutil.copytree(out, copy, ignore=shutil.ignore_patterns("series"))
    (copy / "series").mkdir()
    first = copy / "chunks" / "part-0000000-0001024.parquet"
    shutil.copy(first, copy / "chunks" / "part-0001024-0002048.parquet")  # a duplicate under another task's name
    with pytest.raises(ValueError, match=r"part-0001024-0002048\.parquet: changed since it was written"):
        Store.open(copy, load_campaign(path))  # the seal refuses it first
    held = json.loads((copy / "campaign.json").read_text())  # sealed as the toolkit would: the rows are checked
    held.pop("seal")
    held["files"]["chunks/part-0001024-0002048.parquet"] = content_seal(first.read_bytes())
    (copy / "campaign.json").write_bytes(seal_text(json.dumps(held, indent=1)))
    with pytest.raises(ValueError, match=r"holds runs other than 1024\.\.2047"):
        Store.open(copy, load_campaign(path))
