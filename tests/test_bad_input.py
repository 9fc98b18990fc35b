"""The failure contract: every bad input a clear refusal naming the field and its bound, nothing half-written.

One table per surface: the command line (exit code, the message, no file
written), the Python API (exception type and message), then the faults that
need a process of their own: Ctrl-C inside the compiled loop, threads sharing
a robot, a corrupt compile cache, a save killed mid-way.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from spacemanip import Robot, Scenario, load_gains, load_params, simulate, simulate_batch
from spacemanip.cli import main
from spacemanip.errors import SimulationDiverged
from spacemanip.outcome.results import Result
from spacemanip.run.control import Command
from tests.conftest import random_state

SPACEMANIP = [sys.executable, "-m", "spacemanip.cli"]

# ------------------------------------------------------------------ the command line
# (arguments, exit code, what stderr must say).  Paths: {tmp} is a scratch folder, {file} a file in it.
CLI = [
    # inputs that are not what they claim to be
    (["simulate", "--config", "{tmp}"], 2, "is a folder, not a TOML file"),
    (["simulate", "--gains", "{tmp}"], 2, "is a folder, not a TOML file"),
    (["simulate", "--config", "{tmp}/none.toml"], 2, "no such file"),
    (["simulate", "--config", "{latin1}"], 2, "not UTF-8 text"),
    (["simulate", "--config", "{badtoml}"], 2, "not valid TOML"),
    (["simulate", "--config", "{surface3}"], 2, "surface: expected a table of values, got 3"),
    # resource bounds
    (["simulate", "--duration", "inf"], 2, "--duration: must be a finite number > 0 s"),
    (["simulate", "--duration", "nan"], 2, "--duration: must be a finite number > 0 s"),
    (["simulate", "--duration", "-1"], 2, "--duration: must be a finite number > 0 s"),
    (["simulate", "--duration", "1e20"], 2, "GiB of memory): shorten push_duration or duration"),
    (["simulate", "--set", "push_duration=5e4"], 2, "GiB of memory): shorten push_duration or duration"),
    (["simulate", "--set", "surface.stiffness=1e12"], 2, "surface.stiffness: must be within [1, 1e+09] N/m"),
    (["simulate", "--set", "end_effector.mass=1e-300"], 2, "end_effector.mass: must be within [0.001, 100] kg"),
    # where the results go
    (["simulate", "--out", "{file}"], 2, "--out: {file} is a file, not a folder"),
    (["simulate", "--out", "{file}/run"], 2, "is a file, so"),
    (["simulate", "--out", ""], 2, "--out: expected a folder name, got an empty string"),
    (["simulate", "--out", "{tmp}"], 2, "holds other files"),
    (["tune", "--out", "{tmp}"], 2, "--out: {tmp} is a folder, not a file"),
    (["tune", "--json", "{tmp}"], 2, "--json: {tmp} is a folder, not a file"),
    (["tune", "--out", ""], 2, "--out: expected a file name, got an empty string"),
    (["tune", "--plots", "{file}"], 2, "--plots: {file} is a file, not a folder"),
    # --spec: strict types and bounds
    (["tune", "--spec", "gm_db=true"], 2, "--spec gm_db: expected a number, got bool True"),
    (["tune", "--spec", "stiffness_points=2.7"], 2, "--spec stiffness_points: expected a whole number, got float"),
    (["tune", "--spec", "sensor_delay=0.9"], 2, "--spec sensor_delay: expected a whole number, got float"),
    (["tune", "--spec", "stiffness_points=1e9"], 2, "--spec stiffness_points: expected a whole number"),
    (["tune", "--spec", "stiffness_points=1000000000"], 2, "--spec stiffness_points: must be <= 50"),
    (["tune", "--spec", "gm_db=-3"], 2, "--spec gm_db: must be > 0"),
    (["tune", "--spec", "bandwidth=3"], 2, "--spec bandwidth: unknown"),
    (["tune", "--stiffness", "1e6:1e2"], 2, "--stiffness: expected 0 < low <= high"),
    (["tune", "--restitution", "0.3,2"], 2, "--restitution: each must be in (0, 1]"),
    # the refusals the project made already: parameters, scenario, gains, travel
    (["simulate", "--set", "main_body.mass=-1"], 2, "main_body.mass: must be > 0"),
    (["simulate", "--set", "main_body.mass=nan"], 2, "main_body.mass: must be finite"),
    (["simulate", "--set", "main_body.mass=true"], 2, "main_body.mass: expected a number, got bool"),
    (["simulate", "--set", "main_body.inertia=[1, 1, 5]"], 2, "main_body.inertia: moment [2] = 5.0 exceeds"),
    (["simulate", "--set", "link1.joint_axis=[1, 1, 0]"], 2, "link1.joint_axis: must be a unit vector"),
    (["simulate", "--set", "link2.stroke=[0.3, 0.1]"], 2, "link2.stroke: lower bound 0.3 must be < upper bound"),
    (["simulate", "--set", "link2.stop_stiffness=0"], 2, "link2.stop_stiffness: must be > 0"),
    (["simulate", "--set", "compliance.stop_restitution=1.5"], 2, "compliance.stop_restitution: must be in (0, 1]"),
    (["simulate", "--set", "main_body.colour=1"], 2, "main_body.colour: unknown key"),
    (["simulate", "--set", "surface.wetness=1"], 2, "surface.wetness: unknown key"),
    (["simulate", "--set", "surface.restitution=0"], 2, "surface.restitution: must be in (0, 1]"),
    (["simulate", "--set", "surface.inclination_deg=95"], 2, "surface.inclination_deg: must be within ±30°"),
    (["simulate", "--set", "desired_force=50"], 2, "desired_force: must be <= link2.force_limit"),
    (["simulate", "--set", "approach_speed=1"], 2, "approach_speed: must be within [1e-09, 0.1] m/s"),
    (["simulate", "--set", "initial_extension=0.3"], 2, "initial_extension: must be within link2.stroke"),
    (
        ["simulate", "--set", "compliance.rest_angle_deg=40"],
        2,
        "compliance.rest_angle_deg: must be within compliance.angle_limits_deg",
    ),
    (["simulate", "--set", "link1.angle_limits_deg=[5, 40]"], 2, "link1.angle_limits_deg: must contain 0"),
    (["simulate", "--set", "link1.angle_limits_deg=[-1, 1]"], 2, "travel.rotary_margin_deg: must be < half"),
    (["simulate", "--set", "rates.attitude=300"], 2, "rates.manipulator: must be a whole multiple of"),
    (["simulate", "--set", "touchdown_force=5"], 2, "touchdown_force: must be < desired_force"),
    (["simulate", "--set", "contact_model=magnetic"], 2, "contact_model: must be one of"),
    (["simulate", "--set", "approach_along=sideways"], 2, "approach_along: must be one of 'normal', 'arm'"),
    (["simulate", "--set", "push_rise=5"], 2, "push_rise: must be < push_duration (5.0 s)"),
    (["simulate", "--set", "push_rise=-1"], 2, "push_rise: must be >= 0"),
    (
        ["simulate", "--set", "contact_model=rigid", "--set", "end_effector.sole_compliance=5e-5"],
        2,
        "end_effector.sole_compliance: must be 0 with contact_model = 'rigid'",
    ),
    (["simulate", "--set", "end_effector.sole_compliance=-1e-5"], 2, "end_effector.sole_compliance: must be >= 0"),
    (["simulate", "--gains", "{badgain}"], 2, "force.normal_kp: must be >= 0"),
    (["simulate", "--set", "novalue"], 2, "expected key=value"),
]


@pytest.fixture
def places(tmp_path):
    (tmp_path / "a.txt").write_text("not a run\n")
    (tmp_path / "latin1.toml").write_bytes("desired_force = 3.0 # é\n".encode("latin-1"))
    (tmp_path / "bad.toml").write_text("desired_force = \n")
    (tmp_path / "surface3.toml").write_text("surface = 3\n")
    (tmp_path / "gains.toml").write_text("[force]\nnormal_kp = -1.0\n")
    return {
        "tmp": str(tmp_path),
        "file": str(tmp_path / "a.txt"),
        "latin1": str(tmp_path / "latin1.toml"),
        "badtoml": str(tmp_path / "bad.toml"),
        "surface3": str(tmp_path / "surface3.toml"),
        "badgain": str(tmp_path / "gains.toml"),
    }


@pytest.mark.parametrize(("args", "code", "message"), CLI, ids=[" ".join(a) for a, _, _ in CLI])
def test_the_command_line_refuses_before_it_runs_or_writes(args, code, message, places, capsys, monkeypatch):
    before = sorted(Path(places["tmp"]).iterdir())
    monkeypatch.chdir(places["tmp"])
    args = [a.format(**places) for a in args]
    if args[0] == "simulate":
        args.append("--quiet")
    assert main(args) == code
    err = capsys.readouterr().err
    assert message.format(**places) in err and "Traceback" not in err
    assert sorted(Path(places["tmp"]).iterdir()) == before  # nothing written


# ------------------------------------------------------------------ the Python API
def _q(quat):
    q = Robot().rest_configuration.copy()
    q[3:7] = quat
    return q


class _ReturnsNone:
    rate = 1000.0

    def reset(self, robot, scenario, q0):
        pass

    def update(self, t, m):
        return None


class _WrongShape(_ReturnsNone):
    def update(self, t, m):
        return Command(np.zeros(3))


API = [
    (lambda: Robot().ee_pose(_q([1.0, 1.0, 0.0, 0.0])), ValueError, "q[3:7]: the base quaternion must have norm 1"),
    (lambda: Robot().ee_pose(_q([0.0, 0.0, 0.0, 0.0])), ValueError, "got 0"),
    (lambda: Robot().mass_matrix(np.tile(_q([2.0, 0, 0, 0]), (3, 1))), ValueError, "q[0, 3:7]: the base quaternion"),
    (lambda: simulate(gains=42), TypeError, "gains: expected Gains, a path to a gains TOML file or None, got int"),
    (lambda: simulate("paper"), TypeError, "scenario: expected a Scenario"),
    (
        lambda: simulate(controller=_ReturnsNone(), duration=0.1),
        TypeError,
        "update must return a Command, got NoneType",
    ),
    (
        lambda: simulate(controller=_WrongShape(), duration=0.1),
        ValueError,
        "expected 5 numbers [τ0 (3), τ1, f2], got shape",
    ),
    (lambda: simulate(duration=float("inf")), ValueError, "duration: must be a finite number > 0 s"),
    (lambda: simulate(duration=1e7), ValueError, "a sixth of this machine's"),
    (lambda: Scenario.from_settings(surface=3), ValueError, "surface: expected a table of values, got 3"),
    (
        lambda: Scenario.from_settings(**{"main_body.mass": np.str_("x")}),
        ValueError,
        "main_body.mass: expected a number",
    ),
    (lambda: load_params(main_body={"mass": -1.0}), ValueError, "main_body.mass: must be > 0"),
    (lambda: load_gains(**{"travel.linear_margin": -0.1}), ValueError, "travel.linear_margin: must be >= 0"),
    (lambda: simulate_batch([Scenario.paper()], errors="ignore"), ValueError, "errors: must be 'raise' or 'keep'"),
    (lambda: Result.load("/nonexistent/run"), FileNotFoundError, "run.json"),
]


@pytest.mark.parametrize(("call", "kind", "message"), API, ids=[m for _, _, m in API])
def test_the_api_refuses_with_a_named_error(call, kind, message):
    with pytest.raises(kind) as exc:
        call()
    assert message in str(exc.value)


def test_numbers_of_numpy_are_numbers():
    p = load_params(**{"main_body.mass": np.float32(300.0), "link1.torque_limit": np.int64(4)})
    assert p.main_body.mass == 300.0 and p.link1.torque_limit == 4.0
    assert (
        Scenario.from_settings(surface={"stiffness": 1e5}).surface.stiffness == 1e5
    )  # a section as a table, as load_params


def test_an_empty_batch_is_empty():
    r = Robot()
    assert r.forward_dynamics(np.zeros((0, 10)), np.zeros((0, 9)), np.zeros((0, 5))).shape == (0, 9)
    assert r.mass_matrix(np.zeros((0, 10))).shape == (0, 9, 9)
    assert simulate_batch([]) == []


def test_a_diverging_run_says_when_and_what():
    class Kick(_ReturnsNone):
        def update(self, t, m):
            return Command(np.array([0.0, 0.0, 0.0, 0.0, 1e12 if t > 0.05 else 0.0]))

    # the actuator limits clip the command; a NaN one is the divergence
    class NaN(_ReturnsNone):
        def update(self, t, m):
            return Command(np.full(5, np.nan) if t > 0.05 else np.zeros(5))

    simulate(controller=Kick(), duration=0.2)  # saturated, not diverged
    with pytest.raises(SimulationDiverged, match=r"t=0\.05\d* s is not 5 finite numbers"):
        simulate(controller=NaN(), duration=0.2)


# ------------------------------------------------------------------ threads
def test_a_robot_shared_by_threads_gives_the_batched_numbers():
    """Two threads × 4,000 random states on one Robot equal its batched result (each thread its own buffers)."""
    robot = Robot()
    rng = np.random.default_rng(11)
    states = [random_state(rng) for _ in range(4000)]
    Q, Z = np.array([s[0] for s in states]), np.array([s[1] for s in states])
    U = rng.normal(size=(4000, 5))
    batched = robot.forward_dynamics(Q, Z, U)
    with ThreadPoolExecutor(2) as pool:
        one_by_one = np.array(list(pool.map(lambda i: robot.forward_dynamics(Q[i], Z[i], U[i]), range(4000))))
    assert np.max(np.abs(one_by_one - batched)) <= 1e-12 * np.max(np.abs(batched))


# ------------------------------------------------------------------ processes: Ctrl-C, the cache, a killed save
def _spacemanip(*args, **kw):
    return subprocess.Popen([*SPACEMANIP, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def test_ctrl_c_stops_the_compiled_loop_at_once_and_writes_nothing(tmp_path):
    out = tmp_path / "run"
    p = _spacemanip("simulate", "--set", "push_duration=4000", "--quiet", "--out", str(out))
    time.sleep(3.0)  # well inside the 4,000 s run (~8 s of compiled loop)
    assert p.poll() is None, p.communicate()
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=10)
    assert p.returncode == 130, err
    assert time.monotonic() - t0 < 1.0
    assert "interrupted; nothing written" in err
    assert list(tmp_path.iterdir()) == []


def test_a_corrupt_cached_library_is_rebuilt_not_loaded(tmp_path):
    from spacemanip.model.backend import compiled_library

    built = compiled_library()
    cache = tmp_path / "cache"
    target = cache / built.parent.name / built.name
    target.parent.mkdir(parents=True)
    shutil.copy(built, target)
    shutil.copy(built.with_suffix(".so.sha256"), target.with_suffix(".so.sha256"))
    with open(target, "r+b") as f:  # a torn copy: what a killed build or a full disk leaves
        f.truncate(target.stat().st_size // 3)
    env = {**os.environ, "SPACEMANIP_CACHE": str(cache)}
    code = "import spacemanip; print(spacemanip.simulate(duration=0.6).metrics['touchdown_time'])"
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr  # not SIGBUS
    assert "compiling the generated model" in done.stderr
    assert target.stat().st_size == built.stat().st_size


def test_the_cache_follows_xdg_and_refuses_a_file(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "SPACEMANIP_CACHE"}
    show = "from spacemanip.model.backend import cache_dir; print(cache_dir())"
    xdg = subprocess.run(
        [sys.executable, "-c", show], env={**env, "XDG_CACHE_HOME": str(tmp_path)}, capture_output=True, text=True
    )
    assert xdg.stdout.strip() == str(tmp_path / "spacemanip")
    (tmp_path / "blocked").write_text("a file where the cache would go")
    fail = subprocess.run(
        [
            sys.executable,
            "-c",
            "import spacemanip; spacemanip.Robot().mass_matrix(spacemanip.Robot().rest_configuration)",
        ],
        env={**env, "SPACEMANIP_CACHE": str(tmp_path / "blocked")},
        capture_output=True,
        text=True,
    )
    assert fail.returncode != 0 and "is not a folder (set SPACEMANIP_CACHE" in fail.stderr


def test_save_is_whole_or_not_at_all(tmp_path):
    """A second writer is refused; a writer killed mid-save leaves scratch that the next save removes."""
    r = simulate(duration=0.6)
    run = tmp_path / "run"
    r.save(run)
    first = (run / "run.json").read_text()
    # A live writer holds the lock: another save is refused, the folder untouched.
    hold = (
        "import sys, time; from pathlib import Path; from spacemanip.outcome.storage import folder_lock\n"
        "with folder_lock(Path(sys.argv[1])):\n    print('held', flush=True); time.sleep(30)"
    )
    holder = subprocess.Popen([sys.executable, "-c", hold, str(run)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FileExistsError, match="in use by another spacemanip process"):
            r.save(run)
        assert main(["simulate", "--quiet", "--duration", "0.6", "--out", str(run)]) == 2
    finally:
        holder.kill()
        holder.wait()
    assert (run / "run.json").read_text() == first
    # A killed writer: its lock file and marked scratch stay behind (its pid is gone); the next save cleans both.
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    scratch = tmp_path / f".run.{pid}.abc123"
    scratch.mkdir()
    (scratch / ".spacemanip-scratch").write_text(f"{pid} abc123\n")
    (scratch / "timeseries.parquet").write_text("half")
    (tmp_path / ".run.lock").write_text(str(pid))
    r.save(run)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    files = ["dashboard.png", "force.png", "positions.png", "run.json", "timeseries.parquet"]
    assert sorted(p.name for p in run.iterdir()) == files
