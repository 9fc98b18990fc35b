"""The plant talks to one controller (protocol 3): a session, packets from anyone else refused and counted.

The attacks of issue 27 replayed: a second socket on the machine answering each sample first with
``f2 = −40`` N (it had 500 commands applied, a 41.6 N peak against 3.08 N clean), and a BYE from another
socket (it handed the plant to its watchdog).  Both are refused now, counted by reason, and the run is the
clean one bit for bit.  The controller side is shown a fake plant that sends what a broken or foreign one
would: it counts each datagram and runs on.
"""

from __future__ import annotations

import json
import socket
import struct
import threading

import numpy as np
import pytest

from spacemanip import Scenario, simulate
from spacemanip.hil import udp
from spacemanip.hil.latency import served_run

SESSION = 0x0DDBA11_5E55_10
DURATION = 1.5  # s: touchdown at 0.5 s, a second of the push


def _controller(attack=None):
    """A controller for served_run: the paper's PaperController on its own socket in session SESSION;
    ``attack(k, t, sock, plant_at)`` is called before each answer (the attacker's turn comes first)."""
    from spacemanip import Robot
    from spacemanip.run.control import Measurement, controller_command, paper_controller

    s = Scenario.paper()
    robot = Robot(s.params)
    controller = paper_controller()
    controller.reset(robot, s, s.initial_state(robot)[0])

    def play(port):
        plant_at = ("127.0.0.1", port)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.settimeout(5.0)
            sock.sendto(udp.pack(udp.HELLO, 0, 0.0, session=SESSION), plant_at)
            while True:
                kind, _, k, t, values = udp.unpack(sock.recv(4096))
                if kind == udp.BYE:
                    return
                if attack is not None:
                    attack(k, t, sock, plant_at)
                x, reading = np.array(values[: udp.LOOP_VARIANT.nx]), np.array(values[udp.LOOP_VARIANT.nx :])
                m = Measurement(t, x[:10], x[10:19], reading[:3], reading[3:])
                sock.sendto(udp.pack(udp.COMMAND, k, t, controller_command(controller, t, m).u, SESSION), plant_at)

    return play


@pytest.fixture(scope="module")
def clean():
    return served_run(0.0, controller=_controller(), duration=DURATION, sample_timeout=1.0)


def test_a_second_socket_answering_first_is_refused_and_never_applied(clean):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:
        sent = []

        def attack(k, t, sock, plant_at):  # it knows the sample, the time and even the session
            other.sendto(udp.pack(udp.COMMAND, k, t, (0.0, 0.0, 0.0, 0.0, -40.0), SESSION), plant_at)
            sent.append(k)

        run = served_run(0.0, controller=_controller(attack), duration=DURATION, sample_timeout=1.0)
    assert len(sent) == 1500 and run.by_reason == {"foreign sender": 1500} and run.refused == 1500
    assert run.commands == 1500 and run.held == 0 and run.watchdog_t is None
    for name in ("q", "z", "force"):  # not one of the attacker's commands reached the physics
        assert np.array_equal(getattr(run.result, name), getattr(clean.result, name)), name
    assert run.result.peak_force < 3.5  # the clean push (3 N desired), not the attacker's 40 N
    assert any("not the controller at 127.0.0.1:" in why for why in run.refusals)


def test_a_bye_from_another_socket_does_not_hand_the_plant_to_its_watchdog(clean):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:

        def attack(k, t, sock, plant_at):
            if k == 500:
                other.sendto(udp.pack(udp.BYE, k, t, session=SESSION), plant_at)
                other.sendto(udp.pack(udp.HELLO, 0, 0.0, session=SESSION + 1), plant_at)  # a second controller

        run = served_run(0.0, controller=_controller(attack), duration=DURATION, sample_timeout=1.0)
    assert run.watchdog_t is None and run.by_reason == {"foreign sender": 1, "hello from another": 1}
    assert np.array_equal(run.result.q, clean.result.q)


def test_the_controllers_own_socket_in_another_session_is_refused(clean):
    def attack(k, t, sock, plant_at):  # a stale controller process that reused the port: an old session
        if k % 100 == 0:
            sock.sendto(udp.pack(udp.COMMAND, k, t, (0.0, 0.0, 0.0, 0.0, -40.0), SESSION ^ 1), plant_at)
            sock.sendto(udp.pack(udp.BYE, k, t, session=SESSION ^ 1), plant_at)

    run = served_run(0.0, controller=_controller(attack), duration=DURATION, sample_timeout=1.0)
    assert run.by_reason == {"wrong session": 30} and run.watchdog_t is None
    assert np.array_equal(run.result.q, clean.result.q)


def test_a_hello_without_a_session_is_refused_and_the_next_one_taken():
    def play(port):
        plant_at = ("127.0.0.1", port)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.sendto(udp.pack(udp.HELLO, 0, 0.0, session=0), plant_at)
            sock.sendto(udp.pack(udp.COMMAND, 0, 0.0, (0.0,) * 5, SESSION), plant_at)  # before any HELLO taken
        udp.run_controller(port)  # a proper controller, its own random session

    run = served_run(0.0, controller=play, duration=0.3, sample_timeout=1.0)
    assert run.by_reason == {"no session": 1, "before hello": 1} and run.commands == 300
    assert run.session not in (0, SESSION)


def test_the_wire_statistics_are_saved_in_run_json(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:

        def attack(k, t, sock, plant_at):
            if k < 3:
                other.sendto(b"SMHP garbage", plant_at)

        run = served_run(0.0, controller=_controller(attack), duration=0.3, sample_timeout=1.0)
    run.result.save(tmp_path / "run")
    wire = json.loads((tmp_path / "run" / "run.json").read_text())["wire"]
    assert wire["protocol"] == udp.VERSION and wire["session"] == f"{SESSION:016x}" and wire["states_sent"] == 300
    assert wire["commands_accepted"] == 300 and wire["refused"] == 3
    assert (
        wire["refused_by_reason"] == {"malformed": 3} and "shorter than the 38-byte header" in wire["first_refusals"][0]
    )
    from spacemanip.outcome.results import Result

    assert Result.load(tmp_path / "run").wire == wire


# ------------------------------------------------------------------ the controller side
def _fake_plant(script):
    """A plant that is not one: bound on a free port; ``script(sock, controller, session)`` talks to the
    controller after its HELLO.  Returns (port, thread)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(10.0)

    def serve():
        with sock:
            data, controller = sock.recvfrom(4096)
            kind, session, *_ = udp.unpack(data)
            assert kind == udp.HELLO and session != 0
            script(sock, controller, session)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    return sock.getsockname()[1], thread


def _state(k, session, x=None):
    from spacemanip.hil.plant import plant

    x = plant().x if x is None else x
    return udp.pack(udp.STATE, k, k * 1e-3, (*x, *np.zeros(6)), session)


def test_the_controller_counts_what_a_broken_or_foreign_plant_sends_and_runs_on():
    answers = []

    def script(sock, controller, session):
        sock.sendto(b"\x00" * 7, controller)  # malformed
        sock.sendto(struct.pack("<4sHHqd", b"SMHP", 1, udp.STATE, 0, 0.0), controller)  # protocol 1
        sock.sendto(_state(0, session ^ 0xFF), controller)  # another session
        n = udp.LOOP_VARIANT.nx + 6
        bad = _state(0, session)[: udp.HEADER.size] + struct.pack(f"<{n}d", *([np.nan] * n))
        sock.sendto(bad, controller)  # not finite
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:
            other.sendto(_state(0, session), controller)  # a foreign sender
        sock.sendto(_state(0, session), controller)  # the real sample 0
        answers.append(udp.unpack(sock.recv(4096)))
        sock.sendto(_state(0, session), controller)  # sample 0 again: stale
        sock.sendto(udp.pack(udp.BYE, 1, 1e-3, session=session), controller)

    port, thread = _fake_plant(script)
    ran = udp.run_controller(port, timeout=5.0)
    thread.join(5.0)
    assert ran.sent == 1 and answers[0][0] == udp.COMMAND and answers[0][1] == ran.session
    assert ran.by_reason == {"malformed": 2, "wrong session": 1, "not finite": 1, "foreign sender": 1, "stale": 1}


def test_hil_connect_survives_a_fake_plant_sending_a_malformed_datagram(capsys):
    from spacemanip.cli import main

    def script(sock, controller, session):
        sock.sendto(b"not a packet at all", controller)
        sock.sendto(udp.pack(udp.BYE, 0, 0.0, session=session), controller)

    port, thread = _fake_plant(script)
    assert main(["hil", "--connect", str(port), "--wait", "5", "--quiet"]) == 0
    thread.join(5.0)
    assert "0 commands sent; 1 packets refused (1 malformed); the plant said BYE" in capsys.readouterr().out


def test_the_served_run_is_still_the_offline_one(clean):
    """Protocol 2 changes who may speak, not what is computed: the clean served run is simulate()'s to 1e-9."""
    r = simulate(Scenario.paper(), duration=DURATION)
    for name in ("q", "z", "force"):
        got, want = getattr(clean.result, name), getattr(r, name)
        assert np.abs(got - want).max() <= 1e-9 * np.abs(want).max(), name
    assert clean.refused == 0 and clean.held == 0


def test_hil_plant_only_saves_the_wire_with_its_run(tmp_path):
    """The command line's two processes: the plant's ``--out`` holds the session's statistics in run.json."""
    import subprocess
    import sys

    out = tmp_path / "served"
    cli = [sys.executable, "-m", "spacemanip.cli", "hil", "--quiet", "--duration", "0.3"]
    plant_side = subprocess.Popen(
        [*cli, "--plant-only", "--wait", "60", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = plant_side.stdout.readline()  # "plant: serving on udp://127.0.0.1:PORT"
        port = line.strip().rsplit(":", 1)[1]
        controller = subprocess.run([*cli, "--connect", port], capture_output=True, text=True, timeout=120)
        rest, err = plant_side.communicate(timeout=120)
    finally:
        plant_side.kill()
    assert controller.returncode == 0 and "300 commands sent; 0 packets refused" in controller.stdout
    assert plant_side.returncode in (0, 1), err  # the verdict of a 0.3 s run: it has not touched down yet
    assert "0 packets refused, watchdog never" in rest
    wire = json.loads((out / "run.json").read_text())["wire"]
    assert wire["commands_accepted"] == 300 and wire["refused"] == 0 and len(wire["session"]) == 16
