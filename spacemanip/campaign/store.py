"""A campaign's results folder: one Parquet chunk per finished task, merged into one file; the retained series.

::

    RESULTS/
      campaign.toml     the campaign file as run;  campaign.json: its identity (below) and the task size
      <extends>.toml    the file it extends, if it does (campaign.extends)
      gains.toml        the gains file as run, if the campaign names one
      chunks/           part-FIRST-END.parquet: the rows of runs FIRST..END-1, one task (written whole)
      runs.parquet      one row per run, by run; the campaign, its identity and gains in the schema's metadata
      series/           run-NNNNNNN.parquet: the time series of each retained run (zstd, float32 but t)
      retained.json     which runs are retained and why (the worst by each metric, the first failures per entry)

A folder's identity is the campaign file (and the file it extends), the
gains file's content, the size, the seed, the ``generated/`` hash and the
package's version: a resume with any of them changed is refused, naming it.
A stopped campaign leaves only whole chunks; each one is checked when the
folder is opened (its name one of the campaign's tasks, its rows exactly that
task's runs, their seeds the campaign's, its inputs the campaign's keys), so
a duplicated, foreign or damaged chunk is refused, not merged.

Disk: a row is about 0.5 KB in Parquet; a retained run's series about
0.6 MB per simulated 10 s at 1 kHz (zstd, float32: a relative rounding of at
most 2⁻²⁴ ≈ 6e-8 of each value; ``t`` stays float64).  The bit-for-bit
series of any run is ``spacemanip campaign rerun``'s.

Longer than most modules: the folder's layout, what writes it and what
checks it on load are one home, so that what is checked is what was written.
"""

from __future__ import annotations

import io
import json
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from spacemanip import __version__
from spacemanip.campaign.design import Campaign, load_campaign
from spacemanip.model.layout import manifest

__all__ = [
    "TASK",
    "Store",
    "identity",
    "retained_of",
    "retention_columns",
    "saved_campaign",
    "series_bytes",
    "task_ranges",
]

TASK = 1024  # runs per task and chunk: on the envelope 98 % of the lane-substeps a run's (256: about 93 %)
CHUNK_NAME = re.compile(r"part-(\d{7,})-(\d{7,})\.parquet")
SERIES_NAME = re.compile(r"run-(\d{7,})\.parquet")
#: What a folder's identity holds, and how a refusal names each part.
IDENTITY = {
    "text": "campaign file",
    "extends": "campaign file it extends",
    "gains": "gains file content",
    "runs": "number of runs",
    "seed": "seed",
    "generated_sha256": "generated/ hash (make derive)",
    "version": "spacemanip version",
}


def task_ranges(runs: int, task: int = TASK) -> list[tuple[int, int]]:
    """The campaign's tasks: ``[first, end)`` ranges of ``task`` runs (the last one shorter), in order."""
    return [(a, min(a + task, runs)) for a in range(0, runs, task)]


def identity(campaign: Campaign) -> dict[str, Any]:
    """What a results folder of ``campaign`` must hold to be resumed (:data:`IDENTITY`)."""
    return {
        "text": campaign.text,
        "extends": campaign.extends[1] if campaign.extends is not None else None,
        "gains": campaign.gains_text,
        "runs": campaign.runs,
        "seed": campaign.seed,
        "generated_sha256": manifest()["derive_sha256"],
        "version": __version__,
    }


def differences(held: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """The parts of two identities that differ, named (:data:`IDENTITY`)."""
    return [label for key, label in IDENTITY.items() if held.get(key) != now.get(key)]


class Store:
    """The results folder of one campaign.

    Parameters
    ----------
    folder
        The results folder.
    campaign
        The campaign it holds.
    task
        Runs per chunk (fixed when the folder is created).
    done_tasks
        The first run of each chunk present, checked.
    """

    def __init__(self, folder: Path, campaign: Campaign, task: int, done_tasks: set[int] | None = None):
        self.folder, self.campaign, self.task = folder, campaign, task
        self.done_tasks = done_tasks if done_tasks is not None else set()
        self._added = False

    @classmethod
    def open(cls, folder: str | Path, campaign: Campaign, task: int | None = None) -> Store:
        """Create ``folder`` for ``campaign``, or open it to resume (checked); refuse one that holds another campaign.

        Parameters
        ----------
        folder
            The results folder.
        campaign
            The campaign to run there.
        task
            Runs per chunk of a new folder (:data:`~spacemanip.campaign.store.TASK` when None).
        """
        task = TASK if task is None else task
        if isinstance(task, bool) or not isinstance(task, int) or not 1 <= task <= 100_000:
            raise ValueError(f"task: expected 1 to 100,000 runs per chunk, got {task!r}")

        folder = Path(folder).absolute()
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"--out: {folder} is a file, not a folder")
        now = identity(campaign)
        stamp = folder / "campaign.json"
        if stamp.exists() or stamp.is_symlink():
            held = _read_stamp(folder)
            changed = differences(held, now)
            if changed:
                raise ValueError(
                    f"--out: {folder} holds this campaign run with a different {', '.join(changed)}: a resume would "
                    "mix rows of both; choose a new folder (or restore what changed)"
                )
            if not isinstance(held.get("task"), int) or held["task"] < 1:
                raise ValueError(f"{folder}/campaign.json: no task size: written by an older version; a new folder")
            store = cls(folder, campaign, held["task"])
            store.done_tasks = store.check_chunks()
            return store
        if folder.exists() and any(folder.iterdir()):
            raise ValueError(f"--out: {folder} holds other files; choose a new folder")
        (folder / "chunks").mkdir(parents=True, exist_ok=True)
        (folder / "series").mkdir(exist_ok=True)
        _write_whole(folder / "campaign.toml", campaign.text.encode())
        if campaign.extends is not None:  # the file it extends, beside it as campaign.extends names it
            _write_whole(folder / campaign.extends[0], campaign.extends[1].encode())
        if campaign.gains_text is not None:  # the gains as run, kept with the results for a rerun
            _write_whole(folder / "gains.toml", campaign.gains_text.encode())
        _write_whole(stamp, json.dumps({**now, "task": task}, indent=1).encode())  # last: the folder is whole
        return cls(folder, campaign, task)

    def expected_inputs(self) -> set[str]:
        """The input columns every row has."""
        out = set()
        for d in self.campaign.dispersions:
            out |= {f"in.{d.key}"} if d.width == 1 else {f"in.{d.key}[{j}]" for j in range(d.width)}
        return out

    def check_chunks(self) -> set[int]:
        """Check every chunk file; the first runs of the tasks they hold.

        Each chunk is read once (its ``run`` and ``seed`` columns and its schema): its name must be one of the
        campaign's tasks, its rows exactly that task's runs in order, each seed the one the campaign draws for
        the run and its input columns the campaign's.  Scratch files a killed run left are removed.
        """
        import pyarrow.parquet as pq

        tasks = dict(task_ranges(self.campaign.runs, self.task))
        want = self.expected_inputs()
        done = set()
        for path in sorted((self.folder / "chunks").iterdir()):
            if path.name.startswith("."):  # a scratch file a killed process left: never a chunk
                path.unlink(missing_ok=True)
                continue
            m = CHUNK_NAME.fullmatch(path.name)
            where = f"{self.folder.name}/chunks/{path.name}"
            if m is None or tasks.get(int(m[1])) != int(m[2]):
                raise ValueError(
                    f"{where}: not a chunk of this campaign (its tasks are part-FIRST-END of "
                    f"{self.task} runs): remove it to resume"
                )
            first, end = int(m[1]), int(m[2])
            if not path.is_file():
                raise ValueError(f"{where}: not a regular file: remove it to resume")
            try:
                table = pq.read_table(path, columns=["run", "seed"])
                names = set(pq.read_schema(path).names)
            except Exception as exc:  # pyarrow's errors for a truncated or foreign file have no common base
                raise ValueError(f"{where}: damaged ({type(exc).__name__}: {exc}): remove it to run it again") from None
            runs = table.column("run").to_numpy()
            if not np.array_equal(runs, np.arange(first, end)):
                raise ValueError(f"{where}: holds runs other than {first}..{end - 1} (duplicated or missing rows)")
            seeds = table.column("seed").to_pylist()
            for i, seed in zip(range(first, end), seeds):
                if seed != str(self.campaign.run_seed(i)):
                    raise ValueError(f"{where}: run {i}'s seed {seed} is not this campaign's: a foreign row")
            inputs = {c for c in names if c.startswith("in.")}
            if inputs and inputs != want:  # a chunk whose runs all raised before their draw has none
                raise ValueError(f"{where}: its inputs {sorted(inputs)} are not this campaign's {sorted(want)}")
            done.add(first)
        return done

    def add(self, first: int, end: int, rows: list[dict]) -> None:
        """Store a finished task's rows as its chunk (written whole).

        Parameters
        ----------
        first, end
            The task's range of runs.
        rows
            One per run, in order.
        """
        if [r["run"] for r in rows] != list(range(first, end)):
            raise RuntimeError(f"task {first}..{end - 1}: its rows are not its runs")  # a bug, never an input
        _write_whole(self.folder / "chunks" / f"part-{first:07d}-{end:07d}.parquet", _parquet_rows(rows))
        self.done_tasks.add(first)
        self._added = True

    def summary(self) -> tuple[int, int]:
        """Runs stored and runs passed (``runs.parquet``'s ``passed`` column)."""
        import pyarrow.parquet as pq

        target = self.folder / "runs.parquet"
        if not target.exists():
            return 0, 0
        passed = pq.read_table(target, columns=["passed"]).column("passed").to_numpy(zero_copy_only=False)
        return len(passed), int(passed.sum())

    def runs(self) -> pd.DataFrame:
        """Every stored row, by run (``runs.parquet``, or the chunks before it is merged)."""
        merged = self.folder / "runs.parquet"
        if merged.exists() and not self._added:
            return pd.read_parquet(merged)
        parts = sorted(p for p in (self.folder / "chunks").glob("part-*.parquet"))
        if not parts:
            return pd.DataFrame({"run": []})
        return (
            pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True).sort_values("run").reset_index(drop=True)
        )

    def merge(self) -> None:
        """Write ``runs.parquet``: the chunks in order, one at a time (constant memory), with the metadata.

        A resume that added nothing and finds ``runs.parquet`` holding every chunk's rows leaves it as it is.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        target = self.folder / "runs.parquet"
        parts = sorted(
            (self.folder / "chunks").glob("part-*.parquet"), key=lambda p: int(CHUNK_NAME.fullmatch(p.name)[1])
        )
        expected = sum(int(CHUNK_NAME.fullmatch(p.name)[2]) - int(CHUNK_NAME.fullmatch(p.name)[1]) for p in parts)
        if not self._added and target.exists():
            try:
                if pq.read_metadata(target).num_rows == expected:
                    return
            except Exception:  # a damaged runs.parquet: written again below
                pass
        if not parts:
            return
        schema = pa.unify_schemas([pq.read_schema(p) for p in parts], promote_options="permissive")
        names = sorted(schema.names, key=_column_order)
        schema = pa.schema([schema.field(n) for n in names])
        meta = {
            b"spacemanip.campaign": self.campaign.text.encode(),
            b"spacemanip.identity": json.dumps(identity(self.campaign)).encode(),
            b"spacemanip.gains": json.dumps(self.campaign.load_gains().to_toml_dict()).encode(),
        }
        schema = schema.with_metadata(meta)
        tmp = self.folder / f".runs.parquet.{os.getpid()}"
        with pq.ParquetWriter(tmp, schema, compression="zstd") as writer:
            for p in parts:
                table = pq.read_table(p)
                columns = [
                    table.column(f.name).cast(f.type) if f.name in table.column_names else pa.nulls(len(table), f.type)
                    for f in schema
                ]
                writer.write_table(pa.Table.from_arrays(columns, schema=schema))
        os.replace(tmp, target)
        self._added = False

    def retained(self) -> dict[int, list[str]]:
        """The runs whose series the campaign keeps, and why (:func:`retained_of` ``runs.parquet``'s rows)."""
        import pyarrow.parquet as pq

        target = self.folder / "runs.parquet"
        if not target.exists():
            return {}
        names = pq.read_schema(target).names
        return retained_of(self.campaign, pd.read_parquet(target, columns=retention_columns(self.campaign, names)))

    def series_path(self, i: int) -> Path:
        """Where run ``i``'s retained series is."""
        return self.folder / "series" / f"run-{i:07d}.parquet"

    def missing_series(self) -> list[int]:
        """The retained runs with no series file (to make, or to report)."""
        return [i for i in self.retained() if not self.series_path(i).exists()]

    def add_series(self, i: int, data: bytes | str) -> None:
        """Store run ``i``'s series (Parquet bytes), or note why it has none (it raised)."""
        if isinstance(data, bytes):
            _write_whole(self.series_path(i), data)

    def write_retained(self) -> None:
        """Write ``retained.json`` (run → why, and whether its series is there); remove series no longer retained."""
        why = self.retained()
        for path in (self.folder / "series").glob("run-*.parquet"):
            m = SERIES_NAME.fullmatch(path.name)
            if m is None or int(m[1]) not in why:
                path.unlink()
        record = {str(i): {"why": w, "series": self.series_path(i).exists()} for i, w in why.items()}
        data = json.dumps(record, indent=1).encode()
        target = self.folder / "retained.json"
        if not target.is_file() or target.stat().st_size != len(data) or target.read_bytes() != data:
            _write_whole(target, data)


STAMP_BYTES = 16 * 2**20  # a campaign.json or retained.json larger than this is not one the runner wrote


def read_record(path: Path) -> Any:
    """A JSON record of the folder (``campaign.json``, ``retained.json``): a regular file under
    :data:`STAMP_BYTES` (never a FIFO or a device, which would hang or never end), parsed.

    Parameters
    ----------
    path
        The file.
    """
    if not path.is_file():
        raise ValueError(f"{path}: not a regular file")
    if path.stat().st_size > STAMP_BYTES:
        raise ValueError(f"{path}: {path.stat().st_size:,} bytes, more than a record ({STAMP_BYTES:,})")
    return json.loads(path.read_text(encoding="utf-8"))


def _read_stamp(folder: Path) -> dict[str, Any]:
    try:
        held = read_record(folder / "campaign.json")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, ValueError) as exc:
        raise ValueError(f"{folder}/campaign.json: damaged ({exc}); not a campaign's results folder") from None
    if not isinstance(held, dict) or not isinstance(held.get("runs"), int) or not isinstance(held.get("seed"), int):
        raise ValueError(f"{folder}/campaign.json: damaged (no runs or seed); not a campaign's results folder")
    return held


def saved_campaign(folder: str | Path) -> Campaign:
    """The campaign a results folder holds, as it was run (its size, seed and gains), checked against its record.

    Parameters
    ----------
    folder
        A campaign's results folder (relative or absolute: the same).

    Examples
    --------
    >>> import tempfile
    >>> from spacemanip.campaign import load_campaign, run_campaign
    >>> folder = tempfile.mkdtemp()
    >>> _ = run_campaign(load_campaign("paper_envelope", runs=2, seed=7), folder, workers=1, progress=False)
    >>> c = saved_campaign(folder)
    >>> c.runs, c.seed
    (2, 7)
    """
    folder = Path(folder).absolute()
    if not (folder / "campaign.json").exists():
        raise ValueError(f"{folder}: not a campaign's results folder (no campaign.json)")
    held = _read_stamp(folder)
    gains = folder / "gains.toml"
    campaign = load_campaign(folder / "campaign.toml", held["runs"], held["seed"], gains if gains.exists() else None)
    changed = [d for d in differences(held, identity(campaign)) if "generated" not in d and "version" not in d]
    if changed:
        raise ValueError(
            f"{folder}: its {', '.join(changed)} differ from campaign.json's record: the folder was edited"
        )
    return campaign


def series_bytes(result) -> bytes:
    """A run's time series as Parquet (zstd): float32 columns but ``t`` (relative rounding ≤ 2⁻²⁴), small ints.

    Parameters
    ----------
    result
        The run (:class:`spacemanip.outcome.results.Result`).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    df = result.to_dataframe()
    units, df.attrs = df.attrs, {}  # a column taken from a frame with attrs deep-copies them: 40 % of the time
    columns = {"t": pa.array(df.index.to_numpy())}
    for name in df.columns:
        values = df[name].to_numpy()
        if values.dtype == np.float64:
            values = values.astype(np.float32)
        elif values.dtype.kind == "i":
            values = values.astype(np.int8 if np.abs(values).max(initial=0) < 128 else np.int32)
        columns[name] = pa.array(values).dictionary_encode() if name == "phase" else pa.array(values)
    # Straight to Arrow (pandas' own conversion took as long as the compression); the units where pandas keeps a
    # frame's attrs, so pd.read_parquet gives them back, and the phase a dictionary (read: a category).
    table = pa.table(columns, metadata={b"PANDAS_ATTRS": json.dumps(units).encode()})
    buf = io.BytesIO()
    # Dictionary pages for the few-valued columns only: tried on a float signal, Parquet builds one and drops it.
    few = [name for name in table.column_names if name in ("phase", "contacts", "slipping", "saturated")]
    pq.write_table(table, buf, compression="zstd", use_dictionary=few)
    return buf.getvalue()


def retention_columns(campaign: Campaign, names) -> list[str]:
    """Of the columns ``names``, those :func:`retained_of` reads: ``run``, the retained metrics, the verdict's.

    Parameters
    ----------
    campaign
        The campaign (its ``retain_metric``).
    names
        The rows' column names.
    """
    names = list(names)
    return ["run", *[m for m in campaign.retain_metric if m in names], *[n for n in names if n.startswith("verdict.")]]


def retained_of(campaign: Campaign, df: pd.DataFrame) -> dict[int, list[str]]:
    """The runs whose series ``campaign`` keeps among the rows ``df``, and why: the ``retain_worst`` worst by each
    ``retain_metric`` (larger is worse, ties to the lower run; NaN never), the first ``retain_failures`` runs
    failing each verdict entry.  A function of the rows alone, whatever order they finished in.

    Parameters
    ----------
    campaign
        The campaign.
    df
        Its rows, by run, with :func:`retention_columns` at least.
    """
    c = campaign
    why: dict[int, list[str]] = {}
    for m in c.retain_metric:
        if m not in df or not c.retain_worst:
            continue
        values = df[m].astype(float)
        ranked = df.loc[values.notna(), ["run"]].assign(v=values).sort_values(["v", "run"], ascending=[False, True])
        for k, i in enumerate(ranked["run"].head(c.retain_worst)):
            why.setdefault(int(i), []).append(f"worst {m} #{k + 1}")
    for v in (n for n in df.columns if n.startswith("verdict.")):
        if not c.retain_failures:
            break
        failed = df.loc[df[v] == False, "run"].head(c.retain_failures)  # noqa: E712 (NaN: no such entry)
        for k, i in enumerate(failed):
            why.setdefault(int(i), []).append(f"failure {k + 1} of {v.removeprefix('verdict.')}")
    return dict(sorted(why.items()))


def _column_order(name: str) -> tuple[int, str]:
    """``run``, ``seed`` and the gains first, then the inputs, the metrics, the verdict entries, ``passed`` and
    ``failure``."""
    first = ("run", "seed", "gains_sha256", "gains_file")
    if name in first:
        return (0, str(first.index(name)))
    if name.startswith("in."):
        return (1, name)
    if name.startswith("verdict."):
        return (3, name)
    if name in ("passed", "failure"):
        return (4, name)
    return (2, name)


def _parquet_rows(rows: list[dict]) -> bytes:
    """Rows (dicts; a key a row lacks is null there) as Parquet (zstd), straight through Arrow."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.BytesIO()
    pq.write_table(pa.table({k: [r.get(k) for r in rows] for k in keys}), buf, compression="zstd")
    return buf.getvalue()


def _write_whole(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that a reader sees all of it or the file as it was (scratch, then rename)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)
