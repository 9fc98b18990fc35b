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
from spacemanip.model.reading import read_bytes, read_json
from spacemanip.outcome.storage import content_seal, seal_text, unseal_text, verify_content, warn_unsealed

__all__ = [
    "TASK",
    "Store",
    "identity",
    "retained_of",
    "retention_columns",
    "saved_campaign",
    "saved_store",
    "series_bytes",
    "task_ranges",
]

TASK = 1024  # runs per task and chunk: enough that a task's lane groups stay full (the CHANGELOG has the fill)
CHUNK_NAME = re.compile(r"part-(\d{7,})-(\d{7,})\.parquet")
SERIES_NAME = re.compile(r"run-(\d{7,})\.parquet")
SCRATCH_NAME = re.compile(r"\.(.+)\.(\d+)")  # _write_whole's scratch file: ".<name>.<pid>"
DERIVED = ("runs.parquet", "retained.json")  # made again from the chunks by a resume when not as sealed
MAX_FILE_BYTES = 4 * 2**30  # a chunk, runs.parquet or a series of a campaign is megabytes; past this none is one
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

    ``campaign.json`` holds the folder's identity and the SHA-256 of every file written after it (chunks,
    ``runs.parquet``, the retained series, ``retained.json``), and seals itself
    (:func:`spacemanip.outcome.storage.seal_text`).  A file's hash is recorded before the file is renamed into place,
    so a stopped campaign leaves a record that names every file present: a chunk listed but absent was never
    finished, a file present but unlisted or changed is refused.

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
    held
        ``campaign.json``'s content (the identity, the task size, the files' hashes).
    """

    def __init__(
        self,
        folder: Path,
        campaign: Campaign,
        task: int,
        done_tasks: set[int] | None = None,
        held: dict[str, Any] | None = None,
    ):
        self.folder, self.campaign, self.task = folder, campaign, task
        self.done_tasks = done_tasks if done_tasks is not None else set()
        self.held = held if held is not None else {**identity(campaign), "task": task, "files": {}}
        self.sealed = self.held.pop("sealed", True) is not False  # False: a folder written before seals
        self.created = False  # by this Store.open: removed again if the campaign stops before its first chunk
        self._added = False

    @property
    def files(self) -> dict[str, str]:
        """Each sealed file (its path in the folder) and its SHA-256."""
        return self.held.setdefault("files", {})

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
        if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
            raise ValueError(f"--out: {folder} is a file or a link, not a folder")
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
            store = cls(folder, campaign, held["task"], held=held)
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
        store = cls(folder, campaign, task)
        store._write_stamp()  # last: the folder is whole
        store.created = True
        return store

    def remove_if_unused(self) -> None:
        """Remove a folder this Store created when no task finished in it: the files it wrote, nothing else."""
        if not self.created or self.done_tasks:
            return
        names = ["campaign.json", "campaign.toml", "gains.toml"]
        if self.campaign.extends is not None:
            names.append(self.campaign.extends[0])
        for name in names:
            path = self.folder / name
            if path.is_file() and not path.is_symlink():
                path.unlink()
        for sub in ("chunks", "series", ""):
            try:
                os.rmdir(self.folder / sub)
            except OSError:
                pass

    def _write_stamp(self) -> None:
        _write_whole(self.folder / "campaign.json", seal_text(json.dumps(self.held, indent=1)))

    def _seal(self, name: str, data: bytes | None) -> None:
        """Record ``name``'s hash (None: forget it) in ``campaign.json``, before the file itself is written."""
        if data is None:
            self.files.pop(name, None)
        else:
            self.files[name] = content_seal(data)
        self._write_stamp()

    def read_sealed(self, name: str) -> bytes:
        """The bytes of the sealed file ``name`` (a path in the folder), verified against ``campaign.json``.

        Parameters
        ----------
        name
            E.g. ``"runs.parquet"``, ``"chunks/part-0000000-0001024.parquet"``.
        """
        data = read_bytes(self.folder / name, MAX_FILE_BYTES, "campaign's file")
        if self.sealed:
            if name not in self.files:
                raise ValueError(f"{self.folder / name}: not sealed in campaign.json: not written by this campaign")
            verify_content(data, self.files[name], str(self.folder / name))
        return data

    def verify(self, derived: bool = True, chunks: bool = True) -> None:
        """Check every sealed file and that no chunk or series is there that the record does not seal.

        A file the record lists but that is absent is fine for a chunk (never finished) and is refused for the
        merged rows and ``retained.json`` only when the caller reads them (:meth:`read_sealed`).

        Parameters
        ----------
        derived
            Check ``runs.parquet`` and ``retained.json`` too (a resume does not: it makes them again from the
            verified chunks when they are not as sealed).
        chunks
            Check the chunks' bytes too (:meth:`check_chunks` does not: it checks each one as it reads it, so
            that a resume reads each chunk once).
        """
        for name, key in (("campaign.toml", "text"), ("gains.toml", "gains")):
            held = self.held.get(key)
            path = self.folder / name
            if held is None and not path.exists():
                continue
            if held is None or read_bytes(path, STAMP_BYTES, "campaign file").decode("utf-8", "replace") != held:
                raise ValueError(f"{path}: not the file campaign.json holds: the folder was edited")
        if not self.sealed:
            return
        for name in sorted(self.files):
            if (not derived and name in DERIVED) or (not chunks and name.startswith("chunks/")):
                continue
            if (self.folder / name).exists() or (self.folder / name).is_symlink():
                self.read_sealed(name)
        for sub, pattern in (("chunks", CHUNK_NAME), ("series", SERIES_NAME)):
            for path in sorted((self.folder / sub).iterdir()) if (self.folder / sub).is_dir() else ():
                if pattern.fullmatch(path.name) and f"{sub}/{path.name}" not in self.files:
                    raise ValueError(f"{path}: not sealed in campaign.json: not written by this campaign; remove it")

    def expected_inputs(self) -> set[str]:
        """The input columns every row has."""
        out = set()
        for d in self.campaign.dispersions:
            out |= {f"in.{d.key}"} if d.width == 1 else {f"in.{d.key}[{j}]" for j in range(d.width)}
        return out

    def check_chunks(self) -> set[int]:
        """Check every chunk file; the first runs of the tasks they hold.

        Each chunk's bytes must be those ``campaign.json`` sealed, and it is read once (its ``run`` and ``seed``
        columns and its schema): its name must be one of the campaign's tasks, its rows exactly that task's runs
        in order, each seed the one the campaign draws for the run and its input columns the campaign's.  The
        scratch file of a writer that was killed (``.<chunk>.<pid>``, its pid gone) is removed; nothing else is.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        tasks = dict(task_ranges(self.campaign.runs, self.task))
        want = self.expected_inputs()
        done = set()
        legacy = not self.sealed
        self.verify(derived=False, chunks=False)  # each chunk's bytes are checked below, as it is read
        for path in sorted((self.folder / "chunks").iterdir()):
            if path.name.startswith("."):
                _remove_dead_scratch(path)
                continue
            m = CHUNK_NAME.fullmatch(path.name)
            where = f"{self.folder.name}/chunks/{path.name}"
            if m is None or tasks.get(int(m[1])) != int(m[2]):
                raise ValueError(
                    f"{where}: not a chunk of this campaign (its tasks are part-FIRST-END of "
                    f"{self.task} runs): remove it to resume"
                )
            first, end = int(m[1]), int(m[2])
            if path.is_symlink() or not path.is_file():
                raise ValueError(f"{where}: not a regular file: remove it to resume")
            data = self.read_sealed(f"chunks/{path.name}")
            try:
                table = pq.read_table(pa.BufferReader(data), columns=["run", "seed"])
                names = set(pq.read_schema(pa.BufferReader(data)).names)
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
            if legacy:
                self.files[f"chunks/{path.name}"] = content_seal(data)
            done.add(first)
        for name in [n for n in self.files if n.startswith("chunks/")]:
            if not (self.folder / name).exists():  # sealed, then stopped before it was written: run again
                self.files.pop(name)
        if legacy:  # sealed from now on, as the structural checks above found it
            for name in ("runs.parquet", "retained.json"):
                if (self.folder / name).is_file():
                    self.files[name] = content_seal(read_bytes(self.folder / name, MAX_FILE_BYTES))
            for path in sorted((self.folder / "series").glob("run-*.parquet")):
                self.files[f"series/{path.name}"] = content_seal(read_bytes(path, MAX_FILE_BYTES))
            self.sealed = True
            self._write_stamp()
        return done

    def add(self, first: int, end: int, rows: list[dict]) -> None:
        """Store a finished task's rows as its chunk (sealed, then written whole).

        Parameters
        ----------
        first, end
            The task's range of runs.
        rows
            One per run, in order.
        """
        if [r["run"] for r in rows] != list(range(first, end)):
            raise RuntimeError(f"task {first}..{end - 1}: its rows are not its runs")  # a bug, never an input
        name = f"chunks/part-{first:07d}-{end:07d}.parquet"
        data = _parquet_rows(rows)
        self._seal(name, data)
        _write_whole(self.folder / name, data)
        self.done_tasks.add(first)
        self._added = True

    def summary(self) -> tuple[int, int]:
        """Runs stored and runs passed (``runs.parquet``'s ``passed`` column, verified)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        if not (self.folder / "runs.parquet").exists():
            return 0, 0
        table = pq.read_table(pa.BufferReader(self.read_sealed("runs.parquet")), columns=["passed"])
        passed = table.column("passed").to_numpy(zero_copy_only=False)
        return len(passed), int(passed.sum())

    def runs(self) -> pd.DataFrame:
        """Every stored row, by run (``runs.parquet``, or the chunks before it is merged), verified."""
        if (self.folder / "runs.parquet").exists() and not self._added:
            return pd.read_parquet(io.BytesIO(self.read_sealed("runs.parquet")))
        parts = sorted(p for p in (self.folder / "chunks").glob("part-*.parquet"))
        if not parts:
            return pd.DataFrame({"run": []})
        frames = [pd.read_parquet(io.BytesIO(self.read_sealed(f"chunks/{p.name}"))) for p in parts]
        return pd.concat(frames, ignore_index=True).sort_values("run").reset_index(drop=True)

    def merge(self) -> None:
        """Write ``runs.parquet``: the chunks in order, one at a time, with the metadata; sealed.

        A resume that added nothing and finds ``runs.parquet`` as sealed leaves it as it is; one that is not
        as sealed (a stop between its seal and its rename) is merged again from the verified chunks.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        target = self.folder / "runs.parquet"
        parts = sorted(
            (self.folder / "chunks").glob("part-*.parquet"), key=lambda p: int(CHUNK_NAME.fullmatch(p.name)[1])
        )
        if not self._added and target.is_file() and "runs.parquet" in self.files:
            try:
                self.read_sealed("runs.parquet")
                return
            except ValueError:  # not as sealed: written again below, from the verified chunks
                pass
        if not parts:
            return
        tables = {p: pa.BufferReader(self.read_sealed(f"chunks/{p.name}")) for p in parts}
        schema = pa.unify_schemas([pq.read_schema(tables[p]) for p in parts], promote_options="permissive")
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
                tables[p].seek(0)
                table = pq.read_table(tables[p])
                columns = [
                    table.column(f.name).cast(f.type) if f.name in table.column_names else pa.nulls(len(table), f.type)
                    for f in schema
                ]
                writer.write_table(pa.Table.from_arrays(columns, schema=schema))
        self._seal("runs.parquet", read_bytes(tmp, MAX_FILE_BYTES))
        os.replace(tmp, target)
        self._added = False

    def retained(self) -> dict[int, list[str]]:
        """The runs whose series the campaign keeps, and why (:func:`retained_of` ``runs.parquet``'s rows)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        if not (self.folder / "runs.parquet").exists():
            return {}
        data = self.read_sealed("runs.parquet")
        names = pq.read_schema(pa.BufferReader(data)).names
        df = pd.read_parquet(io.BytesIO(data), columns=retention_columns(self.campaign, names))
        return retained_of(self.campaign, df)

    def series_path(self, i: int) -> Path:
        """Where run ``i``'s retained series is."""
        return self.folder / "series" / f"run-{i:07d}.parquet"

    def missing_series(self) -> list[int]:
        """The retained runs with no series file (to make, or to report)."""
        return [i for i in self.retained() if not self.series_path(i).exists()]

    def add_series(self, i: int, data: bytes | str) -> None:
        """Store run ``i``'s series (Parquet bytes; sealed, then written), or note why it has none (it raised)."""
        if isinstance(data, bytes):
            self._seal(f"series/{self.series_path(i).name}", data)
            _write_whole(self.series_path(i), data)

    def write_retained(self) -> None:
        """Write ``retained.json`` (run → why, and whether its series is there); remove the series this campaign
        wrote that are no longer retained (sealed, as sealed); nothing else in ``series/`` is touched."""
        why = self.retained()
        for path in (self.folder / "series").glob("run-*.parquet"):
            m = SERIES_NAME.fullmatch(path.name)
            name = f"series/{path.name}"
            if m is None or int(m[1]) in why or name not in self.files or path.is_symlink() or not path.is_file():
                continue
            if content_seal(read_bytes(path, MAX_FILE_BYTES)) == self.files[name]:
                path.unlink()
                self._seal(name, None)
        record = {str(i): {"why": w, "series": self.series_path(i).exists()} for i, w in why.items()}
        data = json.dumps(record, indent=1).encode()
        target = self.folder / "retained.json"
        current = read_bytes(target, STAMP_BYTES) if target.is_file() and not target.is_symlink() else None
        if self.files.get("retained.json") != content_seal(data) or current != data:
            self._seal("retained.json", data)
            _write_whole(self.folder / "retained.json", data)


STAMP_BYTES = 16 * 2**20  # a campaign.json or retained.json larger than this is not one the runner wrote


def read_record(path: Path) -> Any:
    """A JSON record of the folder (``campaign.json``, ``retained.json``): a regular file under
    :data:`STAMP_BYTES` (never a FIFO or a device, which would hang or never end), depth-bounded, parsed.

    Parameters
    ----------
    path
        The file.
    """
    return read_json(path, STAMP_BYTES, "campaign's record")


def _read_stamp(folder: Path) -> dict[str, Any]:
    path = folder / "campaign.json"
    try:
        data = read_bytes(path, STAMP_BYTES, "campaign's record")
        sealed = unseal_text(data, str(path))
        held = read_record(path) if not sealed else json.loads(data.decode("utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: damaged ({exc}); not a campaign's results folder") from None
    if not isinstance(held, dict) or not isinstance(held.get("runs"), int) or not isinstance(held.get("seed"), int):
        raise ValueError(f"{path}: damaged (no runs or seed); not a campaign's results folder")
    held.pop("seal", None)
    held.pop("sealed", None)  # only a folder without a seal is read as one written before seals
    if not sealed:
        warn_unsealed("campaign folder")
        held["sealed"] = False
    elif not isinstance(held.get("files"), dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in held["files"].items()
    ):
        raise ValueError(f"{path}: sealed but its files' hashes are damaged; not a campaign's results folder")
    return held


def _remove_dead_scratch(path: Path) -> None:
    """Remove ``path`` when it is a scratch file :func:`_write_whole` left (``.<name>.<pid>``, its writer gone)."""
    m = SCRATCH_NAME.fullmatch(path.name)
    if m is None or path.is_symlink() or not path.is_file():
        return
    pid = int(m[2])
    if pid == os.getpid():
        return
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        path.unlink(missing_ok=True)
    except PermissionError:
        pass


def saved_campaign(folder: str | Path) -> Campaign:
    """The campaign a results folder holds, as it was run (its size, seed and gains), checked against its record
    and every file's seal.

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
    return saved_store(folder).campaign


def saved_store(folder: str | Path) -> Store:
    """The :class:`Store` of a finished or stopped campaign's folder, to read: its record and every seal checked.

    Parameters
    ----------
    folder
        A campaign's results folder.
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
    store = Store(folder, campaign, held.get("task", TASK), held=held)
    store.verify()
    return store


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
    units, df.attrs = df.attrs, {}  # a column taken from a frame with attrs deep-copies them, at every column
    columns = {"t": pa.array(df.index.to_numpy())}
    for name in df.columns:
        values = df[name].to_numpy()
        if values.dtype == np.float64:
            values = values.astype(np.float32)
        elif values.dtype.kind == "i":
            values = values.astype(np.int8 if np.abs(values).max(initial=0) < 128 else np.int32)
        columns[name] = pa.array(values).dictionary_encode() if name == "phase" else pa.array(values)
    # Straight to Arrow (pandas' own conversion costs as much as the compression); the units where pandas keeps a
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
