"""One run of a campaign again: its stored seed and inputs checked against the campaign's, its row compared.

A run is a pure function of (seed, index) and a lane's arithmetic does not
depend on the other lanes, so a run alone gives its campaign row bit for bit
(on the same ``generated/`` and version; a folder records both).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from spacemanip.campaign.runner import row_of, simulate_run
from spacemanip.campaign.store import CHUNK_NAME, saved_campaign

__all__ = ["reproduce", "rerun", "stored_row"]


def stored_row(results: str | Path, run: int) -> dict[str, Any]:
    """Run ``run``'s row as the campaign in ``results`` stored it (from its chunk).

    Parameters
    ----------
    results
        A campaign's results folder.
    run
        The run's index.
    """
    import pyarrow.parquet as pq

    folder = Path(results).absolute()
    for path in (folder / "chunks").glob("part-*.parquet"):
        m = CHUNK_NAME.fullmatch(path.name)
        if m is not None and int(m[1]) <= run < int(m[2]):
            try:
                table = pq.read_table(path, filters=[("run", "=", run)])
            except Exception as exc:  # pyarrow's errors for a damaged file have no common base
                raise ValueError(f"{path}: damaged ({type(exc).__name__}: {exc})") from None
            rows = table.to_pylist()
            if len(rows) != 1:
                raise ValueError(f"{path}: holds {len(rows)} rows of run {run}, expected 1")
            return {k: v for k, v in rows[0].items() if v is not None}
    raise ValueError(f"--run: run {run} is not stored in {folder} (not run yet: resume the campaign)")


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


def reproduce(results: str | Path, run: int):
    """Check run ``run``'s stored seed and inputs, run it again; the result and how its row differs from the stored.

    Returns ``(result, differences)``: ``differences`` is empty when the row is reproduced bit for bit, else one
    line per column that differs (stored and now).

    Parameters
    ----------
    results
        A campaign's results folder (relative or absolute).
    run
        The run's index.

    Raises
    ------
    ValueError
        When the stored seed or inputs are not what the campaign draws for ``run`` (an edited folder), or the run
        is not stored.
    SimulationDiverged
        When the run ends so (its row says so too).

    Examples
    --------
    >>> import tempfile
    >>> from spacemanip.campaign import load_campaign, run_campaign
    >>> folder = tempfile.mkdtemp()
    >>> _ = run_campaign(load_campaign("paper_envelope", runs=2), folder, workers=1, progress=False)
    >>> result, differences = reproduce(folder, 1)
    >>> differences  # the stored row, bit for bit
    []
    """
    campaign = saved_campaign(results)
    if not 0 <= run < campaign.runs:
        raise ValueError(f"--run: must be in 0..{campaign.runs - 1}, got {run}")
    stored = stored_row(results, run)
    seed = str(campaign.run_seed(run))
    if stored.get("seed") != seed:
        raise ValueError(f"run {run}: its stored seed {stored.get('seed')} is not the campaign's ({seed}): edited")
    inputs = campaign.inputs(run)
    drawn = {k: v for k, v in row_of(campaign, run, inputs, None, None, "").items() if k.startswith("in.")}
    stored_inputs = {k: v for k, v in stored.items() if k.startswith("in.")}
    for key in sorted(set(drawn) | set(stored_inputs)):
        if not _same(stored_inputs.get(key), drawn.get(key)):
            raise ValueError(
                f"run {run}: its stored {key} = {stored_inputs.get(key)!r} is not what the campaign draws "
                f"({drawn.get(key)!r}): edited"
            )
    result = simulate_run(campaign, run)
    row = {k: v for k, v in row_of(campaign, run, inputs, result.metrics, result.verdict, "").items() if v is not None}
    diffs = [
        f"{key}: stored {stored.get(key)!r}, now {row.get(key)!r}"
        for key in sorted(set(row) | set(stored))
        if not _same(stored.get(key), row.get(key))
    ]
    return result, diffs


def rerun(results: str | Path, run: int, out: str | Path | None = None):
    """Run ``run`` of the campaign in ``results`` again: the same inputs, the same numbers, its full time series.

    The stored seed and inputs are checked first (:func:`reproduce`); ``result.reproduced`` is then whether
    the row came out bit for bit, ``result.differences`` the columns that did not.

    Parameters
    ----------
    results
        A campaign's results folder (relative or absolute).
    run
        The run's index (its ``run`` column).
    out
        A folder to save the run in (time series, record, Fig. 3 and 4), or None.

    Examples
    --------
    >>> import tempfile
    >>> from spacemanip.campaign import load_campaign, run_campaign
    >>> folder = tempfile.mkdtemp()
    >>> store = run_campaign(load_campaign("paper_envelope", runs=2), folder, workers=1, progress=False)
    >>> again = rerun(folder, 1)
    >>> again.reproduced, again.verdict.passed == bool(store.runs().set_index("run").loc[1, "passed"])
    (True, True)
    """
    result, diffs = reproduce(results, run)
    result.differences = diffs
    result.reproduced = not diffs
    if out is not None:
        result.save(out)
    return result
