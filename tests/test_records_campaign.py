"""A campaign's folder sealed and locked (issue 38): a changed chunk, merged rows, series or record is refused
on resume, report and rerun; a second runner is refused; nothing of the user's is removed."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import spacemanip.outcome.storage as storage
from spacemanip.campaign import load_campaign, rerun, run_campaign, write_report
from spacemanip.campaign.store import saved_campaign
from spacemanip.outcome.storage import folder_lock, seal_text

from .test_records_contract import tree_hash


@pytest.fixture(autouse=True)
def _fresh_warnings(monkeypatch):
    monkeypatch.setattr(storage, "_warned", set())
    monkeypatch.delenv(storage.SEAL_KEY_ENV, raising=False)


@pytest.fixture(scope="module")
def campaign():
    return load_campaign("paper_envelope", runs=4, seed=5)


@pytest.fixture(scope="module")
def folder(campaign, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("campaign") / "c"
    run_campaign(campaign, out, workers=1, progress=False, task=2)
    return out


def _copy(folder: Path, tmp_path: Path) -> Path:
    out = tmp_path / "c"
    shutil.copytree(folder, out)
    return out


def _stamp(path: Path) -> dict:
    return json.loads((path / "campaign.json").read_text())


def _reseal_stamp(path: Path, held: dict) -> None:
    held.pop("seal", None)
    (path / "campaign.json").write_bytes(seal_text(json.dumps(held, indent=1)))


def _set_passed(path: Path, name: str, reseal_file: bool) -> None:
    table = pq.read_table(path / name)
    column = table.schema.get_field_index("passed")
    table = table.set_column(column, "passed", pa.array([True] * len(table)))
    pq.write_table(table, path / name)
    if reseal_file:  # a forger who also knows where the hashes live
        held = _stamp(path)
        held["files"][name] = hashlib.sha256((path / name).read_bytes()).hexdigest()
        _reseal_stamp(path, held)


def _edit_chunk(path: Path) -> None:
    _set_passed(path, "chunks/part-0000000-0000002.parquet", False)


def _edit_chunk_resealed(path: Path) -> None:
    _set_passed(path, "chunks/part-0000000-0000002.parquet", True)


def _edit_chunk_and_drop_rows(path: Path) -> None:
    _edit_chunk(path)
    (path / "runs.parquet").unlink()


def _forge_rows(path: Path) -> None:
    _set_passed(path, "runs.parquet", False)


def _edit_series(path: Path) -> None:
    name = sorted((path / "series").iterdir())[0]
    name.write_bytes(name.read_bytes()[:-1] + b"\0")


def _edit_retained(path: Path) -> None:
    (path / "retained.json").write_text("{}")


def _edit_stamp(path: Path) -> None:
    text = (path / "campaign.json").read_text()
    (path / "campaign.json").write_text(text.replace('"runs": 4', '"runs": 5'))


def _foreign_chunk(path: Path) -> None:
    shutil.copy(path / "chunks/part-0000000-0000002.parquet", path / "chunks/part-0000004-0000006.parquet")


def _unsealed_series(path: Path) -> None:
    shutil.copy(sorted((path / "series").iterdir())[0], path / "series" / "run-0000099.parquet")


def _edit_campaign_file(path: Path) -> None:
    with open(path / "campaign.toml", "a") as f:
        f.write("\n# edited\n")


FOLDER_REFUSALS = [
    ("a chunk edited", _edit_chunk, "part-0000000-0000002.parquet: changed since it was written"),
    ("a chunk edited, runs.parquet removed", _edit_chunk_and_drop_rows, "changed since it was written"),
    ("runs.parquet all passed", _forge_rows, "runs.parquet: changed since it was written"),
    ("a series edited", _edit_series, "changed since it was written"),
    ("retained.json edited", _edit_retained, "retained.json: changed since it was written"),
    ("campaign.json edited", _edit_stamp, "campaign.json: changed since it was written"),
    ("a foreign chunk", _foreign_chunk, "not sealed in campaign.json|not a chunk of this campaign"),
    ("an unsealed series", _unsealed_series, "not sealed in campaign.json"),
    ("the campaign file edited", _edit_campaign_file, "campaign file"),
]


@pytest.mark.parametrize(("case", "edit", "message"), FOLDER_REFUSALS, ids=[c[0] for c in FOLDER_REFUSALS])
@pytest.mark.parametrize("entry", ["report", "rerun", "saved_campaign"])
def test_a_changed_campaign_folder_is_refused_on_read(folder, tmp_path, case, edit, message, entry):
    path = _copy(folder, tmp_path)
    edit(path)
    before = tree_hash(path)
    run = {
        "report": lambda: write_report(path),
        "rerun": lambda: rerun(path, 0, None),
        "saved_campaign": lambda: saved_campaign(path),
    }[entry]
    with pytest.raises(ValueError, match=message) as err:
        run()
    assert "\n" not in str(err.value)
    assert tree_hash(path) == before


DERIVED = ("runs.parquet all passed", "retained.json edited")  # a resume makes them again (below)
RESUME_REFUSALS = [c for c in FOLDER_REFUSALS if c[0] not in DERIVED]


@pytest.mark.parametrize(("case", "edit", "message"), RESUME_REFUSALS, ids=[c[0] for c in RESUME_REFUSALS])
def test_a_changed_campaign_folder_is_refused_on_resume(campaign, folder, tmp_path, case, edit, message):
    path = _copy(folder, tmp_path)
    edit(path)
    before = tree_hash(path)
    with pytest.raises(ValueError) as err:
        run_campaign(campaign, path, workers=1, progress=False)
    assert "\n" not in str(err.value)
    assert tree_hash(path) == before


def test_a_keyed_folder_refuses_a_chunk_resealed_without_the_key(campaign, tmp_path, monkeypatch):
    monkeypatch.setenv(storage.SEAL_KEY_ENV, "the key")
    out = tmp_path / "c"
    run_campaign(campaign, out, workers=1, progress=False, task=2)
    monkeypatch.delenv(storage.SEAL_KEY_ENV)
    _edit_chunk_resealed(out)  # resealed, without the key: plain
    monkeypatch.setenv(storage.SEAL_KEY_ENV, "the key")
    with pytest.raises(ValueError, match="sealed without a key"):
        saved_campaign(out)


@pytest.mark.parametrize("edit", [_forge_rows, _edit_retained], ids=["runs.parquet", "retained.json"])
def test_forged_merged_rows_are_merged_again_from_the_sealed_chunks_on_resume(campaign, folder, tmp_path, edit):
    path = _copy(folder, tmp_path)
    edit(path)
    run_campaign(campaign, path, workers=1, progress=False)
    for name in ("runs.parquet", "retained.json"):
        assert (path / name).read_bytes() == (folder / name).read_bytes()
    write_report(path)


def test_a_sealed_folder_resumes_reports_and_reruns(campaign, folder, tmp_path):
    path = _copy(folder, tmp_path)
    store = run_campaign(campaign, path, workers=1, progress=False)
    assert store.summary()[0] == 4 and (path / "runs.parquet").read_bytes() == (folder / "runs.parquet").read_bytes()
    assert write_report(path).is_file()
    again = rerun(path, 1, tmp_path / "again")
    assert again.reproduced and (tmp_path / "again" / "timeseries.parquet").is_file()


def test_a_stop_between_a_chunks_seal_and_its_write_runs_the_task_again(campaign, folder, tmp_path):
    path = _copy(folder, tmp_path)
    (path / "chunks" / "part-0000002-0000004.parquet").unlink()  # sealed, never renamed into place
    run_campaign(campaign, path, workers=1, progress=False)
    assert (path / "runs.parquet").read_bytes() == (folder / "runs.parquet").read_bytes()


def test_an_old_unsealed_folder_resumes_with_a_warning_and_is_sealed(campaign, folder, tmp_path):
    path = _copy(folder, tmp_path)
    held = _stamp(path)
    for key in ("seal", "files"):
        held.pop(key)
    (path / "campaign.json").write_text(json.dumps(held, indent=1))
    with pytest.warns(UserWarning, match="written before this version's seals"):
        run_campaign(campaign, path, workers=1, progress=False)
    assert set(_stamp(path)["files"]) == set(_stamp(folder)["files"])
    saved_campaign(path)


def test_a_users_files_in_a_campaign_folder_stay(campaign, folder, tmp_path):
    path = _copy(folder, tmp_path)
    (path / "chunks" / ".my-notes").write_text("mine")
    (path / "chunks" / ".part-0000000-0000002.parquet.1").write_text("mine, with a live pid in the name")
    (path / "series" / "notes.txt").write_text("mine")
    run_campaign(campaign, path, workers=1, progress=False)
    assert (path / "chunks" / ".my-notes").read_text() == "mine"
    assert (path / "chunks" / ".part-0000000-0000002.parquet.1").exists()
    assert (path / "series" / "notes.txt").read_text() == "mine"


def test_a_second_campaign_on_a_folder_in_use_is_refused(campaign, tmp_path):
    out = tmp_path / "c"
    hold = (
        "import sys, time; from pathlib import Path; from spacemanip.outcome.storage import folder_lock\n"
        "with folder_lock(Path(sys.argv[1])):\n    print('held', flush=True); time.sleep(60)"
    )
    holder = subprocess.Popen([sys.executable, "-c", hold, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FileExistsError, match="in use by another spacemanip process"):
            run_campaign(campaign, out, workers=1, progress=False)
        assert not out.exists()
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.parametrize("text", ["", "{pid}", "1", "424242"])  # {pid}: this process (the same id on every worker)
def test_a_stale_campaign_lock_is_taken_over(campaign, tmp_path, text):
    (tmp_path / ".c.lock").write_text(text.format(pid=os.getpid()))
    run_campaign(load_campaign("paper_envelope", runs=2, seed=1), tmp_path / "c", workers=1, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c"]


def test_a_campaign_refused_mid_start_leaves_no_folder(tmp_path, capsys, monkeypatch):
    from spacemanip.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text(
        '[campaign]\nruns = 2\n[dispersions]\n"surface.stiffness" = { dist = "uniform", low = { a = 1 }, high = 1e4 }\n'
    )
    assert main(["campaign", "run", "c.toml", "--out", "o"]) == 2
    assert "surface.stiffness" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]


def test_the_lock_of_a_campaign_is_released(campaign, tmp_path):
    run_campaign(load_campaign("paper_envelope", runs=2, seed=1), tmp_path / "c", workers=1, progress=False)
    with folder_lock(tmp_path / "c"):
        pass


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_any_byte_flipped_in_a_campaign_folder_is_refused(folder, tmp_path_factory, data):
    files = sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file() and "report" not in p.parts)
    sealed = [f for f in files if f not in ("campaign.toml",)]
    name = data.draw(st.sampled_from(sealed))
    raw = bytearray((folder / name).read_bytes())
    at = data.draw(st.integers(0, len(raw) - 1))
    raw[at] ^= data.draw(st.integers(1, 255))
    path = tmp_path_factory.mktemp("flip") / "c"
    shutil.copytree(folder, path)
    (path / name).write_bytes(bytes(raw))
    with pytest.raises(ValueError):
        saved_campaign(path)
