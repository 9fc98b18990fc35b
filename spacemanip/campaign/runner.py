"""Running a campaign: tasks of runs on local worker processes or a Dask cluster, each reduced to rows as it ends.

A run is :func:`spacemanip.simulate` of the campaign's scenario *i*; its row
holds the dispersed inputs, every metric and verdict entry, the failure
reason and the run's seed.  A task is a fixed range of run indices
(:data:`TASK` of them, :func:`task_ranges`); a worker draws its runs, groups them into SIMD lanes
(:mod:`spacemanip.campaign.lanes`), runs one group at a time and reduces each run to its row before the next
group starts: a worker holds :func:`~spacemanip.run.native.lanes` runs' records at most, whatever the campaign's
size.  The parent writes each task's rows as one chunk file (``spacemanip.campaign.store``) and keeps of them
only the columns that decide the retained runs (about 100 bytes a run);
a campaign interrupted restarts with the same command and runs the tasks whose chunk is not there.

The time series of the runs the campaign keeps (the worst per metric, the first failures per verdict entry)
are made at the end by running those runs again: a run is a pure function of (seed, index), bit for bit.  The
reruns go to the workers as soon as the last task's rows are in, costliest lane group first, while the parent
merges the chunks; ``runs.parquet``'s retained runs are the record, any the early reruns missed run after.
"""

from __future__ import annotations

import gc
import itertools
import math
import multiprocessing
import os
import signal
import socket
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np
import pandas as pd

from spacemanip.campaign.design import Campaign, extremes
from spacemanip.campaign.lanes import ROBOTS, by_lanes, lane_groups, lane_key
from spacemanip.campaign.store import TASK, Store, retained_of, retention_columns, series_bytes, task_ranges
from spacemanip.config.gains import Gains
from spacemanip.config.robot import Robot
from spacemanip.config.scenario import Scenario
from spacemanip.errors import SimulationDiverged
from spacemanip.outcome.results import Result
from spacemanip.outcome.storage import folder_lock
from spacemanip.outcome.verdict import Verdict
from spacemanip.run.case import Case, prepare
from spacemanip.run.native import lanes
from spacemanip.run.progress import progress_bar
from spacemanip.run.simulation import simulate_many

__all__ = [
    "TASK",
    "local_cluster",
    "memory_bound",
    "row_of",
    "run_campaign",
    "run_task",
    "simulate_run",
    "simulate_runs",
    "task_ranges",
]

SCHEDULER_TIMEOUT = 5.0  # s to connect to a Dask scheduler before the campaign is refused
WORKERS_TIMEOUT = 60.0  # s for a scheduler with no workers to get one
DASK_WORKERS = 4  # a cluster's workers as the task size assumes them (unknown before connecting): tasks ≤ runs / 4
PROGRESS_EVERY = 5.0  # s between progress lines in a log (a terminal gets the bar)
#: A campaign's resident memory (:func:`memory_bound`): each process's own (Python, numpy, pandas, pyarrow,
#: scipy, the compiled model), and per worker the runs of one group of SIMD lanes at once, each sample's records
#: (``RECORD_BYTES``) with its Result and the metrics' temporaries; both with room over what they were seen to
#: take (the CHANGELOG has the figures).
PROCESS_BYTES = 400 * 2**20
SAMPLE_BYTES = 3 * 328 + 400
_GAINS: dict = {}  # per worker process: the campaign's gains by their text
_FROZEN = False  # per worker process: _freeze_heap has run


def row_of(campaign: Campaign, i: int, inputs: dict, metrics: dict | None, verdict: Verdict | None, error: str) -> dict:
    """Run ``i``'s row: inputs (vectors by component), metrics, the verdict flattened, failure reason, seed, and
    the gains that flew (``gains_sha256``: :attr:`~spacemanip.config.gains.Gains.digest`; ``gains_file``: its
    file's name, ``gains.toml`` for the packaged defaults).

    The verdict's columns: ``verdict.<entry>`` per entry (passed or not), ``passed`` for the whole, and
    ``failure``: its failed entries (:attr:`~spacemanip.outcome.verdict.Verdict.failed`), or the error.

    Parameters
    ----------
    campaign
        The campaign.
    i
        The run's index.
    inputs
        Its dispersed inputs.
    metrics, verdict
        Its metrics and verdict (None when it raised).
    error
        Why it raised ("" when it did not).
    """
    gains = _gains_of(campaign)
    row: dict[str, Any] = {"run": i, "seed": str(campaign.run_seed(i)), "gains_sha256": gains.digest}
    row["gains_file"] = gains.source
    for key, value in inputs.items():
        if isinstance(value, list):
            row.update({f"in.{key}[{j}]": float(v) for j, v in enumerate(value)})
        else:
            row[f"in.{key}"] = value if isinstance(value, str) else float(value)
    for key, value in (metrics or {}).items():
        if isinstance(value, list):
            row.update({f"{key}[{j}]": float(v) for j, v in enumerate(value)})
        elif isinstance(value, (bool, np.bool_)):
            row[key] = bool(value)
        elif isinstance(value, str):
            row[key] = value
        else:
            row[key] = math.nan if value is None else float(value)
    verdict = verdict if verdict is not None else Verdict()
    row.update({f"verdict.{e.name}": e.passed for e in verdict})
    row["passed"] = verdict.passed
    row["failure"] = error or ", ".join(verdict.failed)
    return row


def _gains_of(campaign: Campaign):
    key = (campaign.gains_text, campaign.gains_name)
    if key not in _GAINS:
        _GAINS.clear()
        _GAINS[key] = campaign.load_gains()
    return _GAINS[key]


def task_size(runs: int, workers: int) -> int:
    """Runs per task for a new folder: :data:`TASK`, or fewer so that every worker gets one (never under 64,
    where a task's last lane groups, part filled, weigh most: about 83 % of its lane-substeps a run's).

    Parameters
    ----------
    runs
        The campaign's size.
    workers
        The worker processes it will run on.
    """
    return max(min(TASK, math.ceil(runs / max(workers, 1))), min(64, runs))


def memory_bound(campaign: Campaign, workers: int) -> int:
    """The most resident memory ``campaign`` takes on ``workers`` worker processes and its parent, bytes.

    It does not grow with the number of runs: a worker holds one group of SIMD lanes' runs at a time, the parent
    one task's rows, the merge one chunk.  (The report reads every row: about 1 KB each.)

    Parameters
    ----------
    campaign
        The campaign (its longest run sets the per-worker part).
    workers
        Worker processes.
    """
    # The longest run: the base's or a dispersion's extreme (the slowest approach), 10 % on top for the others'.
    cases = [Scenario.from_settings(**campaign.base)]
    for d in campaign.dispersions:
        cases += [Scenario.from_settings(**{**campaign.base, d.key: v}) for _, v in extremes(d)]
    rate = max(c.rates.force_sensor for c in cases)
    samples = rate * (campaign.duration or 1.1 * max(c.duration for c in cases))
    return (workers + 1) * PROCESS_BYTES + workers * lanes() * math.ceil(samples) * SAMPLE_BYTES


def _freeze_heap() -> None:
    """Once per process: what is alive now (modules, the model) leaves the cyclic collector's full passes.

    A run makes thousands of small containers, so the collector runs often; its full passes over the heap of
    numpy, pandas and scipy took 3.6 % of a worker's time on the envelope (``perf``), 1.8 % frozen.
    """
    global _FROZEN
    if not _FROZEN:
        gc.collect()
        gc.freeze()
        _FROZEN = True


def run_task(campaign: Campaign, first: int, end: int) -> list[dict]:
    """Rows of runs ``first`` to ``end - 1``, in order; the runs grouped by substeps into full SIMD lanes.

    A run that is refused or diverges gets its row with the reason; it never stops the others.

    Parameters
    ----------
    campaign
        The campaign.
    first, end
        The range of run indices.
    """
    _freeze_heap()
    gains = _gains_of(campaign)
    rows: dict[int, dict] = {}
    drawn: dict[int, dict[str, Any]] = {}
    ready: list[tuple[tuple[int, int], tuple[int, Case]]] = []  # (lane key, (run, case))
    for i in range(first, end):
        try:
            drawn[i] = campaign.inputs(i)
            scenario = campaign.scenario(i, drawn[i])
            robot = ROBOTS.get(scenario.params) or ROBOTS.setdefault(scenario.params, Robot(scenario.params))
            # Checked and assembled once (its substeps are its lane key): simulate_many runs the case as it is.
            case = prepare(scenario, gains, campaign.duration, robot)
            ready.append((lane_key(campaign, case), (i, case)))
        except (ValueError, TypeError) as exc:
            rows[i] = row_of(campaign, i, drawn.get(i, {}), None, None, f"{type(exc).__name__}: {exc}")
    for group in by_lanes(ready):
        cases = [case for _, case in group]
        results = simulate_many(cases, [gains] * len(group), ROBOTS, campaign.duration, series=False)
        for (i, _), result in zip(group, results):
            if isinstance(result, (SimulationDiverged, ValueError, TypeError)):  # recorded, never stops the campaign
                rows[i] = row_of(campaign, i, drawn[i], None, None, f"{type(result).__name__}: {result}")
            else:
                rows[i] = row_of(campaign, i, drawn[i], result.metrics, result.verdict, "")
        del results  # the group's records go before the next group's are made
    return [rows[i] for i in range(first, end)]


def simulate_run(campaign: Campaign, i: int, robots: dict | None = None, gains: Gains | None = None) -> Result:
    """Run ``i`` of ``campaign`` as the campaign ran it (:func:`simulate_runs` of it alone): the same numbers, bit
    for bit.

    A lane's arithmetic does not depend on the other lanes, so a run alone in its group of SIMD lanes
    is the run it was in any group.

    Parameters
    ----------
    campaign
        The campaign.
    i
        The run's index.
    robots
        Robots by parameter set, to reuse and to add to (a worker's cache); none kept when None.
    gains
        The campaign's gains, loaded already (:meth:`Campaign.load_gains` when None).

    Raises
    ------
    SimulationDiverged, ValueError, TypeError
        What the run ended with, when it did not finish.
    """
    (result,) = simulate_runs(campaign, [i], robots, gains)
    if isinstance(result, Exception):
        raise result
    return result


def simulate_runs(
    campaign: Campaign, runs: list[int], robots: dict | None = None, gains: Gains | None = None
) -> list[Result | Exception]:
    """Runs ``runs`` of ``campaign`` together (:func:`spacemanip.run.simulation.simulate_many`: SIMD lanes where they
    fit): per run its ``Result`` or the exception it ended with.

    Parameters
    ----------
    campaign
        The campaign.
    runs
        The runs' indices.
    robots, gains
        As :func:`simulate_run`'s.
    """
    gains = gains if gains is not None else campaign.load_gains()
    out: list = [None] * len(runs)
    made = []  # (place, scenario) of the runs whose scenario could be made
    for j, i in enumerate(runs):
        try:
            made.append((j, campaign.scenario(i)))
        except (ValueError, TypeError) as exc:
            out[j] = exc
    done = simulate_many([sc for _, sc in made], [gains] * len(made), robots, campaign.duration)
    for (j, _), result in zip(made, done):
        out[j] = result
    return out


def run_series(campaign: Campaign, runs: list[int]) -> list[tuple[int, bytes | str]]:
    """Run ``runs`` again, together in SIMD lanes, for their time series: per run its Parquet bytes
    (:func:`~spacemanip.campaign.store.series_bytes`), or why it has none (it was refused or diverged).

    Parameters
    ----------
    campaign
        The campaign.
    runs
        The runs' indices (a lane group's worth: a run alone costs a whole group).
    """
    out = []
    for i, result in zip(runs, simulate_runs(campaign, runs, ROBOTS, _gains_of(campaign))):
        if isinstance(result, Exception):
            out.append((i, f"{type(result).__name__}: {result}"))
        else:
            out.append((i, series_bytes(result)))
    return out


def _retention_rows(campaign: Campaign, rows: list[dict]) -> pd.DataFrame:
    """Of a task's rows, the columns :func:`~spacemanip.campaign.store.retained_of` reads."""
    names = retention_columns(campaign, dict.fromkeys(k for r in rows for k in r))
    return pd.DataFrame.from_records([{k: r.get(k) for k in names} for r in rows], columns=names)


def _series_groups(campaign: Campaign, runs: list[int]) -> list[tuple[Campaign, list[int]]]:
    """The reruns of ``runs`` for their series, in lane groups (:func:`lane_groups`), the costliest first.

    Grouped by substeps and length: in arrival order most groups would split into several lane runs of one or
    two lanes each (the retained runs are the extremes: stiff ground, failures).  A group costs its substeps
    times its samples whatever its lanes hold; given out costliest first, the two workers end nearly together
    (in key order the stiffest ground's group came last, alone on one worker).
    """
    if not runs:
        return []
    groups = lane_groups(campaign, runs)

    def cost(group: list[int]) -> int:
        try:
            n_sub, samples = lane_key(campaign, campaign.scenario(group[0]))
        except (ValueError, TypeError):
            return 0  # refused: its group only reports it
        return n_sub * samples

    return [(campaign, g) for g in sorted(groups, key=cost, reverse=True)]


def _run_task_of(task: tuple[Campaign, int, int]) -> tuple[int, int, list[dict]]:
    campaign, first, end = task
    return first, end, run_task(campaign, first, end)


def _run_series_of(task: tuple[Campaign, list[int]]) -> list[tuple[int, bytes | str]]:
    return run_series(*task)


def run_campaign(
    campaign: Campaign,
    results: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    progress=True,
    task: int | None = None,
) -> Store:
    """Run every task of ``campaign`` not yet in ``results``, merge, keep the retained runs' series; the store.

    Parameters
    ----------
    campaign
        The campaign (:func:`spacemanip.campaign.load_campaign`).
    results
        The results folder: created, or resumed when it holds this campaign already.
    workers
        Local worker processes (all cores when None); ignored with ``scheduler``.
    scheduler
        A Dask scheduler's address (``tcp://HOST:PORT``), or ``local:N`` to start a ``LocalCluster`` of N workers.
    progress
        Show progress: a tqdm bar with the pass rate on a terminal, a line every few seconds otherwise.
    task
        Runs per task and chunk for a new folder (a resumed one keeps its own); None: :func:`task_size`.

    Examples
    --------
    >>> import tempfile
    >>> from spacemanip.campaign import load_campaign, run_campaign
    >>> store = run_campaign(load_campaign("paper_envelope", runs=3), tempfile.mkdtemp(), workers=1, progress=False)
    >>> list(store.runs()["run"])
    [0, 1, 2]
    """
    if scheduler is not None:
        check_scheduler_address(scheduler)
    if task is None:
        task = task_size(campaign.runs, DASK_WORKERS if scheduler else workers or os.cpu_count() or 1)
    # A cluster is connected to first: a scheduler that does not answer, or is not one, leaves no folder behind.
    results = Path(results).absolute()
    with _executor(workers, scheduler) as run_all, folder_lock(results):
        store = Store.open(results, campaign, task)  # checks every chunk there: what is done is read once
        try:
            _run_store(store, campaign, run_all, progress)
        except BaseException:
            store.remove_if_unused()  # a folder it made for nothing: gone again, with only its own files
            raise
    return store


def _run_store(store: Store, campaign: Campaign, run_all, progress) -> None:
    """:func:`run_campaign`'s work in its open, locked folder: the tasks not done, the merge, the series."""
    todo = [r for r in task_ranges(campaign.runs, store.task) if r[0] not in store.done_tasks]
    remaining = sum(end - first for first, end in todo)
    passed = total = 0
    kept = []  # per task this session, the rows' columns that decide the retained runs (≈ 100 bytes a run)
    with progress_bar(remaining, "runs", progress, every=PROGRESS_EVERY) as bar:
        for first, end, rows in run_all(_run_task_of, [(campaign, a, b) for a, b in todo]):
            store.add(first, end, rows)
            kept.append(_retention_rows(campaign, rows))
            passed += sum(r["passed"] for r in rows)
            total += len(rows)
            bar.update(len(rows))
            bar.set_postfix_str(f"pass {100 * passed / max(total, 1):.1f} %")
    # The series' reruns start at once when this session ran every task (the rows that decide them are
    # here), so that the workers rerun while this process merges rather than wait for it.
    early: list[int] = []
    if kept and len(todo) == len(task_ranges(campaign.runs, store.task)):
        rows_by_run = pd.concat(kept, ignore_index=True).sort_values("run", kind="stable", ignore_index=True)
        early = [i for i in retained_of(campaign, rows_by_run) if not store.series_path(i).exists()]
    del kept
    reruns = run_all(_run_series_of, _series_groups(campaign, early))
    store.merge()
    # What runs.parquet retains is the record: a run it keeps that the early reruns missed is run after them.
    late = sorted(set(store.missing_series()) - set(early))
    with progress_bar(len(early) + len(late), "series", progress, every=PROGRESS_EVERY) as bar:
        for done in itertools.chain(reruns, run_all(_run_series_of, _series_groups(campaign, late))):
            for i, data in done:
                store.add_series(i, data)
            bar.update(len(done))
    store.write_retained()


def check_scheduler_address(scheduler: str) -> None:
    """Refuse a ``--scheduler`` that is neither ``local:N`` nor a scheduler's address, or that nobody answers at.

    A TCP address is tried first (a connection in :data:`SCHEDULER_TIMEOUT` s): a port with no scheduler is one
    line at once, not Dask's retries for half a minute.
    """
    if scheduler.startswith("local:"):
        n = scheduler.removeprefix("local:")
        if not n.isdigit() or not 1 <= int(n) <= 256:
            raise ValueError(f"--scheduler: expected local:N with 1 <= N <= 256 workers, got {scheduler!r}")
        return
    address = scheduler if "://" in scheduler else f"tcp://{scheduler}"
    try:
        parts = urlsplit(address)
        host, port = parts.hostname, parts.port
    except ValueError as exc:
        raise ValueError(f"--scheduler: expected tcp://HOST:PORT or local:N, got {scheduler!r} ({exc})") from None
    if parts.scheme not in ("tcp", "tls") or not host or port is None:
        raise ValueError(f"--scheduler: expected tcp://HOST:PORT (or tls://) or local:N, got {scheduler!r}")
    try:
        socket.create_connection((host, port), timeout=SCHEDULER_TIMEOUT).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ValueError(f"--scheduler: no Dask scheduler answers at {address} ({reason})") from None


@contextmanager
def _executor(workers: int | None, scheduler: str | None) -> Iterator[Callable[[Callable, list], Iterable]]:
    """A function that runs tasks and yields their results as they finish: in this process, a pool or Dask."""
    if scheduler is not None:
        with _dask(scheduler) as run_all:
            yield run_all
        return
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        yield lambda fn, tasks: map(fn, tasks)
        return
    pool = None

    def run_all(fn, tasks):
        """The tasks submitted now (the workers start on them while the caller goes on), their results as they end."""
        nonlocal pool
        if not tasks:
            return iter(())
        if len(tasks) == 1 and pool is None:  # one task: no pool to start for it
            return (fn(t) for t in tasks)
        if pool is None:
            # The workers are forked from a heap frozen first: their collector never walks (nor copies, page by
            # page) what they inherit; the parent's own heap is the collector's again once they are started.  No
            # collection first: walking the whole heap delays every worker's start to spare them the little cyclic
            # garbage there is, which they inherit frozen, shared with the parent.
            gc.freeze()
            try:
                pool = multiprocessing.Pool(workers, initializer=_ignore_sigint)
            finally:
                gc.unfreeze()
        return pool.imap_unordered(fn, tasks)

    try:
        yield run_all
    except BaseException:
        if pool is not None:
            pool.terminate()  # Ctrl-C (or a failure): the workers stop now; the chunks stored so far stay whole
        raise
    else:
        if pool is not None:
            pool.close()
    finally:
        if pool is not None:
            pool.join()


def _ignore_sigint() -> None:
    """In a worker: Ctrl-C is the parent's to handle (it terminates the pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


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


@contextmanager
def _dask(scheduler: str) -> Iterator[Callable[[Callable, list], Iterable]]:
    """Tasks on a Dask cluster: each submitted once, yielded as it ends; a lost worker's tasks are redone by Dask."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ValueError("--scheduler: needs dask's distributed (pip install 'dask[distributed]')") from None
    cluster = None
    if scheduler.startswith("local:"):
        cluster = local_cluster(int(scheduler.removeprefix("local:")))
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT}s")
        except Exception as exc:  # whatever listens there and is not a scheduler makes Dask raise anything
            reason = f"{type(exc).__name__}: {exc}"[:200]
            raise ValueError(f"--scheduler: no Dask scheduler answers at {scheduler} ({reason})") from None
    try:
        try:
            client.wait_for_workers(1, timeout=WORKERS_TIMEOUT)
        except TimeoutError:
            raise ValueError(f"--scheduler: {scheduler} has no workers after {WORKERS_TIMEOUT:g} s") from None

        def run_all(fn, tasks):
            # Tasks by value (a campaign is a few KB): futures are dropped as their results are taken, so the
            # scheduler holds only the unfinished ones.
            # Submitted now, as a pool's are: the workers start while the caller goes on.
            futures = client.map(fn, tasks, pure=False)

            def results():
                for future in as_completed(futures):
                    yield future.result()
                    future.release()

            return results()

        yield run_all
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
