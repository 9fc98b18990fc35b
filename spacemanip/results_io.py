"""Writing a run to disk: CSV time histories, a JSON record to reproduce it, and its plots."""

from __future__ import annotations

import csv
import json
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def save_result(result, folder) -> list[Path]:
    """Write ``timeseries.csv``, ``run.json``, ``force.png`` and ``positions.png`` into ``folder``.

    Everything is written to a scratch folder beside it first and moved in at
    the end, so a failure leaves no half-written run.
    """
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=".spacemanip-", dir=folder.parent))
    try:
        cols = result._columns()
        names = list(cols)
        with open(scratch / "timeseries.csv", "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(names)
            for i in range(len(result.t)):
                w.writerow([cols[n][i] if isinstance(cols[n][i], str) else f"{float(cols[n][i]):.9g}" for n in names])
        record = {
            "scenario": result.scenario.to_dict(),
            "gains": result.gains.to_toml_dict() if result.gains is not None else None,
            "metrics": result.metrics,
            "events": [{"t": e.t, "kind": e.kind, "detail": e.detail} for e in result.events],
        }
        (scratch / "run.json").write_text(json.dumps(_jsonable(record), indent=2) + "\n", encoding="utf-8")
        from spacemanip.plots import plot_result

        figs = plot_result(result)
        for fig, name in zip(figs, ("force.png", "positions.png")):
            fig.savefig(scratch / name, dpi=120)
        import matplotlib.pyplot as plt

        for fig in figs:
            plt.close(fig)
        folder.mkdir(exist_ok=True)
        written = []
        for item in scratch.iterdir():
            target = folder / item.name
            item.replace(target)
            written.append(target)
        return written
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
