"""Records you can trust: nothing of the user's deleted, sealed records refused when changed, every API entry
checked through the schema, bounded reads, the command line's contract, locked folders (issue 38).

Each table row sets up a case, runs one entry and asserts its exit (or exception), its message, and that
nothing of the user's changed: the tree beside the run is hashed before and after.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import spacemanip.outcome.storage as storage
from spacemanip import Scenario, load_gains, prepare, simulate, simulate_batch
from spacemanip.cli import main
from spacemanip.config.schema import setting
from spacemanip.config.toml_reader import read_toml
from spacemanip.model.reading import MAX_JSON_DEPTH, json_depth, read_bytes, read_json
from spacemanip.outcome.results import Result
from spacemanip.outcome.storage import folder_lock, seal_text, unseal_text
from spacemanip.run.case import plant_case
from spacemanip.run.simulation import simulate_many


def tree_hash(root: Path) -> str:
    """Every path under ``root`` (names, kinds, links' targets, files' bytes), hashed: what a user would miss."""
    h = hashlib.sha256()
    for path in sorted(root.rglob("*")) if root.exists() else ():
        rel = str(path.relative_to(root)).encode()
        if path.is_symlink():
            h.update(b"L" + rel + os.readlink(path).encode())
        elif path.is_dir():
            h.update(b"D" + rel)
        elif path.is_file():
            h.update(b"F" + rel + hashlib.sha256(path.read_bytes()).digest())
        else:
            h.update(b"S" + rel)
    return h.hexdigest()


@pytest.fixture(scope="module")
def run() -> Result:
    return simulate(duration=0.3)


@pytest.fixture(scope="module")
def saved(run, tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("sealed")
    run.save(root / "a")
    return root / "a"


@pytest.fixture(autouse=True)
def _fresh_warnings(monkeypatch):
    monkeypatch.setattr(storage, "_warned", set())
    monkeypatch.delenv(storage.SEAL_KEY_ENV, raising=False)


def _copy(saved: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(saved, out)
    return out


# ------------------------------------------------------------------ 1. nothing of the user's deleted
def _thesis(out: Path) -> None:
    (out / "thesis.tex").write_text("\\chapter{mine}")


def _user_dir_named(name: str):
    def make(out: Path) -> None:
        out.mkdir()
        (out / name).mkdir()
        (out / name / "thesis.tex").write_text("\\chapter{mine}")

    return make


def _user_link_named(name: str):
    def make(out: Path) -> None:
        out.mkdir()
        (out.parent / "mine.txt").write_text("mine")
        (out / name).symlink_to(out.parent / "mine.txt")

    return make


def _only_pictures(out: Path) -> None:
    out.mkdir()
    (out / "force.png").write_bytes(b"my own picture")


def _foreign_record(out: Path) -> None:
    out.mkdir()
    (out / "run.json").write_text('{"mine": true}')
    (out / "timeseries.parquet").write_bytes(b"not a series")


def _record_fifo(out: Path) -> None:
    out.mkdir()
    os.mkfifo(out / "run.json")


def _edited_run(saved: Path):
    def make(out: Path) -> None:
        shutil.copytree(saved, out)
        text = (out / "run.json").read_text()
        (out / "run.json").write_text(text.replace('"passed": false', '"passed": true', 1))

    return make


def _user_file(out: Path) -> None:
    out.mkdir()
    _thesis(out)


def _a_file(out: Path) -> None:
    out.write_text("a file, not a folder")


def _a_link(out: Path) -> None:
    (out.parent / "elsewhere").mkdir()
    out.symlink_to(out.parent / "elsewhere")


def _lock_dir(out: Path) -> None:
    (out.parent / f".{out.name}.lock").mkdir()
    (out.parent / f".{out.name}.lock" / "keep.txt").write_text("mine")


def _lock_text(out: Path) -> None:
    (out.parent / f".{out.name}.lock").write_text("my notes about the lock, not a pid")


def _lock_link(out: Path) -> None:
    (out.parent / "mine.txt").write_text("mine")
    (out.parent / f".{out.name}.lock").symlink_to(out.parent / "mine.txt")


def _nested(out: Path) -> None:
    out.mkdir()
    (out / "sub").mkdir()
    _thesis(out / "sub")


SAVE_REFUSALS = [
    ("a folder named as the series", _user_dir_named("timeseries.csv"), "not a regular file"),
    ("a folder named as the parquet series", _user_dir_named("timeseries.parquet"), "not a regular file"),
    ("a folder named as the record", _user_dir_named("run.json"), "not a regular file"),
    ("a folder named as a figure", _user_dir_named("force.png"), "not a regular file"),
    ("a folder named as the replay", _user_dir_named("replay.html"), "not a regular file"),
    ("a link named as a figure", _user_link_named("force.png"), "not a regular file"),
    ("a link named as the record", _user_link_named("run.json"), "not a regular file"),
    ("pictures with no record", _only_pictures, "no run.json"),
    ("a record that is not a run's", _foreign_record, "not a run's record"),
    ("a record that is a FIFO", _record_fifo, "not a regular file"),
    ("a user's file", _user_file, "holds other files"),
    ("a nested folder", _nested, "holds other files"),
    ("a file", _a_file, "is a file, not a folder"),
    ("a link", _a_link, "is a symbolic link"),
    ("a folder in the lock's name", _lock_dir, "in the way of the save's lock"),
    ("a user's file in the lock's name", _lock_text, "in the way of the save's lock"),
    ("a link in the lock's name", _lock_link, "in the way of the save's lock"),
]


@pytest.mark.parametrize(("case", "make", "message"), SAVE_REFUSALS, ids=[c[0] for c in SAVE_REFUSALS])
def test_a_save_over_what_is_not_its_own_is_refused_through_the_api(run, tmp_path, case, make, message):
    out = tmp_path / "prev"
    make(out)
    before = tree_hash(tmp_path)
    with pytest.raises(ValueError, match=message) as err:
        run.save(out)
    assert "\n" not in str(err.value)
    assert tree_hash(tmp_path) == before


@pytest.mark.parametrize(("case", "make", "message"), SAVE_REFUSALS, ids=[c[0] for c in SAVE_REFUSALS])
def test_a_save_over_what_is_not_its_own_is_refused_through_the_cli(tmp_path, capsys, case, make, message):
    out = tmp_path / "prev"
    make(out)
    before = tree_hash(tmp_path)
    assert main(["simulate", "--quiet", "--duration", "0.1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert tree_hash(tmp_path) == before


def test_an_edited_run_folder_is_not_replaced(run, saved, tmp_path):
    out = tmp_path / "prev"
    _edited_run(saved)(out)
    before = tree_hash(tmp_path)
    with pytest.raises(ValueError, match="changed since it was written"):
        run.save(out)
    assert tree_hash(tmp_path) == before


SCRATCH_LOOKALIKES = [
    ("no marker", lambda d, pid: None),
    ("a marker naming a live process", lambda d, pid: (d / ".spacemanip-scratch").write_text(f"1 {d.name[-6:]}\n")),
    ("a marker of another token", lambda d, pid: (d / ".spacemanip-scratch").write_text(f"{pid} ffffff\n")),
    ("a marker that is a folder", lambda d, pid: (d / ".spacemanip-scratch").mkdir()),
    ("a marker of text", lambda d, pid: (d / ".spacemanip-scratch").write_text("mine\n")),
]


@pytest.mark.parametrize(("case", "mark"), SCRATCH_LOOKALIKES, ids=[c[0] for c in SCRATCH_LOOKALIKES])
def test_a_hidden_folder_that_looks_like_scratch_is_kept(run, tmp_path, case, mark):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    lookalike = tmp_path / f".prev.{pid}.abc123"
    lookalike.mkdir()
    (lookalike / "thesis.tex").write_text("mine")
    mark(lookalike, pid)
    before = tree_hash(lookalike)
    run.save(tmp_path / "prev")
    assert lookalike.is_dir() and tree_hash(lookalike) == before


def test_a_dead_writers_scratch_loses_only_the_files_a_save_writes(run, tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    scratch = tmp_path / f".prev.{dead.stdout.strip()}.abc123"
    scratch.mkdir()
    (scratch / ".spacemanip-scratch").write_text(f"{dead.stdout.strip()} abc123\n")
    (scratch / "timeseries.parquet").write_text("half")
    (scratch / "thesis.tex").write_text("mine")
    run.save(tmp_path / "prev")
    assert sorted(p.name for p in scratch.iterdir()) == ["thesis.tex"]


def test_a_save_replaces_its_own_folder_and_keeps_it_sealed(run, tmp_path):
    out = tmp_path / "prev"
    run.save(out, csv=True)
    written = run.save(out)  # the csv of the first save is the save's own: replaced
    assert sorted(p.name for p in written) == sorted(p.name for p in out.iterdir())
    assert "timeseries.csv" not in {p.name for p in out.iterdir()}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["prev"]  # no scratch, no lock left
    Result.load(out)


# ------------------------------------------------------------------ 2. a sealed record
def _record(path: Path) -> dict:
    return json.loads((path / "run.json").read_text())


def _reseal(path: Path, record: dict) -> None:
    """What a forger who knows the plain scheme does: write the record and seal it again."""
    record.pop("seal", None)
    (path / "run.json").write_bytes(seal_text(json.dumps(record, indent=2)))


def _edit_text(old: str, new: str):
    def edit(path: Path) -> None:
        text = (path / "run.json").read_text()
        assert old in text
        (path / "run.json").write_text(text.replace(old, new, 1))

    return edit


def _resealed(change):
    def edit(path: Path) -> None:
        record = _record(path)
        change(record)
        _reseal(path, record)

    return edit


def _all_passed(record: dict) -> None:
    for entry in record["verdict"]:
        entry["passed"] = True


def _series_forged(path: Path) -> None:
    """99 N in the series, its hash recomputed, the record sealed again: only the metrics can tell."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pq.read_table(path / "timeseries.parquet")
    force = table.column("force_normal").to_numpy().copy()
    force[len(force) // 2] = 99.0
    table = table.set_column(table.schema.get_field_index("force_normal"), "force_normal", pa.array(force))
    pq.write_table(table, path / "timeseries.parquet", compression="zstd")
    data = (path / "timeseries.parquet").read_bytes()
    record = _record(path)
    record["files"]["timeseries.parquet"] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    record["timeseries"]["bytes"] = len(data)
    _reseal(path, record)


def _picture_changed(path: Path) -> None:
    (path / "force.png").write_bytes((path / "force.png").read_bytes() + b"\0")


def _series_removed(path: Path) -> None:
    (path / "timeseries.parquet").unlink()


def _seal_damaged(path: Path) -> None:
    text = (path / "run.json").read_text()
    (path / "run.json").write_text(text.replace('"kind": "sha256"', '"kind": "md5"'))


def _files_dropped(path: Path) -> None:
    record = _record(path)
    del record["files"]
    _reseal(path, record)


RECORD_REFUSALS = [
    ("every verdict entry passed", _edit_text('"passed": false', '"passed": true'), "changed since it was written"),
    ("the peak force edited", _edit_text('"peak_force": ', '"peak_force": 1'), "changed since it was written"),
    ("the desired force edited", _edit_text('"desired_force": 3.0', '"desired_force": 4.0'), "changed since"),
    ("a figure changed", _picture_changed, "force.png: changed since it was written"),
    ("the seal damaged", _seal_damaged, "its seal is damaged"),
    ("the series removed", _series_removed, "No such file"),
    ("resealed: every entry passed", _resealed(_all_passed), "verdict"),
    ("resealed: the peak force", _resealed(lambda r: r["metrics"].update(peak_force=2.0)), "metrics.peak_force"),
    ("resealed: a metric removed", _resealed(lambda r: r["metrics"].pop("base_drift")), "metrics.base_drift"),
    ("resealed: a metric added", _resealed(lambda r: r["metrics"].update(mine=1.0)), "metrics.mine"),
    ("resealed: the desired force", _resealed(lambda r: r["scenario"].update(desired_force=4.0)), "desired_force"),
    ("resealed: a magnetic contact", _resealed(lambda r: r["scenario"].update(contact_model="magnetic")), "contact"),
    ("resealed: a negative push", _resealed(lambda r: r["scenario"].update(desired_force=-5.0)), "desired_force"),
    ("resealed: a gain out of bounds", _resealed(lambda r: r["gains"]["force"].update(normal_kp=-1.0)), "normal_kp"),
    ("resealed: a peak in the record", _resealed(lambda r: r.update(peak_force=99.0)), "metrics.peak_force"),
    ("resealed: the series forged", _series_forged, "metrics.peak_force"),
    ("resealed: the seals of its files dropped", _files_dropped, "lists no files"),
]


@pytest.mark.parametrize(("case", "edit", "message"), RECORD_REFUSALS, ids=[c[0] for c in RECORD_REFUSALS])
def test_a_changed_record_is_refused(saved, tmp_path, case, edit, message):
    path = _copy(saved, tmp_path)
    edit(path)
    before = tree_hash(tmp_path)
    with pytest.raises((ValueError, FileNotFoundError), match=message) as err:
        Result.load(path)
    assert "\n" not in str(err.value)
    assert tree_hash(tmp_path) == before


@pytest.mark.parametrize(("case", "edit", "message"), RECORD_REFUSALS, ids=[c[0] for c in RECORD_REFUSALS])
def test_a_changed_record_is_refused_by_animate(saved, tmp_path, capsys, case, edit, message):
    path = _copy(saved, tmp_path)
    edit(path)
    before = tree_hash(tmp_path)
    assert main(["animate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert tree_hash(tmp_path) == before


def test_a_sealed_run_loads_from_its_folder_or_its_record(saved):
    a, b = Result.load(saved), Result.load(saved / "run.json")
    assert np.array_equal(a.force, b.force) and a.metrics == b.metrics and a.verdict == b.verdict


def test_the_series_is_float64_parquet_and_loads_bit_for_bit(run, saved):
    import pyarrow.parquet as pq

    schema = pq.read_schema(saved / "timeseries.parquet")
    assert str(schema.field("force_normal").type) == "double" and str(schema.field("t").type) == "double"
    back = Result.load(saved)
    for name in ("t", "q", "z", "force", "commands", "ee_tilt", "slid", "contacts", "phase"):
        np.testing.assert_array_equal(getattr(back, name), getattr(run, name), err_msg=name)


def test_the_csv_export_is_the_users_option(run, tmp_path):
    import pandas as pd

    run.save(tmp_path / "run", csv=True)
    df = pd.read_csv(tmp_path / "run" / "timeseries.csv", index_col="t")
    np.testing.assert_array_equal(df["force_normal"].to_numpy(), run.force[:, 0])
    with pytest.raises(TypeError, match="csv"):
        run.save(tmp_path / "other", csv="yes")


@pytest.mark.parametrize(
    ("sealed_with", "loaded_with", "message"),
    [
        ("k1", None, "sealed with a key"),
        ("k1", "k2", "or the key is not the one"),
        (None, "k1", "sealed without a key"),
        ("k1", "k1", None),
        (None, None, None),
    ],
)
def test_a_keyed_seal_is_the_users_option(run, tmp_path, monkeypatch, sealed_with, loaded_with, message):
    for key, step in ((sealed_with, "save"), (loaded_with, "load")):
        if key is None:
            monkeypatch.delenv(storage.SEAL_KEY_ENV, raising=False)
        else:
            monkeypatch.setenv(storage.SEAL_KEY_ENV, key)
        if step == "save":
            run.save(tmp_path / "run")
    if message is None:
        assert Result.load(tmp_path / "run").metrics == run.metrics
    else:
        with pytest.raises(ValueError, match=message):
            Result.load(tmp_path / "run")


@pytest.mark.parametrize("keyed", [False, True])
@pytest.mark.parametrize("body", [{}, {"by_reason": {}}, {"a": {}, "b": "{}", "c": [], "d": {"e": {}}}])
def test_a_seal_leaves_the_body_as_it_was_even_with_empty_dicts_in_it(body, keyed, monkeypatch):
    # A body holding "{}" (a hil run's wire with nothing refused) was once sealed by substituting the first
    # "{}" of the whole text: its empty dict took the digest and the seal kept its placeholder.
    if keyed:
        monkeypatch.setenv(storage.SEAL_KEY_ENV, "k1")
    else:
        monkeypatch.delenv(storage.SEAL_KEY_ENV, raising=False)
    data = seal_text(json.dumps(body, indent=2))
    read = json.loads(data)
    assert re.fullmatch("[0-9a-f]{64}", read.pop("seal")["digest"])
    assert read == body
    assert unseal_text(data, "run.json") is True


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_any_byte_flipped_in_a_sealed_run_is_refused(saved, tmp_path_factory, data):
    name = data.draw(st.sampled_from(["run.json", "timeseries.parquet", "force.png", "dashboard.png"]))
    raw = bytearray((saved / name).read_bytes())
    at = data.draw(st.integers(0, len(raw) - 1))
    flip = data.draw(st.integers(1, 255))
    raw[at] ^= flip
    path = tmp_path_factory.mktemp("flip") / "run"
    shutil.copytree(saved, path)
    (path / name).write_bytes(bytes(raw))
    with pytest.raises(ValueError):
        Result.load(path)


# ------------------------------------------------------------------ 3. every entry checks what it runs
def _replace(**changes):
    return lambda s: dataclasses.replace(s, **changes)


def _surface(**changes):
    return lambda s: dataclasses.replace(s, surface=dataclasses.replace(s.surface, **changes))


def _rates(**changes):
    return lambda s: dataclasses.replace(s, rates=dataclasses.replace(s.rates, **changes))


def _sensor(**changes):
    return lambda s: dataclasses.replace(s, sensor=dataclasses.replace(s.sensor, **changes))


def _params(section: str, **changes):
    def change(s):
        part = dataclasses.replace(getattr(s.params, section), **changes)
        return dataclasses.replace(s, params=dataclasses.replace(s.params, **{section: part}))

    return change


def _raised(outcomes: list) -> None:
    """simulate_many keeps each run's refusal in its place (a campaign's row records it): raise the first."""
    for outcome in outcomes:
        if isinstance(outcome, Exception):
            raise outcome


SCENARIO_REFUSALS = [
    ("negative push", _replace(desired_force=-5.0), "desired_force"),
    ("zero push", _replace(desired_force=0.0), "desired_force"),
    ("a push past its bound", _replace(desired_force=1e6), "desired_force"),
    ("no approach speed", _replace(approach_speed=0.0), "approach_speed"),
    ("a NaN approach speed", _replace(approach_speed=float("nan")), "approach_speed"),
    ("a magnetic contact", _replace(contact_model="magnetic"), "contact_model"),
    ("an approach along nothing", _replace(approach_along="sideways"), "approach_along"),
    ("a negative push time", _replace(push_duration=-1.0), "push_duration"),
    ("an infinite push time", _replace(push_duration=float("inf")), "push_duration"),
    ("a negative gap", _replace(initial_gap=-0.1), "initial_gap"),
    ("a negative touchdown force", _replace(touchdown_force=-1.0), "touchdown_force"),
    ("a string push", _replace(desired_force="3"), "desired_force"),
    ("a rise of -1 s", _replace(push_rise=-1.0), "push_rise"),
    ("an attitude of 3 entries no more", _replace(initial_attitude=(0.0, 0.0)), "initial_attitude"),
    ("a stiffness of 1e12", _surface(stiffness=1e12), "surface.stiffness"),
    ("no stiffness", _surface(stiffness=0.0), "surface.stiffness"),
    ("a restitution of 2", _surface(restitution=2.0), "surface.restitution"),
    ("a negative friction", _surface(friction=-0.1), "surface.friction"),
    ("an inclination of 2 rad", _surface(inclination=2.0), "surface.inclination"),
    ("a tangential stiffness out of step", _surface(tangential_stiffness=1e9), "surface.tangential_stiffness"),
    ("a sensor rate of 0", _rates(force_sensor=0.0), "rates"),
    ("a manipulator faster than the sensor", _rates(manipulator=5000.0), "rates.manipulator"),
    ("a negative noise", _sensor(force_noise=-1.0), "sensor.force_noise"),
    ("a float seed", _sensor(noise_seed=1.5), "sensor.noise_seed"),
    ("a negative main body mass", _params("main_body", mass=-1.0), "main_body.mass"),
    ("a weightless end effector", _params("end_effector", mass=0.0), "end_effector.mass"),
    ("a negative stroke", _params("link2", stop_stiffness=-1.0), "link2.stop_stiffness"),
]


@pytest.mark.parametrize(("case", "change", "key"), SCENARIO_REFUSALS, ids=[c[0] for c in SCENARIO_REFUSALS])
@pytest.mark.parametrize("entry", ["simulate", "prepare", "simulate_batch", "simulate_many", "plant_case"])
def test_every_entry_checks_a_replaced_scenario(case, change, key, entry):
    bad = change(Scenario.paper())
    run = {
        "simulate": lambda: simulate(bad, duration=0.1),
        "prepare": lambda: prepare(bad, duration=0.1),
        "simulate_batch": lambda: simulate_batch([bad], duration=0.1, workers=1),
        "simulate_many": lambda: _raised(simulate_many([bad], [load_gains()], duration=0.1)),
        "plant_case": lambda: plant_case(bad),
    }[entry]
    with pytest.raises((ValueError, TypeError)) as err:
        run()
    assert key.split(".")[0] in str(err.value), str(err.value)
    assert "\n" not in str(err.value)


GAINS_REFUSALS = [
    ("a negative normal_kp", {"normal_kp": -1.0}, "force.normal_kp"),
    ("a NaN ki", {"normal_ki": float("nan")}, "force.normal_ki"),
    ("a negative attitude kd", {"attitude_kd": -1.0}, "attitude.kd"),
    ("a feed-forward of 1", {"attitude_push_feedforward": 1}, "attitude.push_feedforward"),
    ("a linear margin past half the stroke", {"travel_linear_margin": 10.0}, "travel.linear_margin"),
    ("a string gain", {"hold_linear_kp": "1"}, "hold.linear_kp"),
]


@pytest.mark.parametrize(("case", "change", "key"), GAINS_REFUSALS, ids=[c[0] for c in GAINS_REFUSALS])
@pytest.mark.parametrize("entry", ["simulate", "prepare", "simulate_many"])
def test_every_entry_checks_replaced_gains(case, change, key, entry):
    bad = dataclasses.replace(load_gains(), **change)
    run = {
        "simulate": lambda: simulate(gains=bad, duration=0.1),
        "prepare": lambda: prepare(gains=bad, duration=0.1),
        "simulate_many": lambda: _raised(simulate_many([Scenario.paper()], [bad], duration=0.1)),
    }[entry]
    with pytest.raises(ValueError, match=key.split(".")[-1]) as err:
        run()
    assert "\n" not in str(err.value)


def test_a_replaced_case_is_refused_and_a_valid_replace_runs():
    case = prepare(duration=0.1)
    with pytest.raises(ValueError, match="not made by prepare"):
        simulate(dataclasses.replace(case, n_sub=0))
    with pytest.raises(ValueError, match="not made by prepare"):
        _raised(simulate_many([dataclasses.replace(case, duration=1e9)], [case.gains]))
    ok = simulate(dataclasses.replace(Scenario.paper(), desired_force=4.0), duration=0.1)
    assert ok.scenario.desired_force == 4.0


def test_a_robot_of_other_parameters_is_refused():
    from spacemanip import Robot

    other = Scenario.from_settings(**{"main_body.mass": 300.0})
    with pytest.raises(ValueError, match="robot: built for other parameters"):
        prepare(Scenario.paper(), robot=Robot(other.params), duration=0.1)


@pytest.mark.parametrize("value", [np.int64(7), np.int32(7), 7])
def test_numpys_whole_numbers_are_whole_numbers(value):
    s = Scenario.from_settings(**{"sensor.noise_seed": value})
    assert s.sensor.noise_seed == 7 and type(s.sensor.noise_seed) is int


@pytest.mark.parametrize("value", [np.float32(7.0), 7.0, True, "7"])
def test_a_whole_number_key_refuses_what_is_not_one(value):
    with pytest.raises(ValueError, match=r"sensor\.noise_seed"):
        Scenario.from_settings(**{"sensor.noise_seed": value})


def test_the_schema_knows_the_seed_is_whole():
    assert setting("scenario", "sensor.noise_seed").check == "whole"


# ------------------------------------------------------------------ 4. bounded reads
def _fifo(path: Path) -> None:
    os.mkfifo(path)


def _to_dev_zero(path: Path) -> None:
    path.symlink_to("/dev/zero")


def _to_urandom(path: Path) -> None:
    path.symlink_to("/dev/urandom")


def _a_folder(path: Path) -> None:
    path.mkdir()


def _sparse(path: Path) -> None:
    with open(path, "wb") as f:
        f.truncate(80 * 2**20)


def _deep(path: Path) -> None:
    path.write_text("[" * 100_000 + "]" * 100_000)


def _not_utf8(path: Path) -> None:
    path.write_bytes(b"\xff\xfe{}")


READ_REFUSALS = [
    ("a FIFO", _fifo, "not a regular file"),
    ("a link to /dev/zero", _to_dev_zero, "not a regular file"),
    ("a link to /dev/urandom", _to_urandom, "not a regular file"),
    ("a folder", _a_folder, "is a folder"),
    ("a file too large", _sparse, "larger than"),
]


@pytest.mark.parametrize(("case", "make", "message"), READ_REFUSALS, ids=[c[0] for c in READ_REFUSALS])
def test_read_bytes_refuses_what_would_hang_or_never_end(tmp_path, case, make, message):
    make(tmp_path / "f")
    with pytest.raises(ValueError, match=message):
        read_bytes(tmp_path / "f", 64 * 2**20, "record")


@pytest.mark.parametrize(
    ("case", "make", "message"),
    [*READ_REFUSALS, ("nested 100,000 deep", _deep, "nested"), ("not UTF-8", _not_utf8, "not UTF-8")],
    ids=[*(c[0] for c in READ_REFUSALS), "deep", "not utf-8"],
)
@pytest.mark.parametrize("name", ["run.json", "timeseries.parquet"])
def test_a_runs_files_are_read_bounded(saved, tmp_path, case, make, message, name):
    path = _copy(saved, tmp_path)
    (path / name).unlink()
    make(path / name)
    with pytest.raises(ValueError) as err:
        Result.load(path)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(("case", "make", "message"), READ_REFUSALS[:4], ids=[c[0] for c in READ_REFUSALS[:4]])
def test_a_toml_file_is_read_bounded(tmp_path, case, make, message):
    make(tmp_path / "c.toml")
    with pytest.raises(ValueError, match=r"c\.toml"):
        read_toml(tmp_path / "c.toml")


def test_json_depth_is_bounded_before_parsing(tmp_path):
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ValueError, match=f"more than {MAX_JSON_DEPTH}"):
        read_json(tmp_path / "deep.json", 2**20)
    assert json_depth('{"a": "[[[[", "b": [[1]]}') == 3


@pytest.mark.parametrize("make", [_to_dev_zero, _fifo, _a_folder, _sparse], ids=["zero", "fifo", "folder", "large"])
def test_a_cached_library_that_is_not_a_library_is_not_hashed_forever(tmp_path, make):
    from spacemanip.model import backend

    make(tmp_path / "lib.so")
    assert backend._sha256(tmp_path / "lib.so") in (None, hashlib.sha256(b"\0" * 80 * 2**20).hexdigest())


# ------------------------------------------------------------------ 5. the command line's contract
ARGPARSE_ERRORS = [
    (["simulate", "--bogus"], "unrecognized arguments"),
    (["simulate", "--duration", "x"], "invalid float value"),
    (["frobnicate"], "invalid choice"),
    ([], "required"),
    (["campaign"], "required"),
    (["campaign", "rerun", "x"], "--run"),
    (["simulate", "--preset", "moon"], "invalid choice"),
    (["hil", "--port", "x"], "invalid int value"),
]


@pytest.mark.parametrize(("argv", "message"), ARGPARSE_ERRORS, ids=[" ".join(a[0]) or "none" for a in ARGPARSE_ERRORS])
def test_argparse_errors_are_one_line(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "usage:" not in err, err


HIL_REFUSALS = [
    (["--latency-ms", "3"], "--latency-ms: acts with --plant-only only"),
    (["--port", "47000"], "--port: acts with --plant-only only"),
    (["--wait", "3"], "--wait: acts with --plant-only or --connect only"),
    (["--connect", "47000", "--out", "d"], "--out with --connect"),
    (["--connect", "47000", "--csv"], "--csv with --connect"),
    (["--connect", "47000", "--port", "1"], "--port: acts with --plant-only only"),
    (["--plant-only", "--connect", "47000"], "one process is the plant"),
    (["--csv"], "--csv: writes the series beside the run's record"),
]


@pytest.mark.parametrize(("args", "message"), HIL_REFUSALS, ids=[" ".join(a[0]) for a in HIL_REFUSALS])
def test_an_option_that_would_do_nothing_is_refused(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    assert main(["hil", "--quiet", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []


def test_simulate_refuses_csv_without_out(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--quiet", "--csv"]) == 2
    assert "--csv" in capsys.readouterr().err and list(tmp_path.iterdir()) == []


def _spacemanip(args: list[str], **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "spacemanip.cli", *args], **kwargs)


@pytest.mark.parametrize(
    ("redirect", "status"),
    [("stderr closed", 1), ("stdout closed", 1), ("both closed", 1), ("stdout full", 1)],
)
def test_closed_or_full_streams_change_nothing_about_a_run(tmp_path, redirect, status):
    out = tmp_path / "run"
    shell = {
        "stderr closed": "2>&-",
        "stdout closed": ">&-",
        "both closed": ">&- 2>&-",
        "stdout full": "> /dev/full",
    }[redirect]
    command = f"'{sys.executable}' -m spacemanip.cli simulate --duration 0.3 --out '{out}' {shell}"
    done = subprocess.run(["sh", "-c", command], cwd=tmp_path, timeout=600)
    assert done.returncode == status  # the verdict's (0.3 s pushes for no time: it fails), never 2 or 3
    Result.load(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.parametrize("args", [["--version"], ["keys"], ["keys", "surface"]])
def test_an_output_it_cannot_write_is_exit_2(args):
    done = subprocess.run(
        ["sh", "-c", f"'{sys.executable}' -m spacemanip.cli {' '.join(args)} > /dev/full"], capture_output=True
    )
    assert done.returncode == 2, done


# ------------------------------------------------------------------ 6. locks
def test_a_held_lock_refuses_a_second_save_and_a_dead_ones_lock_is_taken_over(run, tmp_path):
    out = tmp_path / "run"
    hold = (
        "import sys, time; from pathlib import Path; from spacemanip.outcome.storage import folder_lock\n"
        "with folder_lock(Path(sys.argv[1])):\n    print('held', flush=True); time.sleep(60)"
    )
    holder = subprocess.Popen([sys.executable, "-c", hold, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FileExistsError, match="in use by another spacemanip process"):
            run.save(out)
    finally:
        holder.kill()
        holder.wait()
    run.save(out)  # the lock's holder is gone: the system released it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.parametrize("text", ["", "1", "{pid}", "999999999", "spacemanip 1"])  # {pid}: this process
def test_a_lock_file_no_process_holds_is_taken_over(run, tmp_path, text):
    # pid 1 is alive but holds no lock: not a spacemanip save's
    (tmp_path / ".run.lock").write_text(text.format(pid=os.getpid()))
    run.save(tmp_path / "run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_the_lock_is_reentrant_for_no_one(tmp_path):
    with folder_lock(tmp_path / "x"), pytest.raises(FileExistsError):
        with folder_lock(tmp_path / "x"):
            pass
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ the seal itself
@pytest.mark.parametrize(
    "body", ['{\n  "a": 1\n}', "{}", '{\n  "a": {"b": [1, 2]},\n  "c": "x"\n}', '{\n "indent": 1\n}']
)
def test_a_seal_round_trips_and_any_change_breaks_it(body):
    sealed = seal_text(body)
    assert unseal_text(sealed, "x") is True
    assert json.loads(sealed)["seal"]["kind"] == "sha256"
    for at in range(0, len(sealed), max(1, len(sealed) // 15)):
        changed = bytearray(sealed)
        changed[at] ^= 0x20
        with pytest.raises(ValueError):
            if not unseal_text(bytes(changed), "x"):
                raise ValueError("no seal")


def test_a_record_without_a_seal_is_an_old_one():
    assert unseal_text(b'{"a": 1}\n', "x") is False


@pytest.mark.parametrize(
    ("stored", "measured", "agree"),
    [
        (float("inf"), np.float64("inf"), True),
        ("inf", float("inf"), True),
        (float("nan"), np.nan, True),
        (1.0, 1.0 + 1e-12, True),
        (1.0, 1.0 + 1e-6, False),
        (None, 0.0, False),
        (True, 1, False),
        ("planned", "planned", True),
        ([1.0, 2.0], (1.0, 2.0), True),
    ],
)
def test_a_remeasured_metric_agrees_only_to_round_off(stored, measured, agree):
    from spacemanip.outcome.metrics import _agree, _plain

    assert _agree(_plain(stored), _plain(measured)) is agree
