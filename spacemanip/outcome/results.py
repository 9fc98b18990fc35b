"""A run's results: its time histories, events and metrics; saved to a folder and loaded back.

:class:`Result` is what :func:`spacemanip.simulate` returns.  ``save`` writes ``timeseries.parquet`` (every
signal, float64, so a load gives the same numbers; ``timeseries.csv`` beside it on request), ``run.json``
(scenario, parameters, gains, metrics, events, and the seal of every file) and the paper's figures and the
dashboard; :meth:`Result.load` reads them back and believes nothing it cannot verify: the seals, the schema,
and the metrics and verdict measured again on the series.

It is the one home of a run's record, both ways (the columns, the save, the checked load), so that nothing
else reads or writes a run's files; its figures' and its replay's entry points stay beside it.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from spacemanip.config.gains import Gains, gains_from_toml_dict
from spacemanip.config.scenario import Scenario
from spacemanip.errors import Event
from spacemanip.model.layout import Variant, variant
from spacemanip.model.reading import MAX_JSON_DEPTH, json_depth, read_bytes
from spacemanip.outcome.metrics import check_remeasured, evaluate
from spacemanip.outcome.records import SampledRun, push_start, run_records, sole_tilt
from spacemanip.outcome.storage import check_output_folder as _check_folder
from spacemanip.outcome.storage import (
    content_seal,
    folder_writer,
    seal_text,
    unseal_text,
    verify_content,
    warn_unsealed,
)
from spacemanip.outcome.verdict import Verdict

__all__ = [
    "Result",
    "check_output_folder",
    "result_from_records",
]


# Columns of the time series beside q and z (whose columns are the run's variant's: :func:`_vectors`).
_OTHER_VECTORS = (
    ("commands", ("tau0_x", "tau0_y", "tau0_z", "tau1", "f2"), ("N m",) * 4 + ("N",)),
    ("force", ("force_normal", "force_tangential"), ("N", "N")),
    ("ee_position", ("ee_x", "ee_y", "ee_z"), ("m",) * 3),
    ("contact_impulse", ("impulse_x", "impulse_y", "impulse_z"), ("N s",) * 3),
)
_LENGTHS = {"x", "y", "z", "d", "vx", "vy", "vz", "d_dot"}  # the rest of q and z: quaternion or angles, and rates


def _vectors(v: Variant) -> tuple[tuple[str, tuple[str, ...], tuple[str, ...]], ...]:
    """The series' vector columns: (attribute, column names, units), q's and z's named by the variant ``v``."""
    q_units = tuple("m" if n in _LENGTHS else "" if n.startswith("q") else "rad" for n in v.coordinates)
    z_units = tuple("m/s" if n in _LENGTHS else "rad/s" for n in v.velocities)
    return (("q", v.coordinates, q_units), ("z", v.velocities, z_units), *_OTHER_VECTORS)


_SCALARS = (
    ("force_lateral", "N"),
    ("ee_tilt", "rad"),
    ("contacts", ""),
    ("slipping", ""),
    ("slid", "m"),
    ("saturated", ""),
    ("phase", ""),
)


@dataclass
class Result(SampledRun):
    """Time histories of one run, its events and its metrics.

    Arrays are sampled at the force sensor's rate.  ``force`` is the push on
    the surface, [normal (into it, positive), tangential along the fall line];
    positions are inertial; ``joints`` = [θ1, d, φ].

    Parameters
    ----------
    scenario, gains
        What ran (gains None for a user's controller).
    t, q, z
        Times and states (Eq. 1).
    commands, saturated
        The commands applied and whether an actuator saturated.
    force, force_lateral
        The push: [normal, along the fall line] and across the slope, N.
    ee_position, ee_tilt
        The contact point (inertial) and the sole's tilt from the surface (rad).
    contacts, slipping, slid
        Rim points touching, any slipping, the most slid (m).
    phase
        The controller's phase per sample.
    events
        The discrete events.
    peak_force
        The push's peak, between samples too, N.
    contact_impulse
        ∫ the surface's force dt.
    stop_peak
        How far each joint went past its travel.
    final_contact_state
        The contact at the end.
    depth_peak
        The deepest the lowest rim point went below the surface at a sample, m (≥ 0), reduced by the compliant
        drivers as they record (None: :func:`spacemanip.outcome.metrics.rigid_contact_checks` computes it from ``q``).
    metrics
        Metrics (:func:`spacemanip.outcome.metrics.evaluate`).
    verdict
        The paper's verdict on the run (:class:`spacemanip.outcome.verdict.Verdict`), judged with the metrics.
    timing
        A real-time run's (``spacemanip hil``): per sample, how late it started and its compute time, s.
    wire
        A run served over UDP (``spacemanip hil --plant-only``): packets sent, accepted, refused by reason.
    """

    scenario: Scenario
    gains: Gains | None  # None for a user's controller
    t: np.ndarray
    q: np.ndarray
    z: np.ndarray
    commands: np.ndarray
    saturated: np.ndarray
    force: np.ndarray
    force_lateral: np.ndarray
    ee_position: np.ndarray
    ee_tilt: np.ndarray
    contacts: np.ndarray
    slipping: np.ndarray
    slid: np.ndarray
    phase: np.ndarray
    events: list[Event]
    peak_force: float
    contact_impulse: np.ndarray  # ∫ (surface's force on the robot) dt, inertial
    stop_peak: np.ndarray  # [θ1, d, φ]: the most each joint went past its travel (between samples too), ≥ 0
    final_contact_state: Any = None  # the contact's state at the end (anchors, modes): to restart or linearize
    depth_peak: float | None = None  # the compliant drivers' reduction of the rim's depth at the samples, m
    metrics: dict[str, Any] = field(default_factory=dict)
    verdict: Verdict = field(default_factory=Verdict)  # no entries: never judged, never passed
    timing: dict[str, np.ndarray] | None = None  # a real-time run's: per sample "late" and "compute", s
    wire: dict[str, Any] | None = None  # a run served over UDP: the wire's statistics (spacemanip.hil.udp)

    def __repr__(self) -> str:
        verdict = "PASS" if self.verdict.passed else "FAIL"
        return (
            f"Result({self.scenario.contact_model}, k = {self.scenario.surface.stiffness:.3g} N/m, "
            f"{self.t[-1]:.3g} s, {len(self.t)} samples, {len(self.events)} events, verdict {verdict})"
        )

    def __getattr__(self, name: str) -> Any:
        # Only for a missing attribute: a series result_from_records left to be built when first read.
        build = _LAZY_SERIES.get(name)
        given = self.__dict__.get("_series_from")
        if build is None or given is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        value = build(self.scenario, given)
        self.__dict__[name] = value
        return value

    def tilt_at(self, i: int) -> float:
        """The sole's signed tilt from the surface at sample ``i``, rad."""
        return float(self.ee_tilt[i])

    def push_start_sample(self, touchdown: int) -> int | None:
        """The push's first sample: the controller's first ``"push"`` label (a controller that labels no phase
        pushes from ``touchdown``, a sample index); None when it never pushed."""
        return push_start(self.phase == "push", bool(np.any(self.phase != "")), touchdown)

    def to_dataframe(self):
        """The time histories as a pandas DataFrame indexed by time (s); units in ``df.attrs["units"]``."""
        import pandas as pd

        columns, units = {}, {}
        for attr, names, unit in _vectors(self.variant):
            values = getattr(self, attr)
            for i, (name, u) in enumerate(zip(names, unit)):
                columns[name], units[name] = values[:, i], u
        for attr, unit in _SCALARS:
            columns[attr], units[attr] = getattr(self, attr), unit
        df = pd.DataFrame(columns, index=pd.Index(self.t, name="t"))
        df.attrs["units"] = {"t": "s", **units}
        return df

    def save(self, folder: str | Path, csv: bool = False, figures: dict | None = None) -> list[Path]:
        """Write ``timeseries.parquet``, ``run.json`` (scenario, parameters, gains, metrics, events) and the plots.

        The series is Parquet, float64 (the same numbers a load gives back); ``csv`` adds ``timeseries.csv``
        (17 significant digits) for a user's own tools.  ``run.json`` seals every file the save writes (their
        SHA-256) and itself (:func:`spacemanip.outcome.storage.seal_text`; keyed with ``SPACEMANIP_SEAL_KEY``).
        The run is written into a fresh scratch folder beside ``folder`` and renamed into place whole (a
        previous run there is renamed away first): a reader sees the old run, the new one, or none, never a mix.
        A second writer to the same folder is refused while the first holds its lock.

        Parameters
        ----------
        folder
            Where the run goes: a new folder, or one a previous save wrote (its record recognized).
        csv
            Also write the series as ``timeseries.csv``.
        figures
            Further figures to save with the run and seal with it: file name (one of :data:`HIL_FILES`) → figure.

        Raises
        ------
        ValueError
            When ``folder`` cannot take a run (see :func:`check_output_folder`).
        FileExistsError
            When another process is saving into ``folder``.
        """
        if not isinstance(csv, bool):
            raise TypeError(f"csv: expected True or False, got {type(csv).__name__} {csv!r}")
        for name in figures or {}:
            if name not in HIL_FILES:
                raise ValueError(
                    f"figures: {name!r} is not a file a run's folder holds (one of {', '.join(HIL_FILES)})"
                )
        folder = check_output_folder(folder)
        with folder_writer(folder, OWNED_FILES, recheck=check_output_folder) as scratch:
            written = self._write(scratch, csv, figures or {})
        return sorted(folder / name for name in written)

    def _write(self, scratch: Path, csv: bool, figures: dict) -> list[str]:
        import matplotlib.pyplot as plt

        files: dict[str, bytes] = {SERIES_FILE: series_parquet(self)}
        if csv:
            buf = io.StringIO()
            self.to_dataframe().to_csv(buf, float_format="%.17g")
            files[CSV_FILE] = buf.getvalue().encode()
        figs = {
            **dict(zip(("force.png", "positions.png"), self.plot())),
            "dashboard.png": self.plot("dashboard"),
            **figures,
        }
        if self.timing is not None:
            import pandas as pd

            timing = {"t": self.t, "late_s": self.timing["late"], "compute_s": self.timing["compute"]}
            files["timing.csv"] = pd.DataFrame(timing).to_csv(index=False, float_format="%.9g").encode()
            from spacemanip.view.plots import plot_timing  # the presentation layer, loaded when a run is drawn

            figs["timing.png"] = plot_timing(self)
        for name, fig in figs.items():
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=90 if name == "dashboard.png" else 120)
            if name in ("force.png", "positions.png", "dashboard.png", "timing.png"):
                plt.close(fig)
            files[name] = buf.getvalue()
        record = {
            "scenario": self.scenario.to_dict(),
            "gains": self.gains.to_toml_dict() if self.gains is not None else None,
            # which gains flew: their content's hash (Gains.digest) and the file they were read from, if any
            "gains_source": self.gains.provenance() if self.gains is not None else None,
            "metrics": self.metrics,
            "verdict": self.verdict.to_record(),
            "events": [{"t": e.t, "kind": e.kind, "detail": e.detail} for e in self.events],
            "peak_force": self.peak_force,
            "stop_peak": list(self.stop_peak),
            # what Result.load checks before it believes a file belongs to this record
            "timeseries": {"file": SERIES_FILE, "rows": len(self.t), "bytes": len(files[SERIES_FILE])},
            "files": {name: {"bytes": len(data), "sha256": content_seal(data)} for name, data in sorted(files.items())},
        }
        if self.wire is not None:
            record["wire"] = self.wire
        for name, data in files.items():
            (scratch / name).write_bytes(data)
        (scratch / "run.json").write_bytes(seal_text(json.dumps(_jsonable(record), indent=2)))
        return ["run.json", *files]

    @classmethod
    def load(cls, folder: str | Path) -> Result:
        """A run written by :meth:`save`: time series, scenario, parameters, gains, metrics and events, verified.

        ``run.json``'s seal is checked against its bytes, the series' against the SHA-256 it recorded (every
        other file the save sealed too), the scenario and gains go through the schema again, and the metrics and
        the verdict are measured again on the series (:func:`spacemanip.metrics.evaluate`): a record whose
        stored ones disagree is refused.  A record saved before seals (``timeseries.csv``, no ``"seal"``) loads
        with a warning, once.

        Parameters
        ----------
        folder
            The run's folder, or its ``run.json``.

        Raises
        ------
        FileNotFoundError
            When ``run.json`` or the series is missing.
        ValueError
            When a file is damaged, changed since it was sealed, or is not the one the record was saved with, or
            the stored metrics or verdict are not the series'; in one line naming the file.
        """
        folder = Path(folder)
        if folder.name == "run.json" and not folder.is_dir():
            folder = folder.parent
        data = read_bytes(folder / "run.json", MAX_RECORD_BYTES, "run's record")
        sealed = unseal_text(data, str(folder / "run.json"))
        record = _parse_record(data, folder / "run.json")
        if not sealed:
            warn_unsealed("run")
        files = record.get("files") if sealed else None
        if sealed and not isinstance(files, dict):
            raise ValueError(f"{folder / 'run.json'}: sealed but lists no files: not a run saved by Result.save")
        name = SERIES_FILE if files is not None and SERIES_FILE in files else CSV_FILE
        kept = record.get("timeseries")
        limit = kept.get("bytes") if isinstance(kept, dict) else None
        limit = limit if isinstance(limit, int) and not isinstance(limit, bool) and limit >= 0 else MAX_SERIES_BYTES
        try:
            size = os.stat(folder / name).st_size
        except OSError:
            size = None  # missing or unreadable: said by read_bytes
        if files is not None and size is not None and size != limit:
            raise ValueError(
                f"{folder / name}: changed since it was written ({size:,} bytes, its record sealed {limit:,}): refused"
            )
        series = read_bytes(folder / name, min(limit, MAX_SERIES_BYTES), "run's series")
        if files is not None:
            for other, entry in files.items():
                if not isinstance(entry, dict) or not isinstance(other, str) or other not in OWNED_FILES:
                    raise ValueError(f"{folder / 'run.json'}: its files' seals are damaged: refused")
                got = series if other == name else read_bytes(folder / other, MAX_SERIES_BYTES, "run's file")
                verify_content(got, entry.get("sha256"), str(folder / other))
        elif isinstance(kept, dict):
            digest = hashlib.sha256(series).hexdigest()
            if len(series) != kept.get("bytes") or digest != kept.get("sha256"):
                raise ValueError(
                    f"{folder / name}: {len(series)} bytes, SHA-256 {digest[:12]}…; run.json recorded "
                    f"{kept.get('bytes')} bytes, {str(kept.get('sha256'))[:12]}…: the series was truncated, edited or "
                    "is another run's"
                )
        if name == CSV_FILE:
            warn_unsealed("run series in CSV")
        try:
            df = _read_series(series, name)
            if isinstance(kept, dict) and len(df) != kept.get("rows"):
                raise ValueError(f"{len(df)} rows, run.json recorded {kept.get('rows')}")
            result = cls._from_record(record, df)
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise ValueError(f"{folder}: not a run saved by Result.save ({type(exc).__name__}: {exc})") from None
        except Exception as exc:  # pyarrow's and pandas' errors for a damaged file have no common base
            raise ValueError(f"{folder / name}: damaged ({type(exc).__name__}: {exc})") from None
        check_remeasured(result, str(folder / "run.json"))
        return result

    @classmethod
    def _from_record(cls, record: dict, df) -> Result:
        gains = _recorded_gains(record)
        scenario = Scenario.from_dict(record["scenario"], gains)
        v = variant(scenario.params.compliance.axes)
        arrays = {attr: df[list(names)].to_numpy(dtype=float) for attr, names, _ in _vectors(v)}
        kinds = {"contacts": int, "slipping": bool, "saturated": bool, "phase": str}
        scalars = {attr: df[attr].to_numpy(dtype=kinds.get(attr, float)) for attr, _ in _SCALARS}
        metrics = record["metrics"]
        if "verdict" not in record and "verdict" in metrics:  # the verdict was a dict of booleans in the metrics
            raise ValueError("saved before the verdict had limits and measured values: run its case again")
        _restore_infinities(metrics)
        return cls(
            scenario=scenario,
            gains=gains,
            t=df.index.to_numpy(dtype=float),
            **arrays,
            **scalars,
            events=[Event(e["t"], e["kind"], e["detail"]) for e in record["events"]],
            peak_force=float(record["peak_force"]),
            stop_peak=np.array(record["stop_peak"], dtype=float),
            metrics=metrics,
            verdict=Verdict.from_record(record["verdict"]),
            wire=record.get("wire"),
        )

    def plot(self, kind: str = "paper", show: bool = False):
        """The run's figures: ``"paper"``, Figs. 3 and 4 (two figures); ``"dashboard"``, every signal by its bound.

        Parameters
        ----------
        kind
            ``"paper"`` or ``"dashboard"``.
        show
            Show the figures (else draw off screen).
        """
        # The presentation layer above this one, loaded only when a run is drawn: the record does not depend on it.
        from spacemanip.view.plots import plot_dashboard, plot_result

        if kind == "paper":
            return plot_result(self, show=show)
        if kind == "dashboard":
            return plot_dashboard(self, show=show)
        raise ValueError(f"plot: kind must be 'paper' or 'dashboard', got {kind!r}")

    def animate(self, path: str | Path, title: str = "") -> Path:
        """Write the 3D replay of this run: an ``.html`` page (three.js, self-contained), or an ``.mp4``/``.gif``.

        Parameters
        ----------
        path
            The file; ``.html`` for the page, ``.mp4`` or ``.gif`` for a video.
        title
            The page's heading (default: the scenario in a line).
        """
        # The presentation layer above this one, loaded only when a run is animated.
        from spacemanip.view.replay import write_replay, write_video

        suffix = Path(path).suffix.lower()
        if suffix in (".mp4", ".gif"):
            return write_video(self, path)
        if suffix != ".html":
            raise ValueError(f"animate: {Path(path).name} must end in .html, .mp4 or .gif")
        return write_replay(self, path, title)


SERIES_FILE = "timeseries.parquet"  # a run's series: Parquet, float64
CSV_FILE = "timeseries.csv"  # the user's option (save(csv=True)); the series of a record saved before Parquet
RUN_FILES = ("dashboard.png", "force.png", "positions.png", "run.json", SERIES_FILE)  # what a saved run holds
REPLAY_FILES = ("replay.html", "replay.mp4", "replay.gif")  # what `spacemanip animate` adds to a run's folder
TIMING_FILES = ("timing.csv", "timing.png")  # and a real-time run's besides
HIL_FILES = ("realtime_vs_offline.png",)  # and the one `spacemanip hil` adds beside them
OWNED_FILES = (*RUN_FILES, CSV_FILE, *TIMING_FILES, *HIL_FILES, *REPLAY_FILES)  # all a run's folder may hold
MAX_RECORD_BYTES = 64 * 2**20  # a run.json is tens of kB (its events); 64 MiB is past any the toolkit writes
MAX_SERIES_BYTES = 8 * 2**30  # past any series a run's record budget allows (a sixth of a large machine's memory)


def _parse_record(data: bytes, path: Path) -> dict:
    """A run's ``run.json`` parsed (depth-bounded), or a ``ValueError`` when it is not a run's record."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a run's record (not UTF-8: {exc.reason} at byte {exc.start})") from None
    if json_depth(text) > MAX_JSON_DEPTH:
        raise ValueError(f"{path}: not a run's record (nested deeper than {MAX_JSON_DEPTH})")
    try:
        record = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ValueError(f"{path}: not a run's record ({exc})") from None
    if not isinstance(record, dict):
        raise ValueError(f"{path}: not a run's record (a JSON {type(record).__name__}, not an object)")
    return record


def series_parquet(result: Result) -> bytes:
    """A run's time series as Parquet: every column float64 but the counts, flags and phase labels (exact).

    Parameters
    ----------
    result
        The run.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    df = result.to_dataframe()
    units, df.attrs = df.attrs, {}
    columns = {"t": pa.array(df.index.to_numpy(dtype=np.float64))}
    for name in df.columns:
        columns[name] = pa.array(df[name].to_numpy())
    table = pa.table(columns, metadata={b"spacemanip.units": json.dumps(units["units"]).encode()})
    buf = io.BytesIO()
    pq.write_table(table, buf, compression="zstd")
    return buf.getvalue()


def _read_series(data: bytes, name: str):
    """The series' bytes as a DataFrame indexed by ``t``: Parquet, or an older record's CSV."""
    import pandas as pd

    if name == CSV_FILE:
        return pd.read_csv(io.BytesIO(data), index_col="t", keep_default_na=False)
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pq.read_table(pa.BufferReader(data))
    for column, kind in zip(table.column_names, table.schema.types):
        if column != "phase" and not (
            pa.types.is_floating(kind) or pa.types.is_integer(kind) or pa.types.is_boolean(kind)
        ):
            raise ValueError(f"column {column} holds {kind}, not numbers")
    return table.to_pandas().set_index("t")


def _recognize(folder: Path) -> str | None:
    """Why ``folder`` (not empty) is not a run's folder a save wrote, or None: its ``run.json`` is a run's record,
    its seal checked when it has one."""
    path = folder / "run.json"
    try:
        data = read_bytes(path, MAX_RECORD_BYTES, "run's record")
        unseal_text(data, str(path))
        record = _parse_record(data, path)
    except FileNotFoundError:
        return "no run.json"
    except ValueError as exc:
        return str(exc)
    if not {"scenario", "metrics", "verdict", "events"} <= record.keys():
        return f"{path} is not a run's record"
    return None


def check_output_folder(folder: str | Path) -> Path:
    """``folder`` as a place a run can be saved to, or a ``ValueError`` saying why not (before anything runs).

    Parameters
    ----------
    folder
        The ``--out`` folder: new, or one a previous save wrote (its files only, each a regular file, and its
        ``run.json`` a run's record).
    """
    return _check_folder(folder, OWNED_FILES, recognize=_recognize)


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        f = float(x)
        return f if math.isfinite(f) else ("inf" if f > 0 else "-inf" if f < 0 else "nan")
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _recorded_gains(record: dict) -> Gains | None:
    """The gains ``run.json`` recorded, checked against the hash recorded beside them (their file name restored).

    A record saved before the hash was kept has none to check.
    """
    if record["gains"] is None:
        return None
    gains = gains_from_toml_dict(record["gains"])
    source = record.get("gains_source")
    if source is None:
        return gains
    if not isinstance(source, dict) or not isinstance(source.get("file"), (str, type(None))):
        raise ValueError(f"gains_source: expected {{'sha256': ..., 'file': ...}}, got {source!r}")
    if source.get("sha256") != gains.digest:
        raise ValueError(
            f"gains_source.sha256: the recorded gains hash to {gains.digest[:19]}…, run.json says "
            f"{str(source.get('sha256'))[:19]}…: the gains were edited or are another run's"
        )
    return gains.from_file(source["file"])


def _restore_infinities(d: dict) -> None:
    """JSON has no infinity: :func:`_jsonable` wrote it as a string; put the float back."""
    for k, v in d.items():
        if isinstance(v, dict):
            _restore_infinities(v)
        elif v in ("inf", "-inf", "nan"):
            d[k] = float(v)


@dataclass(frozen=True)
class _SeriesSource:
    """What a Result's series that no metric reads are built from, when first read (:data:`_LAZY_SERIES`)."""

    sole: np.ndarray  # the sole's normal per sample (inertial)
    fric: np.ndarray  # per sample: rim points touching, any slipping, the most slid
    phase_labels: np.ndarray  # the phases' labels by code, or per sample when phase_codes is None
    phase_codes: np.ndarray | None


#: The series of a :class:`Result` that :func:`result_from_records` builds only when they are first read (its
#: metrics do not read them: :func:`spacemanip.outcome.records.run_records` is what they are measured on), each by the
#: formula an eager build used, so the values are the same bit for bit.
_LAZY_SERIES = {
    "ee_tilt": lambda scenario, given: sole_tilt(scenario.surface, given.sole),  # RunRecords.tilt_at's formula
    "slipping": lambda scenario, given: given.fric[:, 1] > 0.5,
    "phase": lambda scenario, given: (
        given.phase_labels if given.phase_codes is None else given.phase_labels[given.phase_codes]
    ),
}


def result_from_records(
    scenario: Scenario,
    gains: Any,
    robot,
    *,
    x: np.ndarray,
    u: np.ndarray,
    saturated: np.ndarray,
    contact_force: np.ndarray,
    fric: np.ndarray,
    phase: np.ndarray,
    events: list[Event],
    peak: float,
    foot: np.ndarray | None = None,
    stop_peak: np.ndarray | None = None,
    final_contact_state: Any = None,
    timing: dict[str, np.ndarray] | None = None,
    depth_peak: float | None = None,
    phase_codes: np.ndarray | None = None,
) -> Result:
    """The :class:`Result` of a run from its per-sample records, its metrics and verdict judged: the one builder.

    Every way a run is made ends here: :func:`spacemanip.simulate` and the lanes (the C driver's records), the
    plant served over UDP (its samples).  ``x`` holds [q, z, ∫ contact force] from t = 0 at the sensor rate.

    Parameters
    ----------
    scenario, gains, robot
        What ran (``gains`` None for a caller's controller without any).
    x, u
        States [q, z, impulse] and commands, one row a sample.
    saturated, contact_force, phase
        Per sample: a command clipped, the surface's force on the foot (inertial), the phase's label (with
        ``phase_codes``: the labels by code).
    fric
        Per sample: rim points touching, any slipping (> 0.5), the most any has slid (m).
    events, peak
        The events, the driver's first (sorted here by time, stably), and the peak force between samples.
    foot, stop_peak
        The recorded contact point and sole normal (from ``x`` when None); the most each joint went past its
        travel (from the samples when None).
    final_contact_state, timing
        The contact's state at the end; a real-time run's timing (``"late"``, ``"compute"``, s).
    depth_peak
        The driver's deepest rim point over the recorded samples, m (:attr:`Result.depth_peak`; None: from ``x``).
    phase_codes
        Per sample the phase's code into ``phase`` (the driver's record), or None.

    The series no metric reads (``ee_tilt``, ``slipping``, ``phase``) are built when first read, from the
    records kept for them: a run whose caller wants its metrics and verdict does not pay for them.
    """
    records = run_records(
        scenario,
        robot,
        x=x,
        saturated=saturated,
        contact_force=contact_force,
        fric=fric,
        phase=phase,
        events=events,
        peak=peak,
        foot=foot,
        stop_peak=stop_peak,
        depth_peak=depth_peak,
        phase_codes=phase_codes,
    )
    eager = {
        "scenario": scenario,
        "gains": gains,
        "t": records.t,
        "q": records.q,
        "z": records.z,
        "commands": u,
        "saturated": saturated,
        "force": records.force,
        "force_lateral": records.force_lateral,
        "ee_position": records.ee_position,
        "contacts": records.contacts,
        "slid": records.slid,
        "events": records.events,
        "peak_force": peak,
        "contact_impulse": records.contact_impulse,
        "stop_peak": records.stop_peak,
        "final_contact_state": final_contact_state,
        "timing": timing,
        "depth_peak": depth_peak,
        "wire": None,
    }
    # Made without __init__, which would want every series now: the lazy ones come from __getattr__ when read.
    result = Result.__new__(Result)
    result.__dict__.update(eager, _series_from=_SeriesSource(records.sole, fric, records.phase_labels, phase_codes))
    # Measured on the records, as a campaign's row is (run_records): a rerun's row is the campaign's, bit for bit.
    result.metrics, result.verdict = evaluate(records, robot)
    return result
