"""The plant outside Python (issue: Section 5 hardware simulation): the plant API, the simulator table, C alone."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from spacemanip import Scenario, simulate
from spacemanip.hil import plant
from spacemanip.hil.build import build_plant, write_case
from spacemanip.model.backend import compiler
from spacemanip.run.native import DriverError

ROOT = Path(__file__).resolve().parent.parent


def _drive(scenario, result, feed=None):
    """The full plant driven by ``result``'s commands; with ``feed``, also the table fed ``feed(readings, k)``."""
    full = plant(scenario)
    xs, readings = [full.x], [full.reading]
    for k in range(len(result.t) - 1):
        full.step(result.commands[k + 1])  # a sample's record holds the command applied up to it
        xs.append(full.x)
        readings.append(full.reading)
    xs, readings = np.array(xs), np.array(readings)
    if feed is None:
        return xs, None
    table = plant(scenario, mode="table")
    table_xs = [table.x]
    for k in range(len(result.t) - 1):
        table.step(result.commands[k + 1], feed(readings, k))
        table_xs.append(table.x)
    return xs, np.array(table_xs)


def test_the_plant_driven_by_the_commands_of_a_run_is_that_run():
    """The plant API runs the simulation's own C: driven by a run's commands, it gives the run's state exactly."""
    s = Scenario.paper()
    r = simulate(s)
    xs, _ = _drive(s, r)
    assert np.array_equal(xs[:, :10], r.q) and np.array_equal(xs[:, 10:19], r.z)


def test_the_simulator_table_fed_the_sensor_reproduces_the_base_trajectory():
    """The table, fed the force sensor's readings of a full run (trapezoidal hold over each period) and its
    commands, moves the main body as the full run did.

    The difference is the hold's: measured 1.7e-5 m and 2.4e-5 (quaternion) at 1 kHz over the 7.5 s case,
    2.2e-6 m at 2 kHz; a second-order hold's error falls ~4× per halving, so the bound at 2 kHz is a third of
    1 kHz's (a model error would not fall).
    """

    def trapezoid(readings, k):
        return 0.5 * (readings[k] + readings[k + 1])

    errors = []
    for rate in (1000.0, 2000.0):
        s = Scenario.from_settings(**{"rates.force_sensor": rate})
        full, table = _drive(s, simulate(s), trapezoid)
        errors.append(np.abs(table[:, :3] - full[:, :3]).max())
        assert np.abs(table[:, 3:7] - full[:, 3:7]).max() < 5e-5
        assert np.abs(table[:, 10:13] - full[:, 10:13]).max() < 2e-5  # m/s
    assert errors[0] < 3e-5 and errors[1] < errors[0] / 3


def test_the_plant_refuses_a_wrong_mode_or_input():
    with pytest.raises(ValueError, match="mode"):
        plant(mode="hardware")
    with pytest.raises(TypeError, match="reading"):
        plant().step(np.zeros(5), np.zeros(6))
    with pytest.raises(TypeError, match="reading"):
        plant(mode="table").step(np.zeros(5))
    with pytest.raises(ValueError, match="command: expected 5"):
        plant().step(np.zeros(4))
    with pytest.raises(ValueError, match="reading: expected 6"):
        plant(mode="table").step(np.zeros(5), np.zeros(3))
    with pytest.raises(DriverError, match="command"):
        plant().step(np.array([0.0, 0.0, 0.0, np.nan, 0.0]))


@pytest.mark.skipif(compiler() is None, reason="needs a C compiler")
def test_the_paper_case_from_c_alone_is_simulates(tmp_path):
    """examples/paper_case: the static plant library and the generated controller, no Python; its force and
    positions are simulate()'s to round-off (1e-9 N and m asked; ~1e-12 N seen)."""
    static, _ = build_plant(tmp_path / "plant")
    built = static.stat().st_mtime_ns
    assert build_plant(tmp_path / "plant")[0].stat().st_mtime_ns == built  # unchanged sources: nothing rebuilt
    write_case(tmp_path / "case.txt")
    exe = tmp_path / "paper_case"
    cc = compiler()
    main = ROOT / "examples" / "paper_case" / "main.c"
    subprocess.run([cc, "-O2", f"-I{tmp_path / 'plant'}", str(main), str(static), "-lm", "-o", str(exe)], check=True)
    subprocess.run([str(exe), str(tmp_path / "case.txt"), str(tmp_path / "out.csv")], check=True)
    d = np.loadtxt(tmp_path / "out.csv", delimiter=",", skiprows=1)
    r = simulate(Scenario.paper())
    push = d[:, 1:4] @ r.scenario.surface.frame.T * np.array([-1.0, -1.0, 1.0])
    assert np.array_equal(d[:, 0], r.t)
    assert np.abs(np.stack([push[:, 2], push[:, 0]], axis=1) - r.force).max() < 1e-9
    assert np.abs(d[:, 4:7] - r.base_position).max() < 1e-9
    assert np.abs(d[:, 7:10] - r.ee_position).max() < 1e-9


@pytest.fixture(scope="module")
def fmu_path(tmp_path_factory):
    if compiler() is None:
        pytest.skip("needs a C compiler")
    pytest.importorskip("fmpy")
    from spacemanip.hil.fmu import build_fmu

    return build_fmu(tmp_path_factory.mktemp("fmu"))


class _Fmu:
    """An instance of the plant's FMU through fmpy (an independent importer), by variable names."""

    def __init__(self, path, table: bool = False):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(path)
        self.vr = {v.name: v.valueReference for v in md.modelVariables if v.type == "Real"}
        names = list(self.vr)
        self.blocks = {
            key: [self.vr[n] for n in names if n.startswith(prefix)]
            for key, prefix in [("x", ("q.", "z.", "impulse.")), ("reading", "reading."), ("command", "command.")]
        }
        self.blocks["measured"] = [self.vr[n] for n in names if n.startswith("measured.")]
        self.fmu = FMU2Slave(
            guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        if table:
            self.fmu.setInteger([1], [1])
        self.fmu.exitInitializationMode()

    def get(self, block):
        return np.array(self.fmu.getReal(self.blocks[block]))

    def set(self, block, values):
        self.fmu.setReal(self.blocks[block], [float(v) for v in values])


def test_the_fmu_validates_and_co_simulates_the_paper_case_with_the_python_controller(fmu_path):
    """fmpy finds nothing wrong in the FMU; stepped by fmpy at 1 kHz with the Python PaperController closing the
    loop, it gives simulate()'s trajectory (1e-6 relative asked; ~1e-13 seen: the FMU is built without the
    host's FMA instructions, the rest is the same C)."""
    from fmpy.validation import validate_fmu

    from spacemanip import Robot
    from spacemanip.run.control import Measurement, controller_command, paper_controller

    assert validate_fmu(str(fmu_path)) == []
    s = Scenario.paper()
    robot = Robot(s.params)
    controller = paper_controller()
    controller.reset(robot, s, s.initial_state(robot)[0])
    f = _Fmu(fmu_path)
    h, n = 1e-3, round(s.duration / 1e-3)
    xs = []
    for k in range(n + 1):
        x, reading = f.get("x"), f.get("reading")
        xs.append(x)
        if k < n:
            command = controller_command(
                controller, k * h, Measurement(k * h, x[:10], x[10:19], reading[:3], reading[3:])
            )
            f.set("command", command.u)
            f.fmu.doStep(k * h, h)
    xs = np.array(xs)
    r = simulate(s)
    for got, want in ((xs[:, :10], r.q), (xs[:, 10:19], r.z), (xs[:, 19:], r.contact_impulse)):
        assert np.abs(got - want).max() <= 1e-6 * np.abs(want).max()
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException):  # a step that is not a whole number of periods is refused
        f.fmu.doStep(n * h, 0.5 * h)


def test_the_fmu_in_table_mode_moves_the_base_as_the_full_plant(fmu_path):
    """Two instances side by side for 2 s: the full plant, and the table fed its sensor readings (trapezoid)."""
    s = Scenario.paper()
    r = simulate(s, duration=2.0)
    full, table = _Fmu(fmu_path), _Fmu(fmu_path, table=True)
    before = full.get("reading")
    worst = 0.0
    for k in range(len(r.t) - 1):
        for f in (full, table):
            f.set("command", r.commands[k + 1])
        full.fmu.doStep(k * 1e-3, 1e-3)
        after = full.get("reading")
        table.set("measured", 0.5 * (before + after))
        table.fmu.doStep(k * 1e-3, 1e-3)
        before = after
        worst = max(worst, np.abs(table.get("x")[:3] - full.get("x")[:3]).max())
    assert np.abs(full.get("x")[:10] - r.q[-1]).max() < 1e-12
    assert worst < 3e-5


@pytest.mark.parametrize("contact_model", ["compliant", "rigid"])
def test_a_real_time_run_is_the_offline_run_paced_by_the_clock(contact_model):
    """Paced by absolute deadlines, the loop computes what it computes offline, bit for bit, and takes at least
    the simulated time of wall time; every sample's lateness and compute time are recorded."""
    import time

    from spacemanip.hil.realtime import run_realtime, timing_of

    t0 = time.perf_counter()
    r = run_realtime(Scenario.from_settings(contact_model=contact_model), duration=0.3)
    wall = time.perf_counter() - t0
    offline = simulate(Scenario.from_settings(contact_model=contact_model), duration=0.3)
    assert wall >= 0.3
    assert np.array_equal(r.q, offline.q) and np.array_equal(r.force, offline.force)
    assert np.all(np.isfinite(r.timing["late"])) and np.all(np.isfinite(r.timing["compute"]))
    assert r.timing["late"].min() > -1e-6  # never before its deadline
    t = timing_of(r)
    assert t.samples == 301 and t.late[0] <= t.late[1] <= t.late[2] and 0 < t.compute[0] < t.period
    with pytest.raises(ValueError, match="real-time"):
        timing_of(offline)


def test_spacemanip_hil_writes_the_run_its_timing_and_the_offline_comparison(tmp_path):
    from spacemanip.cli import main

    assert main(["hil", "--duration", "0.2", "--quiet", "--out", str(tmp_path / "rt")]) in (0, 1)
    names = {p.name for p in (tmp_path / "rt").iterdir()}
    assert {"timing.csv", "timing.png", "realtime_vs_offline.png", "timeseries.parquet", "run.json"} <= names
    timing = np.loadtxt(tmp_path / "rt" / "timing.csv", delimiter=",", skiprows=1)
    assert timing.shape == (201, 3)
    assert main(["hil", "--duration", "-1"]) == 2


def test_served_over_udp_at_zero_latency_the_run_is_the_offline_one():
    """Lockstep over the loopback address, the Python controller in this process: simulate()'s run to round-off
    (the same C plant; the controller's arithmetic in numpy rather than generated C differs by ulps, as between
    simulate's two paths: 1e-9 relative asked, ~1e-12 seen)."""
    from spacemanip.hil.latency import served_run

    run = served_run(0.0, sample_timeout=1.0)  # nothing is lost on loopback: no hiccup may count as a loss
    r = simulate(Scenario.paper())
    assert run.held == 0 and run.refused == 0 and run.watchdog_t is None
    for name in ("q", "z", "force"):
        got, want = getattr(run.result, name), getattr(r, name)
        assert np.abs(got - want).max() <= 1e-9 * np.abs(want).max(), name
    assert run.result.verdict.passed


def test_latency_below_the_delay_margin_holds_as_predicted_and_above_it_does_not():
    """The force loop's delay margin at the paper's surface is PM / ω_c = 90° / 8.34 rad/s ≈ 188 ms (the tune
    report's).  10 ms: the push is that of no latency; 100 ms: PM 42°, a 23 % overshoot predicted (24 % seen;
    within 5 points asked); 200 ms, past the margin: the loop goes unstable and the verdict fails."""
    from spacemanip.hil.latency import latency_study

    rows = {round(r["latency"] * 1e3): r for r in latency_study([0.0, 0.01, 0.1, 0.2], 90.0, 8.34)}
    assert all(rows[ms]["passed"] for ms in (0, 10, 100)) and not rows[200]["passed"]
    assert abs(rows[10]["peak"] - rows[0]["peak"]) < 0.02
    assert abs(rows[100]["overshoot"] - rows[100]["predicted_overshoot"]) < 0.05
    assert rows[200]["predicted_stable"] is False and rows[200]["overshoot"] > 1.0


SESSION = 0x5EED_0F_A_7E57  # the session these hand-written controllers say HELLO with


def _with_plant(client):
    """Serve the paper's case in a thread; ``client(sock, plant_at, command_for)`` plays its controller.

    ``command_for(t, values)`` is the Python PaperController's command for a STATE packet's payload.
    """
    import socket

    from spacemanip import Robot
    from spacemanip.hil import udp
    from spacemanip.hil.latency import served_run
    from spacemanip.run.control import Measurement, controller_command, paper_controller

    s = Scenario.paper()
    robot = Robot(s.params)
    controller = paper_controller()
    controller.reset(robot, s, s.initial_state(robot)[0])

    def command_for(t, values):
        x, reading = np.array(values[: udp.LOOP_VARIANT.nx]), np.array(values[udp.LOOP_VARIANT.nx :])
        return controller_command(controller, t, Measurement(t, x[:10], x[10:19], reading[:3], reading[3:])).u

    def play(port):
        plant_at = ("127.0.0.1", port)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.settimeout(5.0)
            sock.sendto(udp.pack(udp.HELLO, 0, 0.0, session=SESSION), plant_at)
            client(sock, plant_at, command_for)

    return served_run(0.0, controller=play)


def test_faults_on_the_wire_are_refused_held_counted_and_end_in_the_watchdog():
    """A controller that loses every 50th command, answers sample 800 too late, sends a malformed and an
    old-version packet, then goes silent at 3 s: each lost or late command holds the last one (counted), the
    bad packets and the late answer are refused (counted), and 0.1 s after the last command the watchdog
    ramps the force to zero and retracts the linear joint.  Bounded: the run ends within 30 s of wall time."""
    import struct
    import time

    from spacemanip.hil import udp

    lost = 0

    def client(sock, plant_at, command_for):
        nonlocal lost
        while True:
            kind, _, k, t, values = udp.unpack(sock.recv(4096))
            if kind == udp.BYE:
                return
            u = command_for(t, values)
            if t >= 3.0:
                continue  # gone silent
            if k == 100:
                sock.sendto(b"not a packet", plant_at)
                old = struct.pack("<4sHHQqd", b"SMHP", 0, udp.COMMAND, SESSION, k, t) + struct.pack("<5d", *u)
                sock.sendto(old, plant_at)
            if k % 50 == 49:
                lost += 1
                continue
            if k == 800:
                time.sleep(0.05)  # past the plant's 20 ms: it holds, then refuses this answer as late
            sock.sendto(udp.pack(udp.COMMAND, k, t, u, SESSION), plant_at)

    t0 = time.perf_counter()
    run = _with_plant(client)
    s = Scenario.paper()
    assert time.perf_counter() - t0 < 30
    # Held: each lost command, the 100 silent samples before the watchdog, and the one or two samples the late
    # answer spans (how many depends on when the plant's timeout and the client's sleep end); a loaded machine's
    # stall past 20 ms in this client adds one more each (room for three).
    assert lost + 100 + 1 <= run.held <= lost + 100 + 5
    assert 3 <= run.refused <= 7  # the two bad packets and the late answers
    assert any("version 0" in why for why in run.refusals) and any("while waiting" in why for why in run.refusals)
    assert run.watchdog_t == pytest.approx(3.0 + 0.1, abs=2e-3)
    assert any(e.kind == "watchdog" for e in run.result.events)
    r = run.result
    after = r.t >= run.watchdog_t + s.release_duration + 0.3
    assert np.abs(r.force[after, 0]).max() < 0.05  # the push ramped down and the foot left the surface
    d_at = r.joints[np.searchsorted(r.t, run.watchdog_t), 1]
    assert r.joints[-1, 1] < d_at - 0.02  # retracted


def test_a_controller_that_leaves_hands_over_to_the_watchdog_at_once():
    """A controller's BYE at 2 s: the plant's watchdog takes over at that sample, no timeout waited."""
    from spacemanip.hil import udp

    def client(sock, plant_at, command_for):
        while True:
            _, _, k, t, values = udp.unpack(sock.recv(4096))
            if t >= 2.0:
                sock.sendto(udp.pack(udp.BYE, k, t, session=SESSION), plant_at)
                return
            sock.sendto(udp.pack(udp.COMMAND, k, t, command_for(t, values), SESSION), plant_at)

    run = _with_plant(client)
    assert run.watchdog_t == pytest.approx(2.0, abs=1e-9) and run.held == 0
    assert any(e.kind == "watchdog" and "left" in e.detail for e in run.result.events)


# ------------------------------------------------------------------ the FMU's parameters
@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("main_body.mass", 1e12, "main_body.mass: must be within [10, 1e+06]"),
        ("main_body.mass", 0.0, "main_body.mass: must be within [10, 1e+06]"),
        ("end_effector.mass", -1.0, "end_effector.mass: must be within [0.001, 100]"),
        ("surface.stiffness", 1e15, "surface.stiffness: must be within"),
        ("surface.friction", 3.0, "surface.friction: must be within [0, 2]"),
        ("link1.angle_limits[2]", 10.0, "link1.angle_limits[2]: must be within [-3.14159, 3.14159]"),
        ("h_s", 0.0, "h_s: must be within [0.0001, 0.01]"),
        ("start.z.vx", 1e6, "start.z.vx: must be within [-1000, 1000]"),
    ],
)
def test_the_fmu_refuses_a_parameter_outside_its_bound_naming_it(fmu_path, name, value, message):
    """Each parameter has its physical bound as modelDescription.xml's min and max (the paper's case inside);
    fmi2SetReal refuses a value outside it and logs the variable and the bound (issue 27)."""
    fmu = fmu_path
    from ctypes import byref

    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import (
        FMU2Slave,
        calloc,
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
        free,
    )
    from fmpy.logging import addLoggerProxy

    md = read_model_description(fmu)
    real = {v.name: v for v in md.modelVariables if v.type == "Real"}
    assert float(real[name].min) <= float(real[name].start) <= float(real[name].max)  # the paper's case inside
    logged = []

    def logger(env, instance, status, category, text):
        logged.append(text.decode())

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))  # fmpy's: formats the FMU's printf-style message
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier)
    f.instantiate(loggingOn=True, callbacks=callbacks)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    with pytest.raises(FMICallException):
        f.setReal([real[name].valueReference], [value])
    assert any(message in m for m in logged), logged
    f.exitInitializationMode()  # refused, the value never taken: the paper's case still starts
    f.terminate()
    f.freeInstance()
