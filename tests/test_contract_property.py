"""Property-based: whatever the input, a result or a clear refusal; never a traceback, a signal or a hang.

Hypothesis draws scenario overrides (every key, values near its default or wild: NaN, infinities, 1e308,
whole numbers of hundreds of digits, strings, lists, booleans) and UDP datagrams (random bytes, and packets
with drawn header fields sent to the plant from a foreign socket and from the controller's own, and to the
controller from its plant).  Few examples each, derandomized (the same ones on every machine, no example
database written), each bounded in time by its own timeouts and a deadline.
"""

from __future__ import annotations

import math
import socket
import struct
import threading
import time
from datetime import timedelta

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from spacemanip import Scenario
from spacemanip.cli import main
from spacemanip.config import schema
from spacemanip.config.toml_reader import read_default
from spacemanip.hil import udp
from spacemanip.hil.latency import served_run

KEYS = [s.key for f in ("scenario", "paper") for s in schema.settings(f)]
BOUNDED = settings(
    max_examples=25,
    deadline=timedelta(seconds=30),
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


def _default(key: str):
    head, _, tail = key.partition(".")
    for name in ("scenario.toml", "paper.toml"):
        raw = read_default(name)
        if head in raw:
            return raw[head].get(tail) if tail else raw[head]
    return None


WILD = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e308, -1e308, 10**400, -(10**400), 2**63, -1]),
    st.integers(),
    st.booleans(),
    st.text(max_size=12),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
)


@st.composite
def overrides(draw) -> dict:
    """One to three dotted keys (now and then an unknown one), each near its default or wild."""
    out = {}
    for key in draw(st.lists(st.sampled_from([*KEYS, "surface.wetness"]), min_size=1, max_size=3, unique=True)):
        default = _default(key)
        near = None
        if isinstance(default, float):
            near = st.floats(0.5, 2.0).map(lambda f, d=default: d * f)
        elif isinstance(default, list) and default and isinstance(default[0], float):
            near = st.floats(0.5, 2.0).map(lambda f, d=default: [x * f for x in d])
        out[key] = draw(st.one_of(near, WILD) if near is not None else WILD)
    return out


def _names_a_key(message: str) -> bool:
    return any(k in message for k in (*KEYS, "surface.wetness", "duration")) and "\n" not in message


@settings(BOUNDED, max_examples=60)
@given(overrides())
def test_a_drawn_scenario_is_a_scenario_or_a_refusal_naming_a_key(drawn):
    try:
        s = Scenario.from_settings(**drawn)
    except (ValueError, TypeError) as exc:
        assert _names_a_key(str(exc)), str(exc)
        event("refused")
        return
    event("a scenario")
    assert isinstance(s, Scenario) and math.isfinite(s.duration)


@settings(BOUNDED, max_examples=12)
@given(overrides())
def test_a_drawn_command_line_runs_or_refuses_in_one_line(drawn):
    import io
    from contextlib import redirect_stderr, redirect_stdout

    sets = []
    for key, value in drawn.items():
        text = repr(value).replace("True", "true").replace("False", "false") if not isinstance(value, str) else value
        sets += ["--set", f"{key}={text}"]
    err, out = io.StringIO(), io.StringIO()
    t0 = time.monotonic()
    with redirect_stderr(err), redirect_stdout(out):
        code = main(["simulate", *sets, "--duration", "0.3", "--quiet"])
    assert time.monotonic() - t0 < 60
    text = err.getvalue()
    assert code in (0, 1, 2) and "Traceback" not in text, text
    event("refused" if code == 2 else "a result")
    if code == 2:
        assert len(text.strip().splitlines()) == 1, text
    else:
        assert "verdict" in out.getvalue()


# ------------------------------------------------------------------ datagrams
OURS = (1, udp.LOOP_VARIANT.nx, udp.NU)  # the paper's variant's sizes, as a packet's header carries them


def _datagram(session_choices):
    structured = st.builds(
        lambda version, kind, session, k, t, sizes, payload: (
            struct.pack("<4sHHQqdHHH", b"SMHP", version, kind, session, k, t, *sizes)
            + struct.pack(f"<{len(payload)}d", *payload)
        ),
        st.sampled_from([0, 1, 2, udp.VERSION, 65535]),
        st.integers(0, 6),
        st.sampled_from(session_choices),
        st.integers(-(2**63), 2**63 - 1),
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from([OURS, (2, 24, udp.NU), (1, 24, udp.NU), (0, 0, 0)]),
        st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=udp.LOOP_VARIANT.nx + 8),
    )
    return st.one_of(st.binary(max_size=320), structured)


SESSION = 0x7E57_5E55


@settings(BOUNDED, max_examples=10)
@given(st.lists(st.tuples(st.integers(0, 198), st.booleans(), _datagram([0, SESSION ^ 1, 2**64 - 1])), max_size=8))
def test_drawn_datagrams_never_stop_the_plant_nor_reach_its_physics(injected):
    """From a foreign socket, or from the controller's own in another session: every one refused and counted;
    every real command applied."""
    from spacemanip import Robot
    from spacemanip.run.control import Measurement, controller_command, paper_controller

    s = Scenario.paper()
    robot = Robot(s.params)
    controller = paper_controller()
    controller.reset(robot, s, s.initial_state(robot)[0])

    def play(port):
        plant_at = ("127.0.0.1", port)
        with (
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock,
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other,
        ):
            sock.settimeout(5.0)
            sock.sendto(udp.pack(udp.HELLO, 0, 0.0, session=SESSION), plant_at)
            while True:
                kind, _, k, t, values = udp.unpack(sock.recv(4096))
                if kind == udp.BYE:
                    return
                for at, own, data in injected:
                    if at == k:
                        (sock if own else other).sendto(data, plant_at)
                x, reading = np.array(values[: udp.LOOP_VARIANT.nx]), np.array(values[udp.LOOP_VARIANT.nx :])
                m = Measurement(t, x[:10], x[10:19], reading[:3], reading[3:])
                sock.sendto(udp.pack(udp.COMMAND, k, t, controller_command(controller, t, m).u, SESSION), plant_at)

    t0 = time.monotonic()
    run = served_run(0.0, controller=play, duration=0.2, sample_timeout=1.0)
    assert time.monotonic() - t0 < 30
    assert run.commands == 200 and run.held == 0 and run.watchdog_t is None
    assert run.refused == len(injected) == sum(run.by_reason.values())
    assert run.result is not None and len(run.result.verdict) > 0


@settings(BOUNDED, max_examples=10)
@given(st.lists(st.tuples(st.booleans(), _datagram([0, 1, 2**64 - 1])), max_size=6))
def test_drawn_datagrams_from_a_plant_never_stop_its_controller(sent):
    """A fake plant sends drawn datagrams (some in the controller's session), then BYE: the controller returns
    its counts, each datagram either answered or refused; one in its session of another variant than its own stops
    it with a one-line error naming both (its plant is not the configuration it was started for)."""
    done = threading.Event()

    def serve(sock):
        with sock:
            data, controller = sock.recvfrom(4096)
            _, session, *_ = udp.unpack(data)
            for in_session, data in sent:
                if in_session and len(data) >= udp.HEADER.size and data[:4] == b"SMHP":
                    data = data[:8] + struct.pack("<Q", session) + data[16:]
                sock.sendto(data, controller)
            time.sleep(0.05)
            sock.sendto(udp.pack(udp.BYE, 0, 0.0, session=session), controller)
            done.set()

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    threading.Thread(target=serve, args=(sock,), daemon=True).start()
    read, other = len(sent), False  # a well-formed BYE of its session ends the run: what came after it is never read
    for i, (in_session, data) in enumerate(sent):
        if not (in_session and len(data) >= udp.HEADER.size):
            continue
        magic, version, kind, *_, axes, nx, nu = udp.HEADER.unpack_from(data)
        if magic != b"SMHP" or version != udp.VERSION or kind not in (1, 2, 3, 4):
            continue
        if (axes, nx, nu) != OURS:
            other = True
            break
        if kind == udp.BYE and len(data) == udp.HEADER.size:
            read = i
            break
    t0 = time.monotonic()
    if other:
        with pytest.raises(ValueError, match=r"the plant serves compliance\.axes") as refused:
            udp.run_controller(sock.getsockname()[1], timeout=5.0)
        assert "\n" not in str(refused.value)
        return
    ran = udp.run_controller(sock.getsockname()[1], timeout=5.0)
    assert done.wait(5.0) and time.monotonic() - t0 < 10
    assert ran.sent + ran.refused == read and ran.refused == sum(ran.by_reason.values())
