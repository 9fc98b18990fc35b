"""The failure contract of ``spacemanip campaign run | report | rerun`` (issue: the failure contract, second pass).

Each bad input or damaged folder gets exit 2 and one line naming what is wrong, before anything is written:
no results folder appears for a refused ``run``, no ``report/`` for a refused ``report``, no ``--out`` for a
refused ``rerun``.  A property test draws campaign files and asserts the same of every outcome: a result or a
clear refusal, never a traceback, in bounded time.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from spacemanip.campaign import load_campaign, rerun, run_campaign
from spacemanip.cli import main
from spacemanip.outcome.storage import content_seal, seal_text

QUICK = """
[campaign]
runs = 6
seed = 3
duration = 1.0
gains = "gains.toml"

[dispersions]
"surface.stiffness" = { dist = "loguniform", low = 1e3, high = 1e5 }
"surface.restitution" = { dist = "uniform", low = 0.2, high = 0.8 }
"""
GAINS = "[force]\nnormal_ki = 8.0\n"
HEAD = "[campaign]\nruns = 2\nduration = 0.5\n"


def _cli(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return code, err.getvalue()


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """A finished campaign that names a gains file (each case copies it before damaging it)."""
    folder = tmp_path_factory.mktemp("contract")
    (folder / "gains.toml").write_text(GAINS)
    (folder / "quick.toml").write_text(QUICK)
    out = folder / "results"
    run_campaign(load_campaign(folder / "quick.toml"), out, workers=1, progress=False, task=4)
    return folder, out


# A campaign file's text (after HEAD unless it starts with "!") or CLI arguments, and the message's words.
RUN_CASES = [
    ('"surface.restitution" = { dist = "uniform", low = 0.9, high = 0.1 }', "low 0.9 is above high 0.1"),
    ('"surface.restitution" = { dist = "uniform", low = -inf, high = 0.5 }', "low must be a finite number"),
    ('"surface.restitution" = { dist = "uniform", low = nan, high = 0.5 }', "low must be a finite number"),
    ('"surface.restitution" = { dist = "uniform", low = { a = 1 }, high = 0.5 }', "low must be a finite number"),
    ('"surface.restitution" = { dist = "uniform", low = "0.1", high = 0.5 }', "low must be a finite number"),
    ('"surface.restitution" = { dist = "normal", mean = 0.5, std = -0.1 }', "std must be >= 0"),
    ('"surface.restitution" = { dist = "normal", mean = 0.5, std = 0.1, low = 0.6, high = 0.4 }', "is above high"),
    (
        '"main_body.mass" = { dist = "normal", mean = 328.0, std = 1.0, low = 900.0 }',
        "main_body.mass: 100 draws in a row outside",
    ),
    ('"surface.stiffness" = { dist = "loguniform", low = 0.0, high = 1e4 }', "needs low > 0"),
    ('"sensor.noise_seed" = { dist = "uniform", low = 0, high = 10 }', 'whole-number key takes dist = "choice"'),
    ('"link2.inertia" = { dist = "uniform", low = [0.03, 0.03], high = [0.035, 0.035, 0.0042] }', "differ in length"),
    ('"surface.friction" = { dist = "choice", values = [] }', "values must be a non-empty list"),
    ('"surface.friction" = { dist = 5 }', "unknown dispersion 5"),
    ('"surface.friction" = 0.5', "expected a table with dist"),
    ('"surface.wetness" = { dist = "fixed", value = 1.0 }', "surface.wetness: unknown key"),
    ("!" + HEAD + '[base]\n"surface.stiffness" = { a = 1 }\n', "surface.stiffness: expected a number"),
    ("!" + HEAD + '[base]\n"surface.height" = "high"\n', "surface.height"),
    ("!" + HEAD + 'retain_metric = "wobble"\n', "campaign.retain_metric: unknown metric 'wobble'"),
    ("!" + HEAD + "retain_metric = 3\n", "campaign.retain_metric: expected a metric's name"),
    ("!" + HEAD + "retain_worst = -1\n", "campaign.retain_worst: expected a whole number"),
    ("!" + HEAD + "retain_failures = 1.5\n", "campaign.retain_failures: expected a whole number"),
    ("!" + HEAD.replace("runs = 2", "runs = 0"), "campaign.runs: expected a whole number in [1, 1,000,000]"),
    ("!" + HEAD.replace("runs = 2", "runs = 2.5"), "campaign.runs: expected a whole number"),
    ("!" + HEAD.replace("runs = 2", "runs = { n = 2 }"), "campaign.runs: expected a whole number"),
    ("!" + HEAD + "seed = -4\n", "campaign.seed: expected a whole number"),
    ("!" + HEAD.replace("duration = 0.5", "duration = -1.0"), "campaign.duration: must be a finite number > 0 s"),
    ("!" + HEAD.replace("duration = 0.5", 'duration = "long"'), "campaign.duration: must be a finite number"),
    ("!" + HEAD.replace("duration = 0.5", "duration = 2e7"), "GiB (budget "),
    ("!" + HEAD + 'design = "grid"\n', "campaign.design: must be 'random' or 'sobol'"),
    ("!" + HEAD + "colour = 1\n", "campaign.colour: unknown key"),
    ("!" + HEAD + 'gains = "nowhere.toml"\n', "no such file"),
    ("!" + HEAD + 'extends = "nowhere.toml"\n', "no such file"),
    ("!" + HEAD + 'extends = "../up.toml"\n', "campaign.extends: expected the name of another campaign file"),
    ("!campaign = 5\n", "campaign: expected a table [campaign]"),
    ("![extra]\n", "extra: unknown section"),
    ("!runs = [\n", "not valid TOML"),
    (["--runs", "1000000000"], "campaign.runs: expected a whole number in [1, 1,000,000], got 1000000000"),
    (["--runs", "-1"], "campaign.runs"),
    (["--seed", "-1"], "campaign.seed"),
    (["--workers", "0"], "--workers: expected 1 to 256 processes, got 0"),
    (["--task", "0"], "task: expected 1 to 100,000 runs per chunk, got 0"),
    (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler: no Dask scheduler answers at tcp://127.0.0.1:1"),
    (["--scheduler", "not an address"], "--scheduler: expected tcp://HOST:PORT"),
    (["--scheduler", "local:0"], "--scheduler: expected local:N with 1 <= N <= 256"),
    (["--scheduler", "udp://127.0.0.1:99"], "--scheduler: expected tcp://HOST:PORT"),
]


@pytest.mark.parametrize(("case", "message"), RUN_CASES, ids=[f"run-{i}" for i in range(len(RUN_CASES))])
def test_campaign_run_refuses_bad_input_before_writing_anything(case, message, tmp_path):
    path = tmp_path / "c.toml"
    extra: list[str] = []
    if isinstance(case, list):
        path.write_text(HEAD + '\n[dispersions]\n"surface.friction" = { dist = "uniform", low = 0.4, high = 0.6 }\n')
        extra = case
    elif case.startswith("!"):
        path.write_text(case[1:])
    else:
        path.write_text(HEAD + "\n[dispersions]\n" + case + "\n")
    out = tmp_path / "results"
    t0 = time.monotonic()
    code, err = _cli(["campaign", "run", str(path), "--out", str(out), "--workers", "1", *extra])
    assert code == 2, err
    assert message in err, err
    assert err.count("\n") == 1 and err.startswith("spacemanip campaign run: ") and "Traceback" not in err
    assert not out.exists()
    assert time.monotonic() - t0 < 30  # a bound on hanging, not a speed claim (the unanswered port: at once)


def _reseal(folder: Path, *names: str, **entries) -> None:
    """Seal ``folder``'s edited files (and ``entries`` changed in ``campaign.json``) as the toolkit would, so that
    the check a case is about refuses, not the seal."""
    held = json.loads((folder / "campaign.json").read_text())
    held.pop("seal")
    held.update(entries)
    for name in names:
        held["files"][name] = content_seal((folder / name).read_bytes())
    (folder / "campaign.json").write_bytes(seal_text(json.dumps(held, indent=1)))


def _damage(folder: Path, how: str) -> None:
    if how == "no campaign.json":
        (folder / "campaign.json").unlink()
    elif how == "campaign.json garbage":
        (folder / "campaign.json").write_text("{ not json")
    elif how == "campaign.json a FIFO":
        import os

        (folder / "campaign.json").unlink()
        os.mkfifo(folder / "campaign.json")  # read as a file, it would wait for a writer for ever
    elif how == "runs.parquet truncated":
        data = (folder / "runs.parquet").read_bytes()
        (folder / "runs.parquet").write_bytes(data[: len(data) // 2])
        _reseal(folder, "runs.parquet")  # past the seal: the Parquet reader refuses it
    elif how == "runs.parquet missing":
        (folder / "runs.parquet").unlink()
    elif how == "campaign.toml edited":
        (folder / "campaign.toml").write_text(QUICK.replace("seed = 3", "seed = 4"))
    elif how == "gains.toml edited":
        (folder / "gains.toml").write_text("[force]\nnormal_ki = 9.0\n")
    elif how == "runs.parquet duplicated rows":
        table = pq.read_table(folder / "runs.parquet")
        pq.write_table(pa.concat_tables([table, table]), folder / "runs.parquet")
        _reseal(folder, "runs.parquet")
    elif how == "runs.parquet foreign rows":
        table = pq.read_table(folder / "runs.parquet")
        runs = pa.array([r + 100 for r in table.column("run").to_pylist()])
        pq.write_table(table.set_column(table.schema.get_field_index("run"), "run", runs), folder / "runs.parquet")
        _reseal(folder, "runs.parquet")
    elif how == "a folder that is not a campaign's":
        for p in folder.iterdir():
            shutil.rmtree(p) if p.is_dir() else p.unlink()


REPORT_CASES = [
    ("no campaign.json", "not a campaign's results folder (no campaign.json)"),
    ("campaign.json garbage", "campaign.json: not a campaign's record (not valid JSON"),
    ("campaign.json a FIFO", "campaign.json: not a regular file"),
    ("runs.parquet truncated", "runs.parquet: damaged"),
    ("runs.parquet missing", "runs.parquet: missing"),
    ("campaign.toml edited", "differ from campaign.json's record: the folder was edited"),
    ("gains.toml edited", "gains file content differ from campaign.json's record"),
    ("runs.parquet duplicated rows", "appears twice"),
    ("runs.parquet foreign rows", "holds runs outside 0..5"),
    ("a folder that is not a campaign's", "not a campaign's results folder"),
]


@pytest.mark.parametrize(("how", "message"), REPORT_CASES, ids=[c[0] for c in REPORT_CASES])
def test_campaign_report_refuses_a_damaged_folder_in_one_line(done, how, message, tmp_path):
    _, out = done
    folder = tmp_path / "copy"
    shutil.copytree(out, folder)
    _damage(folder, how)
    code, err = _cli(["campaign", "report", str(folder)])
    assert code == 2 and message in err and err.count("\n") == 1 and "Traceback" not in err, err
    assert not (folder / "report").exists()


def _edit_chunk(folder: Path, column: str, value) -> None:
    path = folder / "chunks" / "part-0000000-0000004.parquet"
    table = pq.read_table(path)
    values = table.column(column).to_pylist()
    values[1] = value
    i = table.schema.get_field_index(column)
    pq.write_table(table.set_column(i, column, pa.array(values, table.schema.field(i).type)), path)
    _reseal(folder, "chunks/part-0000000-0000004.parquet")  # past the seal: the check against the campaign


RERUN_CASES = [
    (["--run", "6"], None, "--run: must be in 0..5, got 6"),
    (["--run", "-1"], None, "--run: must be in 0..5, got -1"),
    (["--run", "1"], ("seed", "12345"), "run 1: its stored seed 12345 is not the campaign's"),
    (["--run", "1"], ("in.surface.stiffness", 1234.5), "its stored in.surface.stiffness = 1234.5 is not what"),
    (["--run", "1"], "no campaign.json", "not a campaign's results folder"),
    (["--run", "1"], "gains.toml edited", "gains file content differ"),
    (["--run", "5"], "chunk gone", "run 5 is not stored"),
]


@pytest.mark.parametrize(
    ("args", "damage", "message"), RERUN_CASES, ids=[f"rerun-{i}" for i in range(len(RERUN_CASES))]
)
def test_campaign_rerun_refuses_an_edited_or_unknown_run(done, args, damage, message, tmp_path):
    _, out = done
    folder = tmp_path / "copy"
    shutil.copytree(out, folder)
    if isinstance(damage, tuple):
        _edit_chunk(folder, *damage)
    elif damage == "chunk gone":
        (folder / "chunks" / "part-0000004-0000006.parquet").unlink()
    elif damage is not None:
        _damage(folder, damage)
    code, err = _cli(["campaign", "rerun", str(folder), *args, "--out", str(tmp_path / "again")])
    assert code == 2 and message in err and err.count("\n") == 1 and "Traceback" not in err, err
    assert not (tmp_path / "again").exists()


RESUME_CASES = [
    ("gains", "gains file content"),
    ("seed", "seed"),
    ("version", "spacemanip version"),
    ("generated", "generated/ hash"),
    ("foreign chunk", "a foreign row"),
    ("stray file", "not a chunk of this campaign"),
]


@pytest.mark.parametrize(("change", "named"), RESUME_CASES, ids=[c[0] for c in RESUME_CASES])
def test_a_resume_with_anything_changed_is_refused_naming_it(done, change, named, tmp_path):
    source, _ = done
    work = tmp_path / "work"
    shutil.copytree(source, work)
    folder = work / "results"
    path = work / "quick.toml"
    args = ["campaign", "run", str(path), "--out", str(folder), "--workers", "1"]
    if change == "gains":
        (work / "gains.toml").write_text("[force]\nnormal_ki = 9.0\n")
    elif change == "seed":
        args += ["--seed", "4"]
    elif change in ("version", "generated"):
        _reseal(folder, **{"version" if change == "version" else "generated_sha256": "0.0.0-elsewhere"})
    elif change == "foreign chunk":
        other = tmp_path / "other"
        run_campaign(load_campaign(path, seed=99), other, workers=1, progress=False, task=4)
        shutil.copy(other / "chunks" / "part-0000004-0000006.parquet", folder / "chunks")
        _reseal(folder, "chunks/part-0000004-0000006.parquet")  # past the seal: its seeds are refused
    else:
        (folder / "chunks" / "part-0000000-0000004 (copy).parquet").write_bytes(b"")
    before = sorted((p.name, p.stat().st_mtime_ns) for p in folder.rglob("*") if p.is_file())
    code, err = _cli(args)
    assert code == 2 and named in err and err.count("\n") == 1, err
    assert sorted((p.name, p.stat().st_mtime_ns) for p in folder.rglob("*") if p.is_file()) == before


def test_rerun_with_a_relative_folder_and_a_gains_file_reproduces_its_row(done, monkeypatch, capsys):
    source, out = done
    monkeypatch.chdir(source)
    assert main(["campaign", "rerun", "results", "--run", "2"]) in (0, 1)
    text = capsys.readouterr().out
    assert "its row reproduced bit for bit" in text
    assert rerun(Path("results"), 2).reproduced and rerun(out, 2).metrics == rerun(Path("results"), 2).metrics


def test_a_deleted_series_is_regenerated_by_the_resume_and_reported_until_then(done, tmp_path):
    source, _ = done
    work = tmp_path / "work"
    shutil.copytree(source, work)
    folder = work / "results"
    series = sorted((folder / "series").glob("run-*.parquet"))
    gone = series[0]
    kept = gone.read_bytes()
    gone.unlink()
    assert main(["campaign", "report", str(folder)]) == 0
    assert f"Missing series: runs {int(gone.stem.split('-')[1])}" in (folder / "report" / "report.md").read_text()
    assert main(["campaign", "run", str(work / "quick.toml"), "--out", str(folder), "--workers", "1"]) == 0
    assert gone.exists() and pq.read_table(gone).equals(pq.read_table(io.BytesIO(kept)))


# --- the property: any campaign file is a result or a clear refusal ---------------------------------------------

KEYS = ["surface.stiffness", "surface.restitution", "surface.friction", "desired_force", "sensor.noise_seed", "bogus"]
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.sampled_from([0.0, 0.5, 1.0, 3.0, 1e4, 1e12, -1.0]),
)
VALUES = st.one_of(NUMBERS, st.text(max_size=5), st.lists(NUMBERS, max_size=3), st.just({"a": 1}), st.booleans())
DISTS = st.sampled_from(["uniform", "loguniform", "normal", "choice", "fixed", "gamma"])


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return (
            "nan" if value != value else ("inf" if value == float("inf") else "-inf" if value < -1e308 else repr(value))
        )
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"


@st.composite
def campaign_files(draw) -> str:
    lines = ["[campaign]", f"runs = {draw(st.sampled_from(['1', '2', '0', '-3', '2.5', '{a = 1}', '3']))}"]
    duration = draw(st.sampled_from(["0.05", "0.1", "-1.0", "inf", '"x"', "0.02"]))
    lines.append(f"duration = {duration}")
    if draw(st.booleans()):
        lines.append(f"retain_metric = {_toml(draw(st.one_of(st.sampled_from(['peak_force', 'wobble']), VALUES)))}")
    if draw(st.booleans()):
        lines.append(f"retain_worst = {_toml(draw(NUMBERS))}")
    lines += ["", "[dispersions]"]
    for key in draw(st.lists(st.sampled_from(KEYS), max_size=3, unique=True)):
        dist = draw(DISTS)
        names = {"uniform": ["low", "high"], "loguniform": ["low", "high"], "normal": ["mean", "std"],
                 "choice": ["values"], "fixed": ["value"], "gamma": ["shape"]}[dist]  # fmt: skip
        args = {n: draw(VALUES) for n in names}
        lines.append(f'"{key}" = {{ dist = "{dist}", ' + ", ".join(f"{k} = {_toml(v)}" for k, v in args.items()) + " }")
    return "\n".join(lines) + "\n"


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=campaign_files())
def test_any_campaign_file_is_a_result_or_a_clear_refusal(text, tmp_path):
    import tempfile
    import tomllib

    folder = Path(tempfile.mkdtemp(dir=tmp_path))
    path = folder / "c.toml"
    path.write_text(text)
    out = folder / "results"
    t0 = time.monotonic()
    code, err = _cli(["campaign", "run", str(path), "--out", str(out), "--workers", "1"])
    assert time.monotonic() - t0 < 60
    event(f"exit {code}")
    assert "Traceback" not in err
    if code == 2:
        assert err.startswith("spacemanip campaign run: ") and err.count("\n") == 1, err
        assert not out.exists()
    else:
        assert code == 0, err
        assert pq.read_metadata(out / "runs.parquet").num_rows == tomllib.loads(text)["campaign"]["runs"]


def test_a_scheduler_address_where_something_else_listens_is_refused_in_one_line(tmp_path):
    """A TCP server that is not Dask's (it answers in HTTP): one line, exit 2, no folder, in bounded time."""
    import socket
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(4)

    def answer() -> None:
        while True:
            try:
                conn, _ = server.accept()
                conn.sendall(b"HTTP/1.0 200 OK\r\n\r\nhello")
            except OSError:
                return

    threading.Thread(target=answer, daemon=True).start()
    path = tmp_path / "c.toml"
    path.write_text(HEAD)
    out = tmp_path / "results"
    address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    t0 = time.monotonic()
    try:
        code, err = _cli(["campaign", "run", str(path), "--out", str(out), "--scheduler", address])
    finally:
        server.close()
    assert code == 2 and f"--scheduler: no Dask scheduler answers at {address}" in err and err.count("\n") == 1, err
    assert not out.exists() and time.monotonic() - t0 < 60
