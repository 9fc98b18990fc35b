"""Closed-loop simulation of Section 4: the plant, the contact and a multi-rate controller.

The plant is integrated with fixed-step RK4 substeps inside each force-sensor
period, the controller's command held between its samples (zero-order hold).
Touchdown and lift-off are located as events inside the substep in which
they happen (bisection on the gap to 1e-7 of the substep), so their times and
the phase switch do not depend on the step size.
"""

from __future__ import annotations

import math
import os
import sys
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from derive import closed_loop
from derive.closed_loop import N_RIM
from derive.end_stops import JOINT_STOPS
from spacemanip.contact import FrictionState
from spacemanip.control import (
    Command,
    Controller,
    Gains,
    Measurement,
    check_travel_margins,
    load_gains,
    paper_controller,
    release_travel,
    travel_event,
)
from spacemanip.native import EVENTS_FULL, NEED_COMMAND, ClosedLoop, DriverError
from spacemanip.robot import Robot
from spacemanip.scenario import Scenario

INITIAL_EVENTS = 4096  # room in the compiled loop's event log; a run that fills it runs again with more


class SimulationDiverged(RuntimeError):
    """The state left the range where the model means anything (non-finite, or absurd speeds)."""


@dataclass
class Event:
    """A discrete event of the run: touchdown, lift-off, slip, stick, phase changes."""

    t: float
    kind: str
    detail: str = ""


@dataclass
class Result:
    """Time histories of one run, its events and its metrics.

    Arrays are sampled at the force sensor's rate.  ``force`` is the push on
    the surface, [normal (into it, positive), tangential along the fall line];
    positions are inertial; ``joints`` = [θ1, d, φ].
    """

    scenario: Scenario
    gains: Gains | None
    t: np.ndarray
    q: np.ndarray
    z: np.ndarray
    commands: np.ndarray
    saturated: np.ndarray
    force: np.ndarray
    force_lateral: np.ndarray
    ee_position: np.ndarray
    ee_tilt: np.ndarray
    contacts: np.ndarray
    slipping: np.ndarray
    slid: np.ndarray
    phase: np.ndarray
    events: list[Event]
    peak_force: float
    contact_impulse: np.ndarray  # ∫ (surface's force on the robot) dt, inertial
    stop_peak: np.ndarray  # [θ1, d, φ]: the most each joint went past its travel (between samples too), ≥ 0
    final_contact_state: Any = None  # the contact's state at the end (anchors, modes): to restart or linearize
    metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def base_position(self) -> np.ndarray:
        return self.q[:, 0:3]

    @property
    def base_attitude(self) -> np.ndarray:
        """Quaternions (w, x, y, z) of the main body."""
        return self.q[:, 3:7]

    @property
    def joints(self) -> np.ndarray:
        return self.q[:, 7:10]

    @property
    def joint_rates(self) -> np.ndarray:
        return self.z[:, [7, 3, 8]]

    @property
    def verdict(self) -> dict[str, bool]:
        return self.metrics.get("verdict", {})

    def to_dataframe(self):
        """The time histories as a pandas DataFrame (one row per sample)."""
        import pandas as pd

        return pd.DataFrame(self._columns())

    def _columns(self) -> dict[str, np.ndarray]:
        cols: dict[str, np.ndarray] = {"t": self.t}
        cols["force_normal"], cols["force_tangential"] = self.force[:, 0], self.force[:, 1]
        cols["force_lateral"] = self.force_lateral
        for i, a in enumerate("xyz"):
            cols[f"base_{a}"] = self.q[:, i]
            cols[f"ee_{a}"] = self.ee_position[:, i]
        for i, a in enumerate("wxyz"):
            cols[f"base_q{a}"] = self.q[:, 3 + i]
        for i, name in enumerate(("theta1", "d", "phi")):
            cols[name] = self.q[:, 7 + i]
        for i, name in enumerate(("tau0_x", "tau0_y", "tau0_z", "tau1", "f2")):
            cols[name] = self.commands[:, i]
        cols["ee_tilt_deg"] = np.degrees(self.ee_tilt)
        cols["contacts"] = self.contacts
        cols["saturated"] = self.saturated.astype(int)
        cols["phase"] = self.phase
        return cols

    def save(self, folder) -> list:
        """Write ``timeseries.csv``, ``run.json`` (scenario, parameters, gains, metrics, events) and plots.

        Files are written to a temporary folder and moved into place together.
        """
        from spacemanip.results_io import save_result

        return save_result(self, folder)

    def plot(self, show: bool = False):
        """Figures 3 and 4 of the paper for this run; returns the two matplotlib figures."""
        from spacemanip.plots import plot_result

        return plot_result(self, show=show)


def rim_offsets(params) -> np.ndarray:
    """``N_RIM`` points evenly on the rim of the foot's sole (a disc), end-effector frame, from its centre."""
    a = params.end_effector.foot_half_length
    return np.array([[a * c, a * s, 0.0] for c, s in closed_loop.rim_angles()])


def initial_state(robot: Robot, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The base level and moving at the approach speed along −n; the lowest rim point ``initial_gap`` above."""
    q = robot.rest_configuration.copy()
    q[8] = scenario.initial_extension
    pos, R3 = robot.ee_pose(q)
    gaps = scenario.surface.gap(pos + rim_offsets(robot.params) @ R3.T)
    q[0:3] += scenario.surface.normal * (scenario.initial_gap - gaps.min())
    z = np.zeros(9)
    z[0:3] = -scenario.approach_speed * scenario.surface.normal
    return q, z


def substeps_for(scenario: Scenario, robot: Robot, period: float) -> int:
    """RK4 substeps per sensor period: the stiffest mode resolved at 1.5 ω h ≤ 0.3.

    The modes: the foot on the surface, ω = √(k/m_ee), and each joint on its
    end stop, ω = √(k_stop / m_j) with ``m_j = 1/(M⁻¹)_jj`` the joint's
    free-floating inertia at the start.
    """
    k = max(scenario.surface.stiffness, scenario.surface.tangential_stiffness)
    omega = math.sqrt(k / robot.params.end_effector.mass)
    q0, _ = initial_state(robot, scenario)
    inverse_inertia = np.diag(np.linalg.inv(robot.mass_matrix(q0)))
    for _, section, _, _, iz in JOINT_STOPS:
        stiffness = getattr(robot.params, section).stop_stiffness
        omega = max(omega, math.sqrt(stiffness * inverse_inertia[iz]))
    return max(1, math.ceil(period * 1.5 * omega / 0.3))


def surface_vector(scenario: Scenario, robot: Robot) -> np.ndarray:
    """The generated functions' ``surface`` input (``derive.closed_loop.SURFACE_LAYOUT``).

    The surface's stiffnesses belong to the whole foot and are shared by its
    rim points; the tangential spring is critically damped for the foot's
    mass per point.
    """
    s = scenario.surface
    m_pt = robot.params.end_effector.mass / N_RIM
    kt = s.tangential_stiffness / N_RIM
    values = {
        "normal": s.normal,
        "fall_line": s.fall_line,
        "lateral": s.lateral,
        "offset": float(s.origin @ s.normal),
        "stiffness": s.stiffness / N_RIM,
        "damping": s.damping_coefficient / N_RIM,
        "friction": s.friction,
        "tangential_stiffness": kt,
        "tangential_damping": 2.0 * math.sqrt(kt * m_pt),
        "radius": robot.params.end_effector.foot_half_length,
    }
    return np.hstack([np.atleast_1d(values[name]) for name, _ in closed_loop.SURFACE_LAYOUT])


def control_vector(scenario: Scenario, robot: Robot, gains: Gains) -> np.ndarray:
    """The generated ``paper_control``'s ``control`` input (``derive.closed_loop.CONTROL_LAYOUT``)."""
    check_travel_margins(gains, robot.params)
    values = {k: float(v) for k, v in asdict(gains).items()}
    values.update(
        desired_force=scenario.desired_force,
        touchdown_force=scenario.touchdown_force,
        push_duration=scenario.push_duration,
        release_duration=scenario.release_duration,
        period=1.0 / scenario.rates.manipulator,
        attitude_every=max(1, round(scenario.rates.manipulator / scenario.rates.attitude)),
        limits=[robot.params.link1.torque_limit, robot.params.link2.force_limit],
        base_torque_limit=robot.params.main_body.torque_limit,
        travel=[*robot.params.link1.angle_limits, *robot.params.link2.stroke],
        travel_margin=[gains.travel_rotary_margin, gains.travel_linear_margin],
        release_travel=release_travel(scenario),
    )
    return np.hstack([np.atleast_1d(values[name]) for name, _ in closed_loop.CONTROL_LAYOUT])


def _actuator_limits(robot: Robot) -> np.ndarray:
    p = robot.params
    return np.array([p.main_body.torque_limit] * 3 + [p.link1.torque_limit, p.link2.force_limit])


def simulate(
    scenario: Scenario | None = None,
    gains: Gains | str | None = None,
    controller: Controller | None = None,
    duration: float | None = None,
    robot: Robot | None = None,
    progress: bool = False,
) -> Result:
    """Run a closed-loop simulation.

    With the paper's controller (``controller`` None) the whole loop runs in
    compiled code: the generated RK4 substep, contact update and controller
    (Eqs. 8, 9, 12, 13) driven by ``spacemanip/native/closed_loop.c``.  A
    Python ``controller`` is called at each of its samples from the same
    driver, so both give the same trajectory (to rounding) for the same laws.

    Parameters
    ----------
    scenario
        The case to run (``Scenario.paper()`` when None).
    gains
        Gains of the paper's controller, or a path to a gains TOML file
        (``data/gains.toml`` when None).  Ignored when ``controller`` is given.
    controller
        Any object following :class:`spacemanip.control.Controller`.
    duration
        Simulated time, s (``scenario.duration`` when None).
    robot
        A :class:`Robot` for ``scenario.params`` to reuse (built when None).
    progress
        Print progress to stderr.

    Raises
    ------
    SimulationDiverged
        When the state becomes non-finite or leaves any physical range.
    """
    scenario = scenario if scenario is not None else Scenario.paper()
    if isinstance(gains, str) or hasattr(gains, "__fspath__"):
        gains = load_gains(gains)
    if controller is None:
        gains = gains if gains is not None else load_gains()
    robot = robot if robot is not None else Robot(scenario.params)
    duration = scenario.duration if duration is None else float(duration)
    if not duration > 0:
        raise ValueError(f"duration: must be > 0, got {duration}")
    if scenario.contact_model == "rigid":
        return _simulate_rigid(scenario, controller or paper_controller(gains), duration, robot, progress)
    return _simulate_compliant(scenario, gains, controller, duration, robot, progress)


def simulate_batch(
    scenarios: Sequence[Scenario],
    gains: Gains | str | Sequence[Gains] | None = None,
    duration: float | None = None,
    workers: int | None = None,
    errors: str = "raise",
) -> list[Result | SimulationDiverged]:
    """Run many scenarios with the paper's controller at once; one result per scenario, in the order given.

    Each run is :func:`simulate`'s compiled path; ``ctypes`` releases the GIL
    while the C loop runs, so ``workers`` threads (one per core by default)
    run in parallel.  Robots are built once per thread and parameter set.

    Parameters
    ----------
    scenarios
        The cases (e.g. ``[Scenario.paper(**{"surface.stiffness": k}) for k in ks]``).
    gains
        One set for all, a path to a gains file, or one set per scenario.
    duration
        Simulated time of every run (each scenario's own when None).
    workers
        Threads (``os.cpu_count()`` when None).
    errors
        ``"raise"``: the first run that diverges raises, naming its index;
        ``"keep"``: its :class:`SimulationDiverged` takes its place in the list.
    """
    scenarios = list(scenarios)
    if errors not in ("raise", "keep"):
        raise ValueError(f"errors: must be 'raise' or 'keep', got {errors!r}")
    if isinstance(gains, (list, tuple)):
        if len(gains) != len(scenarios):
            raise ValueError(f"gains: {len(gains)} sets for {len(scenarios)} scenarios")
        per_run = [g if isinstance(g, Gains) else load_gains(g) for g in gains]
    else:
        one = gains if isinstance(gains, Gains) else load_gains(gains)
        per_run = [one] * len(scenarios)
    local = threading.local()

    def run(i: int) -> Result | SimulationDiverged:
        robots = local.__dict__.setdefault("robots", {})
        params = scenarios[i].params
        robot = robots.get(params) or robots.setdefault(params, Robot(params))
        try:
            return simulate(scenarios[i], per_run[i], duration=duration, robot=robot)
        except SimulationDiverged as exc:
            if errors == "raise":
                raise SimulationDiverged(f"scenario {i}: {exc}") from None
            return exc

    with ThreadPoolExecutor(max_workers=workers or os.cpu_count() or 1) as pool:
        return list(pool.map(run, range(len(scenarios))))


def _control_ratio(scenario: Scenario, ctrl_rate: float) -> int:
    ratio = scenario.rates.force_sensor / ctrl_rate
    if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
        raise ValueError(
            f"controller rate {ctrl_rate} Hz must divide the force sensor's {scenario.rates.force_sensor} Hz"
        )
    return round(ratio)


def _simulate_compliant(
    scenario: Scenario,
    gains: Gains | None,
    controller: Controller | None,
    duration: float,
    robot: Robot,
    progress: bool,
) -> Result:
    q0, z0 = initial_state(robot, scenario)
    ctrl_rate = scenario.rates.manipulator
    if controller is not None:
        controller.reset(robot, scenario, q0)
        ctrl_rate = getattr(controller, "rate", ctrl_rate)
        gains = getattr(controller, "gains", None)
    h_s = 1.0 / scenario.rates.force_sensor
    n_samples = math.floor(duration / h_s + 1e-9)
    cstate0 = np.zeros(closed_loop.CSTATE_SIZE)
    cstate0[2:4] = q0[7], q0[8]  # the joints hold their initial position during the approach
    inputs = (
        robot.p,
        surface_vector(scenario, robot),
        control_vector(scenario, robot, gains) if controller is None else np.zeros(closed_loop.CONTROL_SIZE),
        _actuator_limits(robot),
        np.concatenate([q0, z0, np.zeros(3)]),
        np.zeros(closed_loop.NFRIC),
        cstate0,
        n_samples,
        _control_ratio(scenario, ctrl_rate),
        substeps_for(scenario, robot, h_s),
        h_s,
    )
    if progress:
        print("simulating …", end="", file=sys.stderr, flush=True)
    max_events = INITIAL_EVENTS
    while True:
        loop = ClosedLoop(
            *inputs, external=controller is not None, aligned=robot.aligned_geometry, max_events=max_events
        )
        py_events: list[Event] = []
        phases = list(closed_loop.PHASES)
        try:
            if controller is None:
                loop.run()
            else:
                phases = _drive(loop, controller, h_s, n_samples, py_events, progress)
            break
        except DriverError as exc:
            if exc.code != EVENTS_FULL:
                raise SimulationDiverged(str(exc)) from None
        # A stick/slip chatter filled the event log: run again with room for eight times as many.
        max_events *= 8
        if controller is not None:
            controller.reset(robot, scenario, q0)
    if progress:
        print("\rsimulating: 100.0 %                 ", file=sys.stderr)
    events = _events(loop.events, phases)
    events = sorted(events + py_events, key=lambda e: e.t)  # stable: at a tie the driver's come first
    x, fric = loop.rec_x, loop.rec_fric
    result = _result(
        scenario,
        gains,
        robot,
        t=np.arange(n_samples + 1) * h_s,
        x=x,
        u=loop.rec_u,
        saturated=loop.rec_flags[:, 0].astype(bool),
        contact_force=loop.rec_force,
        contacts=fric[:, 0].round().astype(int),
        slipping=fric[:, 1] > 0.5,
        slid=fric[:, 2],
        phase=np.array(phases)[loop.rec_flags[:, 1]],
        events=events,
        peak=loop.sim.peak,
        foot=loop.rec_foot,
        stop_peak=np.array(loop.sim.stop_peak),
    )
    f = np.array(loop.sim.fric)
    n, s = closed_loop.N_RIM, scenario.surface
    along = f[: 2 * n].reshape(n, 2)
    anchors = (s.origin @ s.normal) * s.normal + along[:, :1] * s.fall_line + along[:, 1:] * s.lateral
    T, S, L = closed_loop.TOUCHING, closed_loop.SLIPPING, closed_loop.SLID
    result.final_contact_state = FrictionState(anchors, f[T : T + n] > 0.5, f[S : S + n] > 0.5, f[L : L + n].copy())
    from spacemanip.metrics import evaluate

    result.metrics = evaluate(result)
    return result


def _events(logged: list[tuple[float, str, int]], phases: list[str]) -> list[Event]:
    """The driver's event log as :class:`Event` objects (a phase event logs the new phase's index)."""
    out, current = [], 0
    for t, kind, detail in logged:
        if kind == "phase":
            out.append(Event(t, "phase", f"{phases[current]} → {phases[detail]}"))
            current = detail
        elif kind in ("slip", "stick"):
            out.append(Event(t, kind, f"rim point {detail}"))
        elif kind in ("end stop", "end stop left"):
            out.append(Event(t, kind, stop_detail(detail // 2, bool(detail % 2))))
        elif kind == "exhausted":
            out.append(Event(t, *travel_event(closed_loop.EXHAUSTED[detail])))
        else:
            out.append(Event(t, kind))
    return out


def stop_detail(joint: int, upper: bool) -> str:
    """An end-stop event's detail: which joint (``derive.end_stops.JOINT_STOPS``) and which end."""
    return f"{JOINT_STOPS[joint][0]} joint, {'upper' if upper else 'lower'} end"


def _drive(
    loop: ClosedLoop, controller: Controller, h_s: float, n_samples: int, events: list, progress: bool
) -> list[str]:
    """The per-sample path: the driver stops at each control sample and ``controller`` answers.

    Returns the phase labels by the codes the driver recorded (the paper's, then any new ones the controller used).
    """
    phases = list(closed_loop.PHASES)
    phase = phases[0]
    code = 0
    x = np.ctypeslib.as_array(loop.sim.x)
    average = np.ctypeslib.as_array(loop.sim.average)
    every = max(1, n_samples // 20)
    rc = loop.run()
    while rc == NEED_COMMAND:
        k = loop.sim.k
        t = k * h_s
        m = Measurement(t, x[:10].copy(), x[10:19].copy(), average[:3].copy(), average[3:].copy())
        cmd: Command = controller.update(t, m)
        raw = np.asarray(cmd.u, dtype=float)
        if raw.shape != (5,) or not np.all(np.isfinite(raw)):
            raise SimulationDiverged(f"controller command at t={t:.4f} s is not 5 finite numbers: {raw}")
        events.extend(Event(t, kind, detail) for kind, detail in cmd.events)
        if cmd.phase != phase:
            events.append(Event(t, "phase", f"{phase} → {cmd.phase}"))
            phase = cmd.phase
            if phase not in phases:
                phases.append(phase)
            code = phases.index(phase)
        if progress and k % every == 0:
            print(f"\rsimulating: {100 * k / n_samples:5.1f} % (t = {t:6.2f} s)", end="", file=sys.stderr)
        rc = loop.resume(raw, code)
    return phases


def _result(
    scenario,
    gains,
    robot,
    *,
    t,
    x,
    u,
    saturated,
    contact_force,
    contacts,
    slipping,
    slid,
    phase,
    events,
    peak,
    foot=None,
    stop_peak=None,
):
    """A :class:`Result` from the sampled histories (``x`` = [q, z, ∫ contact force]).

    ``foot`` holds each sample's contact point and sole normal (computed from ``x`` when None);
    ``stop_peak`` the most each joint went past its travel (from the samples when None).
    """
    if stop_peak is None:
        stop_peak = np.abs(robot.end_stops(x[:, :10], x[:, 10:19])[3]).max(axis=0, initial=0.0)
    s = scenario.surface
    push = contact_force @ s.frame.T * np.array([-1.0, -1.0, 1.0])  # [along the fall line, lateral, into the surface]
    if foot is None:
        pos, R3 = robot.ee_pose(x[:, :10])
        sole = R3[:, :, 2]
    else:
        pos, sole = foot[:, :3], foot[:, 3:]
    # Signed tilt of the foot's sole from the surface, about the lateral axis.
    tilt = np.arctan2(np.cross(s.normal, sole) @ s.lateral, sole @ s.normal)
    return Result(
        scenario=scenario,
        gains=gains,
        t=t,
        q=x[:, :10],
        z=x[:, 10:19],
        commands=u,
        saturated=saturated,
        force=np.stack([push[:, 2], push[:, 0]], axis=1),
        force_lateral=push[:, 1],
        ee_position=pos,
        ee_tilt=tilt,
        contacts=contacts,
        slipping=slipping,
        slid=slid,
        phase=phase,
        events=events,
        peak_force=peak,
        contact_impulse=x[:, 19:22],
        stop_peak=stop_peak,
    )


def _simulate_rigid(scenario: Scenario, controller: Controller, duration: float, robot: Robot, progress: bool):
    """The rigid contact model (:mod:`spacemanip.rigid_contact`): a Python loop, one step per sensor sample."""
    from spacemanip.rigid_contact import RigidPlant, RigidState, advance_rigid

    plant = RigidPlant(robot, scenario.surface, rim_offsets(robot.params), scenario.surface.restitution)
    fs = RigidState(N_RIM)
    q0, z0 = initial_state(robot, scenario)
    controller.reset(robot, scenario, q0)
    per_ctrl = _control_ratio(scenario, getattr(controller, "rate", scenario.rates.manipulator))
    h_s = 1.0 / scenario.rates.force_sensor
    n_samples = math.floor(duration / h_s + 1e-9)

    limits = _actuator_limits(robot)
    x = np.concatenate([q0, z0, np.zeros(3)])
    rec = _Recorder(n_samples + 1)
    events: list[Event] = []
    sensor_sum = np.zeros(6)
    u = np.zeros(5)
    saturated = False
    phase = "approach"
    peak = 0.0

    def sense(x_: np.ndarray, wrench: np.ndarray):
        """The force sensor's reading (end-effector frame) of the contact wrench (inertial)."""
        _, R3 = robot.ee_pose(x_[:10])
        return np.concatenate([R3.T @ wrench[:3], R3.T @ wrench[3:]]), wrench

    reading, wrench = sense(x, plant.sense(x, u, fs))
    for k in range(n_samples + 1):
        t = k * h_s
        rec.add(t, x, u, saturated, wrench[:3], fs, phase)
        if k == n_samples:
            break
        sensor_sum += reading
        if k % per_ctrl == 0:
            avg = sensor_sum / (1 if k == 0 else per_ctrl)
            sensor_sum[:] = 0.0
            cmd: Command = controller.update(t, Measurement(t, x[:10].copy(), x[10:19].copy(), avg[:3], avg[3:]))
            raw = np.asarray(cmd.u, dtype=float)
            if raw.shape != (5,) or not np.all(np.isfinite(raw)):
                raise SimulationDiverged(f"controller command at t={t:.4f} s is not 5 finite numbers: {raw}")
            u = np.clip(raw, -limits, limits)
            saturated = bool(np.any(np.abs(raw) > limits))
            events.extend(Event(t, kind, detail) for kind, detail in cmd.events)
            if cmd.phase != phase:
                events.append(Event(t, "phase", f"{phase} → {cmd.phase}"))
                phase = cmd.phase
        impulse_before = x[19:22].copy()
        x, fs = advance_rigid(plant, x, u, fs, h_s, t, events)
        contact = plant.sense(x, u, fs)
        peak = max(peak, float(scenario.surface.normal @ contact[:3]))
        if not np.all(np.isfinite(x)) or np.max(np.abs(x[10:19])) > 1e3:
            raise SimulationDiverged(f"state diverged at t={t + h_s:.4f} s (max |z| = {np.max(np.abs(x[10:19])):.3g})")
        depth = -plant.gaps(x).min()
        if depth > 0.05:
            raise SimulationDiverged(f"the foot is {depth:.3f} m into the surface at t={t + h_s:.4f} s")
        # A rigid contact's impacts are impulses: the sensor reports the mean force over its sample.
        impulse_step = (x[19:22] - impulse_before) / h_s
        _, R3 = robot.ee_pose(x[:10])
        reading = np.concatenate([R3.T @ impulse_step, R3.T @ contact[3:]])
        wrench = np.concatenate([impulse_step, contact[3:]])
        if progress and k % max(1, n_samples // 20) == 0:
            print(f"\rsimulating: {100 * k / n_samples:5.1f} % (t = {t:6.2f} s)", end="", file=sys.stderr)
    if progress:
        print("\rsimulating: 100.0 %                 ", file=sys.stderr)

    from spacemanip.metrics import evaluate

    result = rec.result(scenario, getattr(controller, "gains", None), robot, events, peak)
    result.final_contact_state = fs
    result.metrics = evaluate(result)
    return result


class _Recorder:
    """Pre-allocated time histories of the rigid model's Python loop."""

    def __init__(self, n: int):
        self.n = 0
        self.t = np.zeros(n)
        self.x = np.zeros((n, 22))
        self.u = np.zeros((n, 5))
        self.sat = np.zeros(n, bool)
        self.force = np.zeros((n, 3))
        self.contacts = np.zeros(n, int)
        self.slipping = np.zeros(n, bool)
        self.slid = np.zeros(n)
        self.phase = np.empty(n, dtype=object)

    def add(self, t, x, u, sat, force, fs, phase):
        i = self.n
        self.t[i], self.x[i], self.u[i], self.sat[i], self.force[i] = t, x, u, sat, force
        self.contacts[i] = int(fs.touching.sum())
        self.slipping[i] = bool(fs.slipping.any())
        self.slid[i] = float(fs.slid.max())
        self.phase[i] = phase
        self.n += 1

    def result(self, scenario, gains, robot, events, peak) -> Result:
        n = self.n
        return _result(
            scenario,
            gains,
            robot,
            t=self.t[:n],
            x=self.x[:n],
            u=self.u[:n],
            saturated=self.sat[:n],
            contact_force=self.force[:n],
            contacts=self.contacts[:n],
            slipping=self.slipping[:n],
            slid=self.slid[:n],
            phase=self.phase[:n].astype(str),
            events=events,
            peak=peak,
        )
