"""The failure contract's second pass in the Python API: each bad input a named ``ValueError``/``TypeError``.

Rows: (call, exception, what its message must say).  Then what a table cannot hold: a saved run whose
series was truncated, edited or swapped; a save that honours the umask, refuses a link, replaces its own run;
the physical bounds' file covering every numeric key.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import stat
from pathlib import Path

import numpy as np
import pytest

import spacemanip.outcome.storage as storage
from spacemanip import Robot, Scenario, load_gains, load_params, simulate, simulate_batch
from spacemanip.config.schema import bound_of, settings
from spacemanip.config.toml_reader import read_default, read_toml
from spacemanip.hil.plant import plant
from spacemanip.hil.udp import run_controller, serve_plant
from spacemanip.outcome.results import Result
from spacemanip.run.control import paper_controller
from spacemanip.run.native import DriverError
from spacemanip.run.simulation import simulate_many


class _AtRate:
    """The paper's controller, announcing ``rate`` (what a user's controller may get wrong)."""

    def __init__(self, rate):
        self.rate, self.inner = rate, paper_controller()

    def reset(self, robot, scenario, q0):
        self.inner.reset(robot, scenario, q0)

    def update(self, t, m):
        return self.inner.update(t, m)


def _run(controller):
    return lambda: simulate(controller=controller, duration=0.1)


def _q(shape):
    q = Robot().rest_configuration
    return np.tile(q, (3, 1)) if shape == "batch" else q.reshape(shape)


def _bad(shape):
    q = Robot().rest_configuration.copy()
    q[3] = 2.0  # a quaternion of norm 2
    return q.reshape(shape)


def _closed_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


S = Scenario.paper()
G = load_gains()
RATE = "controller.rate: must be a finite number within [0.1, 1000] Hz"

API = [
    # the controller's rate: the crash class of issue 27, refused by name before the C driver
    (_run(_AtRate(1e-300)), ValueError, RATE),
    (_run(_AtRate(1e-16)), ValueError, RATE),
    (_run(_AtRate(0.0)), ValueError, RATE),
    (_run(_AtRate(float("nan"))), ValueError, RATE),
    (_run(_AtRate(float("inf"))), ValueError, RATE),
    (_run(_AtRate(-1000.0)), ValueError, RATE),
    (_run(_AtRate(2000.0)), ValueError, RATE),
    (_run(_AtRate(10**400)), ValueError, RATE),
    (_run(_AtRate(300.0)), ValueError, "controller.rate: 300.0 Hz must divide the force sensor's 1000.0 Hz"),
    (_run(_AtRate(True)), TypeError, "controller.rate: expected a number of Hz, got bool"),
    (_run(_AtRate("1000")), TypeError, "controller.rate: expected a number of Hz, got str"),
    (_run(_AtRate(None)), TypeError, "controller.rate: expected a number of Hz, got NoneType"),
    # simulate_many: one set of gains per scenario, no silent None
    (lambda: simulate_many([S, S], [G]), ValueError, "gains: 1 sets for 2 scenarios (one set per scenario)"),
    (lambda: simulate_many([S], [G, G]), ValueError, "gains: 2 sets for 1 scenarios"),
    (lambda: simulate_many([S], ["gains.toml"]), TypeError, "gains[0]: expected Gains"),
    (lambda: simulate_many([S], []), ValueError, "gains: 0 sets for 1 scenarios"),
    # the API's arguments: of the type they claim, named
    (
        lambda: simulate_batch(["paper"]),
        TypeError,
        "scenarios[0]: expected a Scenario (e.g. Scenario.paper()), got str",
    ),
    (lambda: simulate_batch([S, 3]), TypeError, "scenarios[1]: expected a Scenario"),
    (lambda: simulate_many(["paper"], [G]), TypeError, "scenarios[0]: expected a Scenario"),
    (lambda: simulate_batch([S], workers=0), ValueError, "workers: must be a whole number >= 1 or None, got 0"),
    (lambda: simulate(duration="1"), TypeError, "duration: expected a number of seconds, got str '1'"),
    (lambda: simulate(duration=True), TypeError, "duration: expected a number of seconds, got bool"),
    (lambda: simulate(robot="r"), TypeError, "robot: expected a Robot for the scenario's parameters or None, got str"),
    (lambda: simulate(controller=object(), duration=0.1), TypeError, "controller: expected an object with rate"),
    (lambda: plant("paper"), TypeError, "scenario: expected a Scenario (e.g. Scenario.paper()), got str"),
    (lambda: load_params(3), TypeError, "path: expected a file name, got int 3"),
    (lambda: load_gains(3.5), TypeError, "path: expected a file name, got float 3.5"),
    # a configuration as a (10, 1) column is checked, not skipped; other shapes are named
    (lambda: Robot().ee_pose(_bad((10, 1))), ValueError, "q[3:7]: the base quaternion must have norm 1"),
    (lambda: Robot().mass_matrix(_bad((10, 1))), ValueError, "q[3:7]: the base quaternion must have norm 1"),
    (lambda: Robot().mass_matrix(_q((2, 5))), ValueError, "mass_matrix: q must have shape (10,) or (n, 10), got"),
    (lambda: Robot().mass_matrix(np.zeros(9)), ValueError, "mass_matrix: q must have shape (10,), got (9,)"),
    # physical bounds through every loader
    (
        lambda: Scenario.from_settings(**{"surface.height": 1e12}),
        ValueError,
        "surface.height: must be within [-1000, 1000]",
    ),
    (lambda: Scenario.from_settings(**{"rates.attitude": 1e-300}), ValueError, "rates.attitude: must be within [0.1"),
    (
        lambda: Scenario.from_settings(**{"rates.manipulator": 0.01, "rates.attitude": 0.01}),
        ValueError,
        "rates.manipulator: must be within",
    ),
    (lambda: Scenario.from_settings(surface={"height": -5e3}), ValueError, "surface.height: must be within"),
    (
        lambda: Scenario.from_dict({**S.to_dict(), "initial_gap": 50.0}),
        ValueError,
        "initial_gap: must be within [0.0001, 10] m",
    ),
    (lambda: load_params(**{"main_body.mass": 10**400}), ValueError, "main_body.mass: must be finite"),
    (lambda: load_params(**{"link1.inertia": [1e9, 1e9, 1e9]}), ValueError, "link1.inertia[0]: must be within"),
    (lambda: load_params(**{"link1.angle_limits_deg": [-270, 45]}), ValueError, "link1.angle_limits_deg[0]: must"),
    (lambda: load_params(compliance={"rest_angle_deg": 120.0}), ValueError, "compliance.rest_angle_deg: must be"),
    (lambda: load_gains(**{"force.normal_kp": 1e300}), ValueError, "force.normal_kp: must be within [0, 100]"),
    (lambda: load_gains(**{"hold.linear_kp": 1e300}), ValueError, "hold.linear_kp: must be within"),
    (lambda: load_gains(**{"attitude.kd": 1e12}), ValueError, "attitude.kd: must be within"),
    (lambda: load_gains(**{"travel.rotary_margin_deg": 400}), ValueError, "travel.rotary_margin_deg: must be"),
    # files: the one reader refuses what is not a regular file, or too large
    (lambda: read_toml("/dev/zero"), ValueError, "/dev/zero: not a regular file"),
    (lambda: load_params("/dev/zero"), ValueError, "/dev/zero: not a regular file"),
    (lambda: load_gains("/dev/urandom"), ValueError, "/dev/urandom: not a regular file"),
    (lambda: Scenario.from_settings("/dev/null"), ValueError, "/dev/null: not a regular file"),
    (lambda: read_toml("/"), ValueError, "/: is a folder, not a TOML file"),
    (lambda: read_toml("/" + "y" * 300), ValueError, "cannot be read (File name too long)"),
    # the UDP ends: ports, latency, a controller with no plant
    (lambda: serve_plant(70000), ValueError, "--port: a UDP port is a whole number from 0"),
    (lambda: serve_plant(-1), ValueError, "--port: a UDP port is a whole number"),
    (lambda: serve_plant(0, latency=float("inf")), ValueError, "latency: must be within [0, 1000] ms"),
    (lambda: serve_plant(0, latency=float("nan")), ValueError, "latency: must be within [0, 1000] ms"),
    (lambda: serve_plant(0, connect_timeout=0.2), TimeoutError, "no controller said HELLO within 0.2 s"),
    (lambda: run_controller(0), ValueError, "--connect: a UDP port is a whole number from 1 to 65535"),
    (lambda: run_controller(_closed_port(), timeout=0.3), TimeoutError, "no answer from a plant on udp://127.0.0.1"),
]


@pytest.mark.parametrize(("call", "kind", "message"), API, ids=[m[:60] for _, _, m in API])
def test_the_api_refuses_with_a_named_error(call, kind, message):
    with pytest.raises(kind) as exc:
        call()
    assert message in str(exc.value)


def test_a_bad_setup_reaching_the_c_driver_is_a_status_not_a_signal():
    """Python's checks bypassed: the driver itself refuses a period count < 1 (once a SIGFPE at ``k % 0``), a
    substep count < 1 and a period that is not > 0, before any division."""
    from dataclasses import replace

    from spacemanip.run.case import loop_inputs
    from spacemanip.run.native import Driver

    robot = Robot(S.params)
    case = loop_inputs(S, robot, G, duration=0.1)
    for per_ctrl in (0, -2):  # sm_start takes it (the plant API has no control period); sm_run refuses it
        loop = Driver(*case.args(), external=False, aligned=robot.aligned_geometry)
        loop.model.per_ctrl = per_ctrl
        with pytest.raises(DriverError, match="setup out of range") as exc:
            loop.run()
        assert exc.value.code == -8
    for bad in ({"n_sub": 0}, {"h_s": float("nan")}, {"h_s": -1e-3}, {"h_s": float("inf")}):
        with pytest.raises(DriverError, match="setup out of range") as exc:
            Driver(*replace(case, **bad).args(), external=False, aligned=robot.aligned_geometry)
        assert exc.value.code == -8, bad


# ------------------------------------------------------------------ the bounds' file
def _numeric_keys(file: str) -> list[str]:
    raw = read_default({"paper": "paper.toml", "scenario": "scenario.toml", "gains": "gains.toml"}[file])
    raw.pop("report", None)  # the tuning report beside the gains: not an input
    out = []
    for key, value in raw.items():
        items = value.items() if isinstance(value, dict) else [(None, value)]
        for k, v in items:
            first = v[0] if isinstance(v, list) and v else v
            if isinstance(first, (int, float)) and not isinstance(first, bool):
                out.append(key if k is None else f"{key}.{k}")
    return out


@pytest.mark.parametrize("file", ["paper", "scenario", "gains"])
def test_every_numeric_key_has_a_physical_bound_with_its_reason_and_its_default_inside(file):
    keys = _numeric_keys(file)
    assert len(keys) >= {"paper": 40, "scenario": 25, "gains": 14}[file]
    defaults = {"paper": read_default("paper.toml"), "scenario": read_default("scenario.toml")}.get(
        file, read_default("gains.toml")
    )
    for key in keys:
        bound = bound_of(file, key)
        assert bound is not None, f"{file}: {key} has no bound in data/bounds.toml"
        assert bound["min"] <= bound["max"] and len(bound["why"]) > 20, key
        head, _, tail = key.partition(".")
        value = defaults[head][tail] if tail else defaults[head]
        for x in value if isinstance(value, list) else [value]:
            assert bound["min"] <= x <= bound["max"], f"{key}: its default {x} is outside its own bound"
    # the bounds' file names no key that does not exist
    known = {s.key for s in settings(file)}
    named = read_default("bounds.toml")[file]
    for head, entry in named.items():
        inner = [head] if "why" in entry else [f"{head}.{k}" for k in entry]
        assert set(inner) <= known, (file, set(inner) - known)


# ------------------------------------------------------------------ a saved run: its series checked on load
@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    root = tmp_path_factory.mktemp("saved")
    a, b = simulate(duration=0.3), simulate(Scenario.from_settings(approach_speed=0.02), duration=0.3)
    a.save(root / "a")
    b.save(root / "b")
    return root


def _copy(saved: Path, tmp_path: Path, name: str = "a") -> Path:
    out = tmp_path / name
    shutil.copytree(saved / name, out)
    return out


def _as_old_record(run: Path) -> None:
    """Turn a saved run into what a save before seals and Parquet wrote: timeseries.csv, its hash, no seal."""
    result = Result.load(run)
    result.to_dataframe().to_csv(run / "timeseries.csv", float_format="%.17g")
    series = (run / "timeseries.csv").read_bytes()
    record = json.loads((run / "run.json").read_text())
    for key in ("seal", "files"):
        del record[key]
    record["timeseries"] = {"rows": len(result.t), "bytes": len(series), "sha256": hashlib.sha256(series).hexdigest()}
    (run / "run.json").write_text(json.dumps(record, indent=2) + "\n")
    (run / "timeseries.parquet").unlink()


def test_a_truncated_series_is_refused(saved, tmp_path):
    run = _copy(saved, tmp_path)
    data = (run / "timeseries.parquet").read_bytes()
    (run / "timeseries.parquet").write_bytes(data[:-100])
    with pytest.raises(ValueError, match=r"timeseries\.parquet: changed since it was written"):
        Result.load(run)


def test_an_edited_series_is_refused(saved, tmp_path):
    run = _copy(saved, tmp_path)
    data = bytearray((run / "timeseries.parquet").read_bytes())
    data[len(data) // 2] ^= 0x01  # one bit, same size
    (run / "timeseries.parquet").write_bytes(bytes(data))
    with pytest.raises(ValueError, match="SHA-256"):
        Result.load(run)


def test_another_runs_series_is_refused(saved, tmp_path):
    run = _copy(saved, tmp_path)
    shutil.copy(saved / "b" / "timeseries.parquet", run / "timeseries.parquet")  # the metrics of one, the data of b
    with pytest.raises(ValueError, match=r"timeseries\.parquet: changed since it was written"):
        Result.load(run)


def test_an_old_records_series_is_still_checked(saved, tmp_path, monkeypatch):
    monkeypatch.setattr(storage, "_warned", set())  # the warning is once per process
    run = _copy(saved, tmp_path)
    _as_old_record(run)
    text = (run / "timeseries.csv").read_text()
    line = text.splitlines()[100]
    (run / "timeseries.csv").write_text(text.replace(line, line.replace("0", "1", 1), 1))  # one digit, same size
    with pytest.raises(ValueError, match="the series was truncated, edited or is another run's"), pytest.warns(
        UserWarning
    ):
        Result.load(run)


def test_a_damaged_record_is_refused(saved, tmp_path):
    run = _copy(saved, tmp_path)
    (run / "run.json").write_text("{ not json")
    with pytest.raises(ValueError, match="not a run's record"):
        Result.load(run)
    (run / "run.json").write_text("[]")
    with pytest.raises(ValueError, match="a JSON list, not an object"):
        Result.load(run)
    (run / "run.json").unlink()
    with pytest.raises(FileNotFoundError):
        Result.load(run)


def test_an_intact_run_loads_and_a_record_from_before_the_seals_loads_with_a_warning(saved, tmp_path, monkeypatch):
    monkeypatch.setattr(storage, "_warned", set())
    r = Result.load(saved / "a")
    record = json.loads((saved / "a" / "run.json").read_text())
    assert len(r.t) == 301 and r.metrics == record["metrics"] and record["seal"]["kind"] == "sha256"
    run = _copy(saved, tmp_path)
    _as_old_record(run)
    with pytest.warns(UserWarning, match="written before this version's seals"):
        old = Result.load(run)
    assert np.array_equal(old.q, r.q) and old.metrics == r.metrics


# ------------------------------------------------------------------ saving: a link refused, the umask honoured
def test_a_save_onto_a_symlink_is_refused_and_the_link_kept(saved, tmp_path):
    target = tmp_path / "elsewhere"
    target.mkdir()
    (tmp_path / "link").symlink_to(target)
    with pytest.raises(ValueError, match="is a symbolic link"):
        Result.load(saved / "a").save(tmp_path / "link")
    assert (tmp_path / "link").is_symlink() and list(target.iterdir()) == []


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o755), (0o027, 0o750), (0o077, 0o700)])
def test_a_saved_folder_honours_the_umask(saved, tmp_path, umask, mode):
    r = Result.load(saved / "a")
    old = os.umask(umask)
    try:
        r.save(tmp_path / "run")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "run").stat().st_mode) == mode
    assert stat.S_IMODE((tmp_path / "run" / "run.json").stat().st_mode) == 0o666 & ~umask


def test_hil_out_replaces_its_own_earlier_run(tmp_path, capsys):
    from spacemanip.cli import main

    out = tmp_path / "rt"
    assert main(["hil", "--duration", "0.2", "--quiet", "--out", str(out)]) in (0, 1)
    first = (out / "run.json").read_text()
    assert main(["hil", "--duration", "0.3", "--quiet", "--out", str(out)]) in (0, 1), capsys.readouterr().err
    assert (out / "run.json").read_text() != first and (out / "realtime_vs_offline.png").exists()
