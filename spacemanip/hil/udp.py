"""Software in the loop across a socket: the plant served over UDP, a controller process closing the loop.

The packet format (version :data:`VERSION`, little-endian), one datagram each:

======  ======  ==============================================================================
bytes   type    field
======  ======  ==============================================================================
0–3     4 s     magic ``b"SMHP"``
4–5     u16     protocol version
6–7     u16     kind: 1 HELLO (controller → plant), 2 STATE (plant → controller),
                3 COMMAND (controller → plant), 4 BYE (plant → controller: the run is over;
                controller → plant: it leaves, and the watchdog takes over at once)
8–15    i64     sample index k
16–23   f64     time t = k h, s
24–     f64 ×n  STATE: x (22: q, z, impulse) and the force sensor's reading (6, foot frame);
                COMMAND: u (5: τ0 (3, base frame), τ1, f2); HELLO, BYE: nothing
======  ======  ==============================================================================

The plant (:func:`serve_plant`) runs in lockstep: it sends sample k's STATE and waits for COMMAND k, at
most ``sample_timeout`` s.  A packet that is malformed, of another version or kind, or not for sample k is
refused and counted.  A sample whose command is late or lost holds the last one (counted); when none has
come for ``watchdog`` s, the plant's watchdog takes over (an event): it ramps the actuators' command to zero
over ``release`` s and then holds the joints with the linear joint retracted, to the end of the run.
``latency`` injects a delay line: the command applied at sample k is the one computed at k − latency/h
(nothing before it has arrived: zero).
"""

from __future__ import annotations

import socket
import struct
import time
from dataclasses import dataclass, field

import numpy as np

from spacemanip.control import Measurement, controller_command, paper_controller
from spacemanip.gains import Gains, load_gains
from spacemanip.hil.plant import plant
from spacemanip.layout import NX, RETRACT_STROKE
from spacemanip.metrics import evaluate
from spacemanip.results import Event, Result, result_from_records
from spacemanip.robot import Robot
from spacemanip.scenario import Scenario

__all__ = ["VERSION", "SilRun", "run_controller", "serve_plant"]

VERSION = 1
MAGIC = b"SMHP"
HELLO, STATE, COMMAND, BYE = 1, 2, 3, 4
HEADER = struct.Struct("<4sHHqd")
PAYLOAD = {HELLO: struct.Struct("<"), STATE: struct.Struct(f"<{NX + 6}d"), COMMAND: struct.Struct("<5d")}
PAYLOAD[BYE] = PAYLOAD[HELLO]


def pack(kind: int, k: int, t: float, values=()) -> bytes:
    """One packet.

    Parameters
    ----------
    kind
        HELLO, STATE, COMMAND or BYE.
    k, t
        The sample and its time.
    values
        The payload's numbers.
    """
    return HEADER.pack(MAGIC, VERSION, kind, k, t) + PAYLOAD[kind].pack(*values)


def unpack(data: bytes) -> tuple[int, int, float, tuple[float, ...]]:
    """``(kind, k, t, payload)`` of a packet; ``ValueError`` naming what is wrong with a malformed one.

    Parameters
    ----------
    data
        The datagram.
    """
    if len(data) < HEADER.size:
        raise ValueError(f"{len(data)} bytes: shorter than the {HEADER.size}-byte header")
    magic, version, kind, k, t = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ValueError(f"magic {magic!r}, not {MAGIC!r}")
    if version != VERSION:
        raise ValueError(f"protocol version {version}, not {VERSION}")
    if kind not in PAYLOAD or len(data) != HEADER.size + PAYLOAD[kind].size:
        raise ValueError(f"kind {kind} with {len(data) - HEADER.size} payload bytes")
    return kind, k, t, PAYLOAD[kind].unpack_from(data, HEADER.size)


@dataclass
class SilRun:
    """A run served over UDP: its :class:`Result` and what happened on the wire.

    Parameters
    ----------
    result
        The run (metrics and verdict as :func:`spacemanip.simulate` gives them).
    held
        Samples that held the last command (theirs was late or lost).
    refused
        Packets refused: malformed, of another version or kind, or for another sample.
    watchdog_t
        When the watchdog took over (None: it never did).
    latency
        The injected delay, s.
    refusals
        Why the first hundred refused packets were refused.
    """

    result: Result
    held: int = 0
    refused: int = 0
    watchdog_t: float | None = None
    latency: float = 0.0
    refusals: list[str] = field(default_factory=list)


def serve_plant(
    port: int,
    scenario: Scenario | None = None,
    gains: Gains | None = None,
    duration: float | None = None,
    latency: float = 0.0,
    sample_timeout: float = 0.02,
    watchdog: float = 0.1,
    connect_timeout: float = 10.0,
    ready=None,
) -> SilRun:
    """Serve ``scenario``'s plant on ``127.0.0.1:port`` to one controller; return the run when it is over.

    Parameters
    ----------
    port
        The UDP port (0: any free one, told to ``ready``).
    scenario, gains, duration
        The case, the gains the watchdog's joint hold uses, the simulated time.
    latency
        Injected delay of the commands, s (a whole number of samples).
    sample_timeout
        How long a sample waits for its command before holding the last one, s.
    watchdog
        Time without any command after which the watchdog ramps down and retracts, s.
    connect_timeout
        How long to wait for the controller's HELLO, s.
    ready
        Called with the bound port once the plant listens.
    """
    scenario = scenario if scenario is not None else Scenario.paper()
    gains = gains if gains is not None else load_gains()
    robot = Robot(scenario.params)
    h = 1.0 / scenario.rates.force_sensor
    n = int(np.floor((scenario.duration if duration is None else duration) / h + 1e-9))
    delay = round(latency / h)
    if abs(delay * h - latency) > 1e-9 or delay < 0:
        raise ValueError(f"latency: must be a whole number of {h * 1e3:g} ms samples >= 0, got {latency}")
    p = plant(scenario, robot)
    run = SilRun(result=None, latency=latency)  # type: ignore[arg-type]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", port))
        if ready is not None:
            ready(sock.getsockname()[1])
        peer = _await_hello(sock, connect_timeout, run)
        rec = _Records(n)
        commands: dict[int, np.ndarray] = {}
        last = np.zeros(5)
        last_heard, fallback = 0.0, None
        for k in range(n + 1):
            t = k * h
            rec.take(k, p, last)
            if k == n:
                break
            if fallback is None:
                sock.sendto(pack(STATE, k, t, (*p.x, *p.reading)), peer)
                got = _await_command(sock, k, sample_timeout, run)
                if isinstance(got, np.ndarray):
                    commands[k], last_heard = got, t
                elif got == "bye" or t - last_heard >= watchdog:
                    why = "the controller left" if got == "bye" else f"no command for {t - last_heard:.3g} s"
                    run.watchdog_t = t
                    rec.events.append(Event(t, "watchdog", f"{why}: ramp down, retract"))
                    fallback = _Fallback(t, last, p.x, gains, scenario.release_duration, robot)
            if fallback is not None:
                u = fallback(t, p.x)
            elif k - delay in commands:
                u = commands.pop(k - delay)
            elif k < delay:
                u = np.zeros(5)  # nothing computed that long ago has arrived yet
            else:
                run.held += 1
                u = last
            last = u
            p.step(u)
        sock.sendto(pack(BYE, n, n * h), peer)
    run.result = rec.result(scenario, gains, robot, p, h)
    return run


def _packets(sock: socket.socket, timeout: float, run: SilRun):
    """``(kind, k, values, sender)`` of each well-formed packet that comes within ``timeout``; the rest refused."""
    end = time.monotonic() + timeout
    while (left := end - time.monotonic()) > 0:
        sock.settimeout(left)
        try:
            data, sender = sock.recvfrom(4096)
        except TimeoutError:
            return
        try:
            kind, k, _, values = unpack(data)
        except ValueError as exc:
            _refuse(run, str(exc))
            continue
        yield kind, k, values, sender


def _await_hello(sock: socket.socket, timeout: float, run: SilRun):
    for kind, _, _, sender in _packets(sock, timeout, run):
        if kind == HELLO:
            return sender
        _refuse(run, f"kind {kind} before HELLO")
    raise TimeoutError(f"no controller said HELLO within {timeout:g} s")


def _await_command(sock: socket.socket, k: int, timeout: float, run: SilRun) -> np.ndarray | str | None:
    """Sample ``k``'s command; ``"bye"`` when the controller leaves; None when none came in ``timeout``."""
    for kind, seq, values, _ in _packets(sock, timeout, run):
        if kind == BYE:
            return "bye"
        if kind != COMMAND or seq != k:
            _refuse(run, f"kind {kind} for sample {seq} while waiting for sample {k}'s command")
            continue
        u = np.array(values)
        if not np.all(np.isfinite(u)):
            _refuse(run, f"sample {k}: a command that is not finite")
            continue
        return u
    return None


def _refuse(run: SilRun, why: str) -> None:
    run.refused += 1
    if len(run.refusals) < 100:  # the first hundred reasons are kept; the count keeps counting
        run.refusals.append(why)


class _Fallback:
    """The watchdog's commands: the last command ramped to zero, then the joints held, the linear one retracted."""

    def __init__(self, t0, last, x, gains: Gains, ramp: float, robot: Robot):
        self.t0, self.last, self.ramp, self.g = t0, np.array(last), ramp, gains
        # The paper controller's retract target (derive/closed_loop.py's retract_target): the stroke back, its
        # travel margin inside the ends.
        lo, hi = robot.params.link2.stroke
        margin = gains.travel_linear_margin
        self.hold = np.array([x[7], min(max(x[8] - RETRACT_STROKE, lo + margin), hi - margin)])

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        s = (t - self.t0) / self.ramp
        if s < 1.0:
            return self.last * (1.0 - s)
        g = self.g
        tau1 = -g.hold_rotary_kp * (x[7] - self.hold[0]) - g.hold_rotary_kd * x[17]
        f2 = -g.hold_linear_kp * (x[8] - self.hold[1]) - g.hold_linear_kd * x[13]
        return np.array([0.0, 0.0, 0.0, tau1, f2])


class _Records:
    """The served run's samples, as the C driver records them for :func:`spacemanip.simulate`."""

    def __init__(self, n: int):
        self.x, self.u, self.force = np.empty((n + 1, NX)), np.empty((n + 1, 5)), np.empty((n + 1, 3))
        self.foot, self.fric = np.empty((n + 1, 6)), np.empty((n + 1, 3))
        self.saturated = np.zeros(n + 1, dtype=bool)
        self.events: list[Event] = []

    def take(self, k: int, p, u: np.ndarray) -> None:
        self.x[k], self.u[k], self.force[k], self.foot[k] = p.x, u, p.wrench[:3], p.foot
        self.fric[k] = p.contact
        self.saturated[k] = p.saturated

    def result(self, scenario, gains, robot, p, h) -> Result:
        from spacemanip.simulation import _events

        n = len(self.x)
        events = sorted(_events(p.events, [""]) + self.events, key=lambda e: e.t)
        normal = np.asarray(scenario.surface.normal)
        result = result_from_records(
            scenario,
            gains,
            robot,
            t=np.arange(n) * h,
            x=self.x,
            u=self.u,
            saturated=self.saturated,
            contact_force=self.force,
            contacts=self.fric[:, 0].round().astype(int),
            slipping=self.fric[:, 1] > 0.5,
            slid=self.fric[:, 2],
            phase=np.full(n, ""),
            events=events,
            peak=float(max(0.0, (self.force @ normal).max())),
            foot=self.foot,
            stop_peak=p.stop_peak,
        )
        result.metrics = evaluate(result)
        return result


def run_controller(
    port: int,
    scenario: Scenario | None = None,
    gains: Gains | None = None,
    timeout: float = 10.0,
    stop_after: float | None = None,
) -> int:
    """Close the loop of a plant served on ``127.0.0.1:port`` with the Python ``PaperController``; return the
    commands sent.

    Parameters
    ----------
    port
        The plant's UDP port.
    scenario, gains
        The case the plant serves (the controller's gains and references come from it).
    timeout
        How long to wait for a state, s.
    stop_after
        Stop answering (a controller that goes away) at this time, s; None: to the plant's BYE.
    """
    scenario = scenario if scenario is not None else Scenario.paper()
    robot = Robot(scenario.params)
    controller = paper_controller(gains if gains is not None else load_gains())
    controller.reset(robot, scenario, scenario.initial_state(robot)[0])
    sent = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.settimeout(timeout)
        plant_address = ("127.0.0.1", port)
        sock.sendto(pack(HELLO, 0, 0.0), plant_address)
        while True:
            kind, k, t, values = unpack(sock.recvfrom(4096)[0])
            if kind == BYE:
                return sent
            if stop_after is not None and t >= stop_after:
                return sent
            x, reading = np.array(values[:NX]), np.array(values[NX:])
            m = Measurement(t, x[:10], x[10:19], reading[:3], reading[3:])
            sock.sendto(pack(COMMAND, k, t, controller_command(controller, t, m).u), plant_address)
            sent += 1
