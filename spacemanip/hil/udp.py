"""Software in the loop across a socket: the plant served over UDP, a controller process closing the loop.

The packet format (version :data:`VERSION`, little-endian), one datagram each:

======  ======  ==============================================================================
bytes   type    field
======  ======  ==============================================================================
0–3     4 s     magic ``b"SMHP"``
4–5     u16     protocol version (3; version 2 had no variant's sizes, version 1 no session field)
6–7     u16     kind: 1 HELLO (controller → plant), 2 STATE (plant → controller),
                3 COMMAND (controller → plant), 4 BYE (plant → controller: the run is over, or its
                answer to a HELLO of another variant; controller → plant: it leaves, and the
                watchdog takes over at once)
8–15    u64     session: drawn at random (nonzero) by the controller for its run, sent in its HELLO;
                every later packet of either side carries it
16–23   i64     sample index k
24–31   f64     time t = k h, s
32–33   u16     the sender's compliance variant: ``compliance.axes`` (1: the paper's hinge, 2: the gimbal)
34–35   u16     its state's size n_x (22 for axes 1, 24 for axes 2: q, z, impulse)
36–37   u16     its command's size n_u (5)
38–     f64 ×n  STATE: x (n_x) and the force sensor's reading (6, foot frame);
                COMMAND: u (n_u: τ0 (3, base frame), τ1, f2); HELLO, BYE: nothing
======  ======  ==============================================================================

A packet of another variant than the receiver's (its three sizes) is refused whole, before its payload is read:
the plant answers such a HELLO with a BYE carrying its own sizes and waits on for its controller; a controller
that hears its plant is of another variant stops, saying both in one line.

A session, as a DDS participant keeps one: the plant (:func:`serve_plant`) takes the first well-formed
HELLO with a nonzero session as its controller, and from then on accepts COMMAND and BYE only from that
address and port, carrying that session; anything else is refused and counted by reason (a HELLO from
another socket, a foreign sender, a wrong session, a stale sample, a malformed packet, a non-finite command).
The controller (:func:`run_controller`) likewise reads only STATE and BYE from the plant's address carrying its
session, for a sample after the last one it answered; it counts what it refuses and runs on.

The plant runs in lockstep: it sends sample k's STATE and waits for COMMAND k, at most ``sample_timeout`` s.
A sample whose command is late or lost holds the last one (counted); when none has come for ``watchdog`` s,
the plant's watchdog takes over (an event): it ramps the actuators' command to zero over ``release`` s and
then holds the joints with the linear joint retracted, to the end of the run.  ``latency`` injects a delay
line: the command applied at sample k is the one computed at k − latency/h (nothing before it has arrived:
zero).  The wire's statistics (:meth:`SilRun.wire`) are saved with the run in its ``run.json``.

Longer than most modules: it holds the protocol and both of its ends (the plant's session, watchdog and
records; the controller's), so that the packet format and its checks have one home.
"""

from __future__ import annotations

import math
import secrets
import socket
import struct
import time
from dataclasses import dataclass, field

import numpy as np

from spacemanip.config.gains import Gains
from spacemanip.config.robot import QUATERNION_TOLERANCE, Robot
from spacemanip.config.scenario import Scenario
from spacemanip.errors import Event
from spacemanip.hil.plant import plant
from spacemanip.model.layout import LOOP_VARIANT, RETRACT_STROKE, Variant
from spacemanip.outcome.results import Result, result_from_records
from spacemanip.run.case import Case, plant_case, prepare
from spacemanip.run.control import Measurement, controller_command, paper_controller
from spacemanip.run.events import events_from_log

__all__ = [
    "VERSION",
    "ControllerRun",
    "OtherVariant",
    "SilRun",
    "WireCounts",
    "check_port",
    "run_controller",
    "serve_plant",
]

VERSION = 3
MAGIC = b"SMHP"
HELLO, STATE, COMMAND, BYE = 1, 2, 3, 4
OTHER = -1  # what _packets yields for a packet of another variant (its kind is the sender's, not read)
KINDS = {HELLO: "HELLO", STATE: "STATE", COMMAND: "COMMAND", BYE: "BYE", OTHER: "a packet of another variant"}
HEADER = struct.Struct("<4sHHQqdHHH")
NU = 5  # the command: τ0 (3), τ1, f2 (every variant's)
NREADING = 6  # the force sensor's reading: force (3), torque (3)
MAX_LATENCY = 1.0  # s: five times the paper's force loop's delay margin (188 ms); past it nothing is learnt
KEPT_REASONS = 100  # the first refusals' reasons kept (the counts keep counting)


class OtherVariant(ValueError):
    """A well-formed packet of another compliance variant than the receiver's (its sizes differ).

    Parameters
    ----------
    theirs
        The sender's variant and sizes, in words.
    session
        The packet's session (a plant answers a HELLO in it).
    ours
        The receiver's, in words.
    """

    def __init__(self, theirs: str, session: int, ours: str):
        super().__init__(f"{theirs}, not {ours}")
        self.theirs, self.session = theirs, session


def _payload_size(kind: int, v: Variant) -> int:
    """The numbers a packet of ``kind`` carries for variant ``v``."""
    return {STATE: v.nx + NREADING, COMMAND: NU}.get(kind, 0)


def _sizes(v: Variant) -> str:
    return f"compliance.axes = {v.axes} ({v.nx} states, {NU} commands)"


def pack(kind: int, k: int, t: float, values=(), session: int = 0, v: Variant = LOOP_VARIANT) -> bytes:
    """One packet of variant ``v`` (the paper's one-axis compliance unless given).

    Parameters
    ----------
    kind
        HELLO, STATE, COMMAND or BYE.
    k, t
        The sample and its time.
    values
        The payload's numbers (as many as ``kind`` carries for ``v``).
    session
        The run's session number (the controller's draw, nonzero).
    v
        The sender's model variant: its sizes go in the header.
    """
    n = _payload_size(kind, v)
    return HEADER.pack(MAGIC, VERSION, kind, session, k, t, v.axes, v.nx, NU) + struct.pack(f"<{n}d", *values)


def unpack(data: bytes, v: Variant = LOOP_VARIANT) -> tuple[int, int, int, float, tuple[float, ...]]:
    """``(kind, session, k, t, payload)`` of a packet for a receiver of variant ``v``.

    Raises
    ------
    OtherVariant
        A well-formed header of another variant's sizes (the payload is not read).
    ValueError
        Naming what is wrong with a malformed packet.

    Parameters
    ----------
    data
        The datagram.
    v
        The receiver's model variant.
    """
    if len(data) < HEADER.size:
        raise ValueError(f"{len(data)} bytes: shorter than the {HEADER.size}-byte header")
    magic, version, kind, session, k, t, axes, nx, nu = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ValueError(f"magic {magic!r}, not {MAGIC!r}")
    if version != VERSION:
        raise ValueError(f"protocol version {version}, not {VERSION}")
    if kind not in (HELLO, STATE, COMMAND, BYE):
        raise ValueError(f"kind {kind}, not one of {sorted(k for k in KINDS if k > 0)}")
    if (axes, nx, nu) != (v.axes, v.nx, NU):
        raise OtherVariant(f"compliance.axes = {axes} ({nx} states, {nu} commands)", session, _sizes(v))
    n = _payload_size(kind, v)
    if len(data) != HEADER.size + 8 * n:
        raise ValueError(f"kind {kind} with {len(data) - HEADER.size} payload bytes, not {8 * n}")
    return kind, session, k, t, struct.unpack_from(f"<{n}d", data, HEADER.size)


def check_port(port, option: str, free: bool) -> int:
    """A UDP port number, or a ``ValueError`` naming ``option`` and the range.

    Parameters
    ----------
    port
        The number.
    option
        How an error names it (``--port``, ``--connect``).
    free
        Whether 0 (any free port, the plant's choice) is allowed.
    """
    lo = 0 if free else 1
    if isinstance(port, bool) or not isinstance(port, int) or not lo <= port <= 65535:
        what = "0 (any free one) to 65535" if free else "1 to 65535"
        raise ValueError(f"{option}: a UDP port is a whole number from {what}, got {port!r}")
    return port


@dataclass
class WireCounts:
    """What one side refused on the wire: the count, per reason, and the first reasons in words.

    Parameters
    ----------
    refused
        Packets refused.
    by_reason
        Their count per reason (``malformed``, ``foreign sender``, ``wrong session``, ``stale``, ...).
    refusals
        The first :data:`KEPT_REASONS` reasons, in words.
    """

    refused: int = 0
    by_reason: dict[str, int] = field(default_factory=dict)
    refusals: list[str] = field(default_factory=list)

    def refuse(self, reason: str, why: str) -> None:
        """Count a refused packet under ``reason``, keeping ``why`` among the first ones.

        Parameters
        ----------
        reason, why
            Its category and its description.
        """
        self.refused += 1
        self.by_reason[reason] = self.by_reason.get(reason, 0) + 1
        if len(self.refusals) < KEPT_REASONS:
            self.refusals.append(why)


@dataclass
class SilRun(WireCounts):
    """A run served over UDP: its :class:`Result` and what happened on the wire.

    Parameters
    ----------
    result
        The run (metrics and verdict as :func:`spacemanip.simulate` gives them).
    held
        Samples that held the last command (theirs was late or lost).
    watchdog_t
        When the watchdog took over (None: it never did).
    latency
        The injected delay, s.
    refused, by_reason, refusals
        What the plant refused (see :class:`WireCounts`).
    session
        The session its controller drew (0 before a HELLO).
    controller
        ``"address:port"`` of the controller that said HELLO.
    states, commands
        STATE packets sent and COMMAND packets accepted.
    """

    result: Result | None = None
    held: int = 0
    watchdog_t: float | None = None
    latency: float = 0.0
    session: int = 0
    controller: str = ""
    states: int = 0
    commands: int = 0

    def wire(self) -> dict:
        """The wire's statistics, as ``run.json`` keeps them under ``"wire"``."""
        return {
            "protocol": VERSION,
            "session": f"{self.session:016x}",
            "controller": self.controller,
            "states_sent": self.states,
            "commands_accepted": self.commands,
            "held": self.held,
            "refused": self.refused,
            "refused_by_reason": dict(sorted(self.by_reason.items())),
            "first_refusals": self.refusals[:20],
            "watchdog_t": self.watchdog_t,
            "latency_s": self.latency,
        }


@dataclass
class ControllerRun(WireCounts):
    """The controller's side of a served run: commands sent and what it refused (see :class:`WireCounts`).

    Parameters
    ----------
    refused, by_reason, refusals
        What the controller refused (see :class:`WireCounts`).
    sent
        COMMAND packets sent.
    session
        The session it drew.
    """

    sent: int = 0
    session: int = 0


def serve_plant(
    port: int,
    scenario: Scenario | Case | None = None,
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
        The case, the gains the watchdog's joint hold uses, the simulated time, checked as every run is
        (:func:`spacemanip.run.case.prepare`); or a prepared :class:`~spacemanip.run.case.Case` alone.
    latency
        Injected delay of the commands, s (a whole number of samples, at most :data:`MAX_LATENCY`).
    sample_timeout
        How long a sample waits for its command before holding the last one, s.
    watchdog
        Time without any command after which the watchdog ramps down and retracts, s.
    connect_timeout
        How long to wait for the controller's HELLO, s.
    ready
        Called with the bound port once the plant listens.

    Raises
    ------
    ValueError
        A port out of range or in use, a latency out of range, a run refused; before anything runs.
    TimeoutError
        No controller said HELLO within ``connect_timeout``.
    """
    check_port(port, "--port", free=True)
    if isinstance(scenario, Case):
        if gains is not None or duration is not None:
            raise TypeError("gains, duration: a prepared Case carries its own")
        case = scenario
    else:
        case = prepare(scenario, gains, duration)
    scenario, gains, robot, n, h = case.scenario, case.gains, case.robot, case.n_samples, case.h_s
    v = robot.variant
    if not (isinstance(latency, (int, float)) and math.isfinite(latency) and 0.0 <= latency <= MAX_LATENCY):
        raise ValueError(f"latency: must be within [0, {MAX_LATENCY * 1e3:g}] ms, got {latency!r} s")
    delay = round(latency / h)
    if abs(delay * h - latency) > 1e-9:
        raise ValueError(f"latency: must be a whole number of {h * 1e3:g} ms samples >= 0, got {latency}")
    run = SilRun(latency=latency)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except OSError as exc:
            raise ValueError(f"--port {port}: cannot serve on udp://127.0.0.1:{port} ({exc.strerror})") from None
        p = plant(case)
        if ready is not None:
            ready(sock.getsockname()[1])
        peer = _await_hello(sock, connect_timeout, run, v)
        rec = _Records(n, v)
        commands: dict[int, np.ndarray] = {}
        last = np.zeros(NU)
        last_heard, fallback = 0.0, None
        for k in range(n + 1):
            t = k * h
            rec.take(k, p, last)
            if k == n:
                break
            if fallback is None:
                sock.sendto(pack(STATE, k, t, (*p.x, *p.reading), run.session, v), peer)
                run.states += 1
                got = _await_command(sock, k, sample_timeout, run, peer, v)
                if isinstance(got, np.ndarray):
                    commands[k], last_heard = got, t
                    run.commands += 1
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
                u = np.zeros(NU)  # nothing computed that long ago has arrived yet
            else:
                run.held += 1
                u = last
            last = u
            p.step(u)
        sock.sendto(pack(BYE, n, n * h, (), run.session, v), peer)
    run.result = rec.result(case, p)
    run.result.wire = run.wire()
    return run


def _packets(sock: socket.socket, timeout: float, counts: WireCounts, v: Variant):
    """``(kind, session, k, values, sender)`` of each well-formed packet of variant ``v`` within ``timeout``; the
    malformed refused; one of another variant as ``(OTHER, session, 0, its sizes in words, sender)``."""
    end = time.monotonic() + timeout
    while (left := end - time.monotonic()) > 0:
        sock.settimeout(left)
        try:
            data, sender = sock.recvfrom(4096)
        except TimeoutError:
            return
        except ConnectionRefusedError:  # an ICMP "port unreachable" for a packet sent earlier: the peer is gone
            yield None, 0, 0, (), None
            continue
        try:
            kind, session, k, _, values = unpack(data, v)
        except OtherVariant as exc:
            yield OTHER, exc.session, 0, exc.theirs, sender
            continue
        except ValueError as exc:
            counts.refuse("malformed", f"from {_address(sender)}: {exc}")
            continue
        yield kind, session, k, values, sender


def _address(sender) -> str:
    return f"{sender[0]}:{sender[1]}"


def _await_hello(sock: socket.socket, timeout: float, run: SilRun, v: Variant):
    others = 0
    for kind, session, _, what, sender in _packets(sock, timeout, run, v):
        if kind is None:
            continue
        if kind == OTHER:  # told which variant this plant is, so that the controller stops saying so
            others += 1
            run.refuse("other variant", f"from {_address(sender)}: {what}, not the plant's {_sizes(v)}")
            sock.sendto(pack(BYE, 0, 0.0, (), session, v), sender)
        elif kind != HELLO:
            run.refuse("before hello", f"{KINDS[kind]} from {_address(sender)} before any HELLO")
        elif session == 0:
            run.refuse("no session", f"HELLO from {_address(sender)} with session 0 (a session is drawn, nonzero)")
        else:
            run.session, run.controller = session, _address(sender)
            return sender
    why = f" (refused {others} packets of another variant: the plant is {_sizes(v)})" if others else ""
    raise TimeoutError(f"no controller said HELLO within {timeout:g} s{why}")


def _await_command(
    sock: socket.socket, k: int, timeout: float, run: SilRun, peer, v: Variant
) -> np.ndarray | str | None:
    """Sample ``k``'s command from ``peer`` in ``run``'s session; ``"bye"`` when it leaves; None when none came."""
    for kind, session, seq, values, sender in _packets(sock, timeout, run, v):
        if kind is None:
            continue  # the controller's socket closed under a STATE: its silence is the watchdog's to judge
        if kind == OTHER:
            run.refuse("other variant", f"from {_address(sender)}: {values}, not the plant's {_sizes(v)}")
            continue
        if sender != peer:
            reason = "hello from another" if kind == HELLO else "foreign sender"
            run.refuse(reason, f"{KINDS[kind]} from {_address(sender)}, not the controller at {run.controller}")
            continue
        if session != run.session:
            run.refuse("wrong session", f"{KINDS[kind]} with session {session:016x}, not {run.session:016x}")
            continue
        if kind == HELLO:
            continue  # the controller's HELLO said again (it resends until the first STATE): harmless
        if kind == BYE:
            return "bye"
        if kind != COMMAND or seq != k:
            run.refuse("stale", f"{KINDS[kind]} for sample {seq} while waiting for sample {k}'s command")
            continue
        u = np.array(values)
        if not np.all(np.isfinite(u)):
            run.refuse("not finite", f"sample {k}: a command that is not finite")
            continue
        return u
    return None


class _Fallback:
    """The watchdog's commands: the last command ramped to zero, then the joints held, the linear one retracted."""

    def __init__(self, t0, last, x, gains: Gains, ramp: float, robot: Robot):
        self.t0, self.last, self.ramp, self.g = t0, np.array(last), ramp, gains
        # The joints' places in the plant's state x (the run's variant's layout): what the hold reads.
        v = robot.variant
        q0, z0 = v.q_block.start, v.z_block.start
        self.rotary, self.linear = (q0 + v.q_index(name) for name in ("theta1", "d"))
        self.rotary_rate, self.linear_rate = (z0 + v.z_index(name) for name in ("theta1_dot", "d_dot"))
        # The paper controller's retract target (derive/closed_loop.py's retract_target): the stroke back, its
        # travel margin inside the ends.
        lo, hi = robot.params.link2.stroke
        margin = gains.travel_linear_margin
        self.hold = np.array([x[self.rotary], min(max(x[self.linear] - RETRACT_STROKE, lo + margin), hi - margin)])

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        s = (t - self.t0) / self.ramp
        if s < 1.0:
            return self.last * (1.0 - s)
        g = self.g
        tau1 = -g.hold_rotary_kp * (x[self.rotary] - self.hold[0]) - g.hold_rotary_kd * x[self.rotary_rate]
        f2 = -g.hold_linear_kp * (x[self.linear] - self.hold[1]) - g.hold_linear_kd * x[self.linear_rate]
        return np.array([0.0, 0.0, 0.0, tau1, f2])


class _Records:
    """The served run's samples, as the C driver records them for :func:`spacemanip.simulate`."""

    def __init__(self, n: int, v: Variant):
        self.x, self.u, self.force = np.empty((n + 1, v.nx)), np.empty((n + 1, NU)), np.empty((n + 1, 3))
        self.foot, self.fric = np.empty((n + 1, 6)), np.empty((n + 1, 3))
        self.saturated = np.zeros(n + 1, dtype=bool)
        self.events: list[Event] = []

    def take(self, k: int, p, u: np.ndarray) -> None:
        self.x[k], self.u[k], self.force[k], self.foot[k] = p.x, u, p.wrench[:3], p.foot
        self.fric[k] = p.contact
        self.saturated[k] = p.saturated

    def result(self, case: Case, p) -> Result:
        events = events_from_log(p.events, [""]) + self.events  # the plant's first: at a tie they stay first
        normal = np.asarray(case.scenario.surface.normal)
        return result_from_records(
            case.scenario,
            case.gains,
            case.robot,
            x=self.x,
            u=self.u,
            saturated=self.saturated,
            contact_force=self.force,
            fric=self.fric,
            phase=np.full(len(self.x), ""),
            events=events,
            peak=float(max(0.0, (self.force @ normal).max())),
            foot=self.foot,
            stop_peak=p.stop_peak,
        )


def run_controller(
    port: int,
    scenario: Scenario | None = None,
    gains: Gains | None = None,
    timeout: float = 10.0,
    stop_after: float | None = None,
    hello_every: float = 0.2,
) -> ControllerRun:
    """Close the loop of a plant served on ``127.0.0.1:port`` with the Python ``PaperController``.

    It draws a session, says HELLO (again every ``hello_every`` s until the first STATE: the plant may start
    after it), then answers each STATE of its session from the plant's address with a COMMAND; packets that
    are malformed, foreign, of another session or stale are refused and counted, never fatal.

    Parameters
    ----------
    port
        The plant's UDP port.
    scenario, gains
        The case the plant serves (the controller's references come from it) and the gains (the scenario's own
        when None).
    timeout
        How long to wait for a state, s.
    stop_after
        Stop answering (a controller that goes away) at this time, s; None: to the plant's BYE.
    hello_every
        S between HELLOs until the plant answers.

    Raises
    ------
    ValueError
        A port out of range, or a plant of another compliance variant (naming both).
    TimeoutError
        No state of its session came from the plant within ``timeout`` s.
    """
    check_port(port, "--connect", free=False)
    case = plant_case(scenario)
    scenario, v = case.scenario, case.robot.variant
    controller = paper_controller(gains if gains is not None else scenario.gains)
    controller.reset(case.robot, scenario, case.q0)
    run = ControllerRun(session=secrets.randbits(64) or 1)
    plant_address = ("127.0.0.1", port)
    answered = -1  # the last sample answered
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        hello = pack(HELLO, 0, 0.0, (), run.session, v)
        sock.sendto(hello, plant_address)
        heard = time.monotonic()
        while True:
            wait = hello_every if answered < 0 else timeout
            got = next(_packets(sock, wait, run, v), False)
            if got is False or got[0] is None:  # nothing in time, or the port unreachable (no plant there yet)
                if time.monotonic() - heard >= timeout:
                    state = "the plant's state" if answered >= 0 else "a plant"
                    raise TimeoutError(
                        f"--connect {port}: no answer from {state} on udp://127.0.0.1:{port} within {timeout:g} s "
                        "(is `spacemanip hil --plant-only` serving there?)"
                    )
                if answered < 0:
                    time.sleep(0.0 if got is False else min(hello_every, 0.05))
                    sock.sendto(hello, plant_address)
                continue
            kind, session, k, values, sender = got
            if sender != plant_address:
                run.refuse("foreign sender", f"{KINDS[kind]} from {_address(sender)}, not the plant")
                continue
            if session != run.session:
                run.refuse("wrong session", f"{KINDS[kind]} with session {session:016x}, not {run.session:016x}")
                continue
            if kind == OTHER:
                raise ValueError(
                    f"--connect {port}: the plant serves {values}, this controller "
                    f"{_sizes(v)}: run both sides with the same configuration (--preset, --config, --set)"
                )
            if kind == BYE:
                return run
            if kind != STATE or k <= answered:
                run.refuse("stale", f"{KINDS[kind]} for sample {k} after sample {answered}")
                continue
            heard = time.monotonic()
            t = k * (1.0 / scenario.rates.force_sensor)  # the plant's t = k h, to the bit
            if stop_after is not None and t >= stop_after:
                return run
            x, reading = np.array(values[: v.nx]), np.array(values[v.nx :])
            if not (np.all(np.isfinite(x)) and np.all(np.isfinite(reading))):
                run.refuse("not finite", f"STATE {k}: a state or reading that is not finite")
                continue
            norm = float(np.linalg.norm(x[v.q_block][v.quaternion]))
            if not abs(norm - 1.0) <= QUATERNION_TOLERANCE:  # no plant's state: its attitude is not a rotation
                run.refuse("not a state", f"STATE {k}: a base quaternion of norm {norm:.9g}, not 1")
                continue
            m = Measurement(t, x[v.q_block], x[v.z_block], reading[:3], reading[3:])
            sock.sendto(pack(COMMAND, k, t, controller_command(controller, t, m).u, run.session, v), plant_address)
            answered = k
            run.sent += 1
