"""Running a campaign: chunks of runs on local worker processes or a Dask cluster, stored as they finish.

A run is :func:`spacemanip.simulate` of the campaign's scenario *i*; its row
holds the dispersed inputs, every metric and verdict entry, the failure
reason and the run's seed.  Chunks are written to the results folder as
they complete (``spacemanip.campaign.store``), so a campaign killed or
interrupted restarts with the same command and skips what is done.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from spacemanip.campaign.design import Campaign
from spacemanip.campaign.store import Store
from spacemanip.metrics import OVERALL, failed_entries
from spacemanip.progress import progress_bar

__all__ = ["local_cluster", "row_of", "run_campaign", "run_chunk"]

CHUNK = 32  # runs per task: whole groups of SIMD lanes, the scheduling hidden, a resume close to where it stopped
_ROBOTS: dict = {}  # per worker process: one Robot per parameter set


def row_of(campaign: Campaign, i: int, inputs: dict[str, Any], metrics: dict[str, Any] | None, error: str) -> dict:
    """Run ``i``'s row: inputs (vectors by component), metrics, verdict entries, failure reason, seed.

    Parameters
    ----------
    campaign
        The campaign.
    i
        The run's index.
    inputs
        Its dispersed inputs.
    metrics
        Its metrics (None when it raised).
    error
        Why it raised ("" when it did not).
    """
    row: dict[str, Any] = {"run": i, "seed": str(campaign.run_seed(i))}
    for key, value in inputs.items():
        if isinstance(value, list):
            row.update({f"in.{key}[{j}]": float(v) for j, v in enumerate(value)})
        else:
            row[f"in.{key}"] = value if isinstance(value, str) else float(value)
    verdict = (metrics or {}).get("verdict", {})
    for key, value in (metrics or {}).items():
        if key in ("verdict", "passed"):
            continue
        if isinstance(value, list):
            row.update({f"{key}[{j}]": float(v) for j, v in enumerate(value)})
        elif isinstance(value, (bool, np.bool_)):
            row[key] = bool(value)
        elif isinstance(value, str):
            row[key] = value
        else:
            row[key] = math.nan if value is None else float(value)
    failed = failed_entries(verdict)
    for key, ok in verdict.items():
        if key != OVERALL:  # the row's "passed" column
            row[f"verdict.{key}"] = bool(ok)
    row["passed"] = bool((metrics or {}).get("passed", False))
    row["failure"] = error or ", ".join(failed)
    return row


def run_chunk(campaign: Campaign, runs: list[int], keep_failed: bool = True) -> tuple[list[dict], dict[int, Any]]:
    """Simulate ``runs`` of ``campaign``; return their rows and the time series of the failed ones.

    Parameters
    ----------
    campaign
        The campaign.
    runs
        The indices of the runs.
    keep_failed
        Return the full time series (a DataFrame) of each failed run.
    """
    from spacemanip.gains import load_gains
    from spacemanip.results import SimulationDiverged

    gains = load_gains(campaign.gains)
    rows, series = [], {}
    results = campaign.simulate_many(runs, _ROBOTS, gains)
    for i, result in zip(runs, results):
        inputs = campaign.inputs(i)
        if isinstance(result, (SimulationDiverged, ValueError, TypeError)):  # recorded, never stops the campaign
            rows.append(row_of(campaign, i, inputs, None, f"{type(result).__name__}: {result}"))
            continue
        rows.append(row_of(campaign, i, inputs, result.metrics, ""))
        if keep_failed and not result.metrics.get("passed"):
            series[i] = result.to_dataframe()
    return rows, series


def _chunks(todo: list[int]) -> Iterator[list[int]]:
    for k in range(0, len(todo), CHUNK):
        yield todo[k : k + CHUNK]


def run_campaign(
    campaign: Campaign, results: str | Path, workers: int | None = None, scheduler: str | None = None, progress=True
) -> Store:
    """Run every run of ``campaign`` not yet in ``results``; return the store, merged.

    Parameters
    ----------
    campaign
        The campaign (:func:`spacemanip.campaign.load_campaign`).
    results
        The results folder: created, or resumed when it holds this campaign already.
    workers
        Local worker processes (all cores when None); ignored with ``scheduler``.
    scheduler
        A Dask scheduler's address, or ``local:N`` to start a ``LocalCluster`` of N workers.
    progress
        Show a progress bar with the pass rate so far (tqdm, on a terminal).

    Examples
    --------
    >>> import tempfile
    >>> from spacemanip.campaign import load_campaign, run_campaign
    >>> store = run_campaign(load_campaign("paper_envelope", runs=3), tempfile.mkdtemp(), workers=1, progress=False)
    >>> list(store.runs()["run"])
    [0, 1, 2]
    """
    store = Store.open(results, campaign)
    todo = [i for i in range(campaign.runs) if i not in store.done()]
    passed = total = 0
    with progress_bar(len(todo), "runs", progress) as bar:

        def take(rows: list[dict], series: dict[int, Any]) -> None:
            nonlocal passed, total
            store.add(rows, series)
            passed += sum(r["passed"] for r in rows)
            total += len(rows)
            bar.update(len(rows))
            bar.set_postfix_str(f"pass {100 * passed / max(total, 1):.1f} %")

        if scheduler:
            _run_dask(campaign, todo, scheduler, take)
        else:
            _run_local(campaign, todo, workers or os.cpu_count() or 1, take)
    store.merge()
    return store


def _run_local(campaign: Campaign, todo: list[int], workers: int, take) -> None:
    if workers == 1:
        for chunk in _chunks(todo):
            take(*run_chunk(campaign, chunk))
        return
    pool = multiprocessing.Pool(workers, initializer=_ignore_sigint)
    try:
        for rows, series in pool.imap_unordered(_run_chunk_of, ((campaign, c) for c in _chunks(todo))):
            take(rows, series)
    except BaseException:
        pool.terminate()  # Ctrl-C (or a failure): the workers stop now; the chunks stored so far stay whole
        raise
    else:
        pool.close()
    finally:
        pool.join()


def _ignore_sigint() -> None:
    """In a worker: Ctrl-C is the parent's to handle (it terminates the pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_chunk_of(task: tuple[Campaign, list[int]]) -> tuple[list[dict], dict[int, Any]]:
    return run_chunk(*task)


# Dask's own diagnostics wake every process many times a second (a statistical profiler every 10 ms, the event
# loop's tick every 20 ms, the memory monitor every 100 ms): over runs that are compiled code they learn nothing,
# and each wake-up on a core evicts the loop's code from its instruction cache.
QUIET_DASK = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
}


def local_cluster(workers: int):
    """A Dask ``LocalCluster`` for campaigns, its diagnostics quiet (:data:`QUIET_DASK`).

    Parameters
    ----------
    workers
        Worker processes, one thread each.
    """
    import dask
    from distributed import LocalCluster

    with dask.config.set(QUIET_DASK):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)


def _run_dask(campaign: Campaign, todo: list[int], scheduler: str, take) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ValueError("--scheduler: needs dask's distributed (pip install 'dask[distributed]')") from None
    cluster = None
    if scheduler.startswith("local:"):
        n = scheduler.removeprefix("local:")
        if not n.isdigit() or int(n) < 1:
            raise ValueError(f"--scheduler: expected local:N with N >= 1 workers, got {scheduler!r}")
        cluster = local_cluster(int(n))
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        futures = client.map(run_chunk, [campaign] * math.ceil(len(todo) / CHUNK), list(_chunks(todo)), pure=False)
        for f in as_completed(futures):
            take(*f.result())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
