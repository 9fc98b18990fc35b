"""A campaign's results folder: Parquet chunks written as runs finish, merged into one file per campaign.

::

    RESULTS/
      campaign.toml     the campaign file as run;  campaign.json: its size, seed, package and generated/ hash
      <extends>.toml    the file it extends, if it does (campaign.extends)
      chunks/           part-NNNNNNN.parquet, one per finished chunk (written whole: scratch, then renamed)
      series/           run-NNNNNNN.parquet: the full time series of each failed run
      runs.parquet      one row per run, the metadata (campaign, version, generated/ hash, gains) in its schema
      retained.parquet  the time series kept: the failed runs and the N worst by the retention metric

A campaign that stops (killed, Ctrl-C) leaves only whole chunks; the same
command resumes it and skips the runs they hold.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pandas as pd

from spacemanip.campaign.design import Campaign

__all__ = ["Store", "saved_campaign"]


class Store:
    """The results folder of one campaign.

    Parameters
    ----------
    folder
        The results folder.
    campaign
        The campaign it holds.
    """

    def __init__(self, folder: Path, campaign: Campaign):
        self.folder, self.campaign = folder, campaign

    @classmethod
    def open(cls, folder: str | Path, campaign: Campaign) -> Store:
        """Create ``folder`` for ``campaign``, or open it to resume; refuse one that holds another campaign.

        Parameters
        ----------
        folder
            The results folder.
        campaign
            The campaign to run there.
        """
        folder = Path(folder)
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"--out: {folder} is a file, not a folder")
        identity = _identity(campaign)
        stamp = folder / "campaign.json"
        if stamp.exists():
            held = json.loads(stamp.read_text(encoding="utf-8"))
            if {k: held.get(k) for k in identity} != identity:
                raise ValueError(
                    f"--out: {folder} holds another campaign (other file, size or seed): choose a new folder"
                )
        elif folder.exists() and any(folder.iterdir()):
            raise ValueError(f"--out: {folder} holds other files; choose a new folder")
        (folder / "chunks").mkdir(parents=True, exist_ok=True)
        (folder / "series").mkdir(exist_ok=True)
        _write_whole(folder / "campaign.toml", campaign.text.encode())
        if campaign.extends is not None:  # the file it extends, beside it as campaign.extends names it
            _write_whole(folder / campaign.extends[0], campaign.extends[1].encode())
        if campaign.gains is not None:  # the gains as run, kept with the results for a rerun
            _write_whole(folder / "gains.toml", Path(campaign.gains).read_bytes())
        _write_whole(stamp, json.dumps({**identity, **_provenance()}, indent=1).encode())
        return cls(folder, campaign)

    def done(self) -> set[int]:
        """The runs already stored."""
        out: set[int] = set()
        for part in (self.folder / "chunks").glob("part-*.parquet"):
            out.update(int(i) for i in pd.read_parquet(part, columns=["run"])["run"])
        return out

    def add(self, rows: list[dict], series: dict[int, Any]) -> None:
        """Store a finished chunk: its rows, and the time series of its failed runs (each file written whole).

        Parameters
        ----------
        rows
            One per run.
        series
            Run → its time series (a DataFrame).
        """
        for i, df in series.items():
            _write_whole(self.folder / "series" / f"run-{i:07d}.parquet", _parquet(df.reset_index()))
        first = min(r["run"] for r in rows)
        _write_whole(self.folder / "chunks" / f"part-{first:07d}.parquet", _parquet_rows(rows))

    def runs(self) -> pd.DataFrame:
        """Every stored row, by run."""
        parts = sorted((self.folder / "chunks").glob("part-*.parquet"))
        if not parts:
            return pd.DataFrame({"run": []})
        return (
            pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True).sort_values("run").reset_index(drop=True)
        )

    def merge(self) -> None:
        """Write ``runs.parquet`` (with the metadata) and ``retained.parquet`` (failed and worst runs' series)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        from spacemanip.gains import load_gains

        df = self.runs()
        table = pa.Table.from_pandas(df, preserve_index=False)
        meta = {
            **(table.schema.metadata or {}),
            b"spacemanip.campaign": self.campaign.text.encode(),
            b"spacemanip.identity": json.dumps({**_identity(self.campaign), **_provenance()}).encode(),
            b"spacemanip.gains": json.dumps(load_gains(self.campaign.gains).to_toml_dict()).encode(),
        }
        tmp = self.folder / f".runs.parquet.{os.getpid()}"
        pq.write_table(table.replace_schema_metadata(meta), tmp)
        os.replace(tmp, self.folder / "runs.parquet")
        self._retain(df)

    def _retain(self, df: pd.DataFrame) -> None:
        metric = self.campaign.retain_metric
        worst = []
        if metric in df and self.campaign.retain_worst:
            worst = list(df.sort_values(metric, ascending=False)["run"].head(self.campaign.retain_worst))
        have = {int(p.stem.split("-")[1]) for p in (self.folder / "series").glob("run-*.parquet")}
        missing = [int(i) for i in worst if int(i) not in have]
        for (
            i
        ) in missing:  # the worst that passed: a run is a pure function of (seed, i), so run it again for its series
            result = self.campaign.simulate(i)
            _write_whole(self.folder / "series" / f"run-{i:07d}.parquet", _parquet(result.to_dataframe().reset_index()))
        keep = sorted(set(int(i) for i in df.loc[~df["passed"], "run"]) | set(int(i) for i in worst))
        frames = []
        for i in keep:
            path = self.folder / "series" / f"run-{i:07d}.parquet"
            if path.exists():
                frames.append(pd.read_parquet(path).assign(run=i))
        if frames:
            _write_whole(self.folder / "retained.parquet", _parquet(pd.concat(frames, ignore_index=True)))


def saved_campaign(folder: str | Path) -> Campaign:
    """The campaign a results folder holds, as it was run (its size, seed and gains).

    Parameters
    ----------
    folder
        A campaign's results folder.
    """
    from spacemanip.campaign.design import load_campaign

    folder = Path(folder)
    held = json.loads((folder / "campaign.json").read_text(encoding="utf-8"))
    gains = folder / "gains.toml"
    return load_campaign(folder / "campaign.toml", held["runs"], held["seed"], gains if gains.exists() else None)


def _identity(campaign: Campaign) -> dict[str, Any]:
    extends = campaign.extends[1] if campaign.extends is not None else None
    return {"text": campaign.text, "extends": extends, "runs": campaign.runs, "seed": campaign.seed}


def _provenance() -> dict[str, Any]:
    from spacemanip import __version__
    from spacemanip.backend import manifest

    return {"version": __version__, "generated_sha256": manifest()["derive_sha256"]}


def _parquet(df: pd.DataFrame) -> bytes:
    import io

    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    return buf.getvalue()


def _parquet_rows(rows: list[dict]) -> bytes:
    """Rows (dicts; a key a row lacks is null there) as Parquet, straight through Arrow: a fifth of pandas' time,
    which the process that collects a cluster's chunks spends once per chunk."""
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.BytesIO()
    pq.write_table(pa.table({k: [r.get(k) for r in rows] for k in keys}), buf)
    return buf.getvalue()


def _write_whole(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that a reader sees all of it or the file as it was (scratch, then rename)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)
