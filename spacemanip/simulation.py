"""Closed-loop simulation of Section 4: the plant, the contact and a multi-rate controller.

:func:`simulate` runs the compiled loop: the compliant contact's generated
functions driven by ``spacemanip/native/closed_loop.c``, or the rigid
model's by ``rigid_loop.c`` (:mod:`spacemanip.rigid_contact`); :func:`simulate_many` runs
many compliant cases in SIMD lanes of the compiled period, and
:func:`simulate_batch` those groups on threads.  In the compliant loop the plant is
integrated with fixed-step RK4 substeps inside each force-sensor period, the
controller's command held between its samples (zero-order hold); touchdown
and lift-off are located inside their substep (bisection to 2⁻²⁴ of it).

Longer than most modules: it is the one home of what a compliant run needs
before the C driver takes it (the run's checks, :func:`loop_inputs`, shared
with the plant library, the FMU and the C example) and after (the records
made a :class:`Result`), so that none of them assembles a case again.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields

import numpy as np

from spacemanip.contact import FrictionState, surface_vector
from spacemanip.control import (
    Controller,
    Gains,
    Measurement,
    actuator_limits,
    control_vector,
    controller_command,
    initial_cstate,
    load_gains,
)
from spacemanip.events import events_from_log
from spacemanip.layout import (
    CONTROL_LAYOUT,
    FRIC,
    JOINT_STOPS,
    N_RIM,
    NFRIC,
    PHASES,
    Q_BLOCK,
    RECORD_FLAGS,
    RECORDS,
    Z_BLOCK,
    size,
)
from spacemanip.native import EVENTS_FULL, NEED_COMMAND, ClosedLoop, DriverError, interrupt_all, lanes
from spacemanip.progress import progress_bar
from spacemanip.results import Event, Result, SimulationDiverged, result_from_records
from spacemanip.rigid_contact import rigid_state, rigid_vector
from spacemanip.robot import Robot
from spacemanip.scenario import Scenario

__all__ = [
    "LoopInputs",
    "Result",
    "SimulationDiverged",
    "check_run",
    "loop_inputs",
    "record_budget",
    "simulate",
    "simulate_batch",
    "simulate_many",
    "substeps_for",
]

INITIAL_EVENTS = 4096  # room in the compiled loop's event log; a run that fills it runs again with more
RECORD_BYTES = 8 * (sum(n for _, n in RECORDS) + len(RECORD_FLAGS))  # per sample
RECORD_SHARE = 6  # a run's records may take a sixth of the machine's memory (4 GiB of 24: 13.8 hours at 1 kHz)
SUBSTEP_SECONDS = 1.5e-6  # one RK4 substep of the compiled loop, measured 0.8–1.5 µs here: the slow end
MAX_PREDICTED_SECONDS = 3600.0  # a run predicted to take longer than an hour is refused
MAX_SUBSTEPS = 1e6  # per sample: past it the step count itself overflows any sensible budget


def record_budget() -> int:
    """Bytes a run's records may take on the machine this runs on: a sixth of its physical memory.

    Examples
    --------
    >>> record_budget() > 0
    True
    """
    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # a platform that does not say: assume a 4 GiB machine
        memory = 4 * 2**30
    return memory // RECORD_SHARE


def substeps_for(scenario: Scenario, robot: Robot, period: float) -> int:
    """RK4 substeps per sensor period: the stiffest mode resolved at 1.5 ω h ≤ 0.3.

    The modes: the foot on the surface, ω = √(k/m_ee), and each joint on its
    end stop, ω = √(k_stop / m_j) with ``m_j = 1/(M⁻¹)_jj`` the joint's
    free-floating inertia at the start.

    Parameters
    ----------
    scenario, robot
        The case and its robot.
    period
        The sensor period, s.

    Examples
    --------
    >>> from spacemanip import Robot, Scenario
    >>> substeps_for(Scenario.paper(), Robot(), 1e-3)  # the paper's ground, 1e4 N/m, at 1 kHz
    1
    >>> substeps_for(Scenario.paper(**{"surface.stiffness": 1e6}), Robot(), 1e-3)  # rock
    8
    """
    k = max(scenario.surface.stiffness, scenario.surface.tangential_stiffness)
    omega = math.sqrt(k / robot.params.end_effector.mass)
    q0, _ = scenario.initial_state(robot)
    inverse_inertia = np.diag(np.linalg.inv(robot.mass_matrix(q0)))
    for _, section, _, _, iz in JOINT_STOPS:
        stiffness = getattr(robot.params, section).stop_stiffness
        omega = max(omega, math.sqrt(stiffness * inverse_inertia[iz]))
    n = period * 1.5 * omega / 0.3
    if not n <= MAX_SUBSTEPS:
        raise ValueError(
            f"end_effector.mass: the stiffest mode rings at {omega:.3g} rad/s, {n:.3g} substeps per sample "
            f"(at most {MAX_SUBSTEPS:g}): raise end_effector.mass or lower surface.stiffness or stop_stiffness"
        )
    return max(1, math.ceil(n))


def check_run(scenario: Scenario, duration: float, robot: Robot) -> int:
    """Refuse a run too big to be sensible before it starts; return its substeps per sample.

    A run records every sample (``RECORD_BYTES`` each): past :func:`record_budget`
    (a sixth of this machine's memory) it is refused with its size.  Its cost is about ``SUBSTEP_SECONDS`` per RK4
    substep: past ``MAX_PREDICTED_SECONDS`` it is refused with its predicted time.
    Both name the keys that change them.

    Parameters
    ----------
    scenario, duration, robot
        The case, its simulated time (s) and its robot.

    Examples
    --------
    >>> from spacemanip import Robot, Scenario
    >>> check_run(Scenario.paper(), 7.5, Robot())  # substeps per sample
    1
    >>> check_run(Scenario.paper(), 1e9, Robot())
    Traceback (most recent call last):
    ...
    ValueError: duration: 1e+09 s at rates.force_sensor = 1000 Hz records 3.05e+05 GiB (budget ...
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration: must be a finite number > 0 s, got {duration}")
    samples = duration * scenario.rates.force_sensor
    size = samples * RECORD_BYTES
    budget = record_budget()
    if size > budget:
        raise ValueError(
            f"duration: {duration:g} s at rates.force_sensor = {scenario.rates.force_sensor:g} Hz records "
            f"{size / 2**30:.3g} GiB (budget {budget / 2**30:.3g} GiB, a sixth of this machine's "
            f"{RECORD_SHARE * budget / 2**30:.3g} GiB of memory): shorten push_duration or duration"
        )
    n_sub = substeps_for(scenario, robot, 1.0 / scenario.rates.force_sensor)
    predicted = samples * n_sub * SUBSTEP_SECONDS
    if predicted > MAX_PREDICTED_SECONDS:
        raise ValueError(
            f"surface.stiffness: {n_sub} RK4 substeps per sample for {duration:g} s would take ~{predicted:.3g} s "
            f"(budget {MAX_PREDICTED_SECONDS:g} s): lower surface.stiffness or the stops' stop_stiffness, raise "
            "end_effector.mass, or shorten duration"
        )
    return n_sub


def simulate(
    scenario: Scenario | None = None,
    gains: Gains | str | None = None,
    controller: Controller | None = None,
    duration: float | None = None,
    robot: Robot | None = None,
    progress: bool = False,
    realtime: bool = False,
    substeps: int | None = None,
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
        Show a progress bar (tqdm) on a terminal.
    realtime
        Pace the compiled loop to the wall clock, one sensor sample per sensor period (the paper's Section 5
        simulator table; :func:`spacemanip.hil.realtime.run_realtime` adds the timing record).  The paper's
        controller only.
    substeps
        RK4 substeps per sensor sample in place of the stiffest mode's count (:func:`check_run`): a finer
        reference run, never a coarser one.

    Raises
    ------
    SimulationDiverged
        When the state becomes non-finite or leaves any physical range.

    Examples
    --------
    >>> from spacemanip import Scenario, simulate
    >>> result = simulate(Scenario.paper(), duration=1.0)  # 1 s: touched down, the push not done
    >>> result.metrics["touchdown_time"], result.metrics["verdict"]["overall"]
    (0.5, False)
    >>> [k for k, ok in result.verdict.items() if not ok]
    ['push_completed', 'overall']
    """
    scenario = scenario if scenario is not None else Scenario.paper()
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario: expected a Scenario (e.g. Scenario.paper()), got {type(scenario).__name__}")
    if isinstance(gains, str) or hasattr(gains, "__fspath__"):
        gains = load_gains(gains)
    if gains is not None and not isinstance(gains, Gains):
        raise TypeError(f"gains: expected Gains, a path to a gains TOML file or None, got {type(gains).__name__}")
    if controller is None:
        gains = gains if gains is not None else load_gains()
    elif not all(callable(getattr(controller, name, None)) for name in ("reset", "update")):
        raise TypeError(
            f"controller: expected an object with rate, reset(robot, scenario, q0) and update(t, m) "
            f"(spacemanip.control.Controller), got {type(controller).__name__}"
        )
    if robot is not None and not isinstance(robot, Robot):
        raise TypeError(f"robot: expected a Robot for the scenario's parameters or None, got {type(robot).__name__}")
    robot = robot if robot is not None else Robot(scenario.params)
    duration = scenario.duration if duration is None else _seconds(duration)
    n_sub = check_run(scenario, duration, robot)
    if realtime and controller is not None:
        raise ValueError("realtime: paces the paper's compiled controller only; a Python controller runs offline")
    if substeps is not None:
        if isinstance(substeps, bool) or not isinstance(substeps, int) or not n_sub <= substeps <= MAX_SUBSTEPS:
            raise ValueError(
                f"substeps: expected a whole number from the case's own {n_sub} to {MAX_SUBSTEPS:g}, got {substeps!r}"
            )
        n_sub = substeps
    return _simulate_compiled(scenario, gains, controller, duration, robot, progress, n_sub, realtime=bool(realtime))


def simulate_batch(
    scenarios: Sequence[Scenario],
    gains: Gains | str | Sequence[Gains] | None = None,
    duration: float | None = None,
    workers: int | None = None,
    errors: str = "raise",
    progress: bool = False,
) -> list[Result | SimulationDiverged]:
    """Run many scenarios with the paper's controller at once; one result per scenario, in the order given.

    Runs go :func:`~spacemanip.native.lanes` at a time through
    :func:`simulate_many` (SIMD lanes of the compiled period); ``ctypes``
    releases the GIL while C runs, so ``workers`` threads (one per core by
    default) run in parallel.  Robots are built once per thread and parameter set.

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
    progress
        Show a progress bar (tqdm) on a terminal.

    Examples
    --------
    >>> from spacemanip import Scenario, simulate_batch
    >>> runs = simulate_batch([Scenario.paper(**{"surface.stiffness": k}) for k in (1e3, 1e5)], duration=1.0)
    >>> [f"{r.scenario.surface.stiffness:g} N/m: {r.metrics['peak_force']:.2f} N" for r in runs]
    ['1000 N/m: 3.00 N', '100000 N/m: 2.91 N']
    """
    scenarios = _scenarios(scenarios)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers: must be a whole number >= 1 or None, got {workers!r}")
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
    width = lanes()

    def run(start: int):  # in a worker thread: mostly C, the GIL released
        robots = local.__dict__.setdefault("robots", {})
        group = range(start, min(start + width, len(scenarios)))
        return group, _run_many([scenarios[i] for i in group], [per_run[i] for i in group], robots, duration)

    pool = ThreadPoolExecutor(max_workers=workers or os.cpu_count() or 1)
    try:
        with progress_bar(len(scenarios), "runs", progress) as bar:
            out = []
            for group, ran in pool.map(run, range(0, len(scenarios), width)):
                # Each group's Results are made here, one thread at a time, while the workers run the next
                # groups' C: the Python part of a run is a third of it, and threads that share the GIL for it
                # run slower than one.
                for i, r in zip(group, _finish_many(*ran)):
                    if isinstance(r, SimulationDiverged) and errors == "raise":
                        raise SimulationDiverged(f"scenario {i}: {r}") from None
                    if isinstance(r, Exception) and not isinstance(r, SimulationDiverged):
                        raise r
                    out.append(r)
                bar.update(len(group))
            return out
    except KeyboardInterrupt:
        pool.shutdown(wait=False, cancel_futures=True)
        interrupt_all()  # the runs in the threads stop at their next sample
        raise
    finally:
        pool.shutdown(wait=True)


@dataclass(frozen=True)
class LoopInputs:
    """What the C driver needs of a case, in :class:`spacemanip.native.ClosedLoop`'s order.

    Parameters
    ----------
    p, surface, control, limits
        The robot's parameters, the surface's vector, the controller's (zeros for a caller's own controller), the
        actuators' limits.
    x0, fric0, cstate0
        The initial plant state ``[q, z, 0 (3)]``, contact state (nothing touching), paper controller state.
    n_samples, per_ctrl, n_sub, h_s
        Sensor samples, sensor samples per control sample, RK4 substeps per sample, the sensor period (s).
    """

    p: np.ndarray
    surface: np.ndarray
    control: np.ndarray
    limits: np.ndarray
    x0: np.ndarray
    fric0: np.ndarray
    cstate0: np.ndarray
    n_samples: int
    per_ctrl: int
    n_sub: int
    h_s: float

    def args(self) -> tuple:
        """The fields in order, uncopied: :class:`~spacemanip.native.ClosedLoop`'s positional arguments."""
        return tuple(getattr(self, f.name) for f in fields(self))


def loop_inputs(
    scenario: Scenario,
    robot: Robot,
    gains: Gains | None,
    duration: float | None = None,
    ctrl_rate: float | None = None,
    n_sub: int | None = None,
) -> LoopInputs:
    """The driver's inputs for ``scenario``: the one place they are assembled (simulation, plant, FMU, C case).

    Parameters
    ----------
    scenario, robot
        The case and its robot.
    gains
        The paper controller's gains (None: a caller's own controller, the ``control`` vector is zeros).
    duration
        Simulated time, s (the scenario's when None).
    ctrl_rate
        The controller's rate, Hz (the manipulator's when None).
    n_sub
        RK4 substeps per sample (:func:`substeps_for` when None).

    Examples
    --------
    >>> from spacemanip import Robot, Scenario, load_gains
    >>> case = loop_inputs(Scenario.paper(), Robot(), load_gains())
    >>> len(case.args()), case.x0.shape  # the driver's positional arguments; the state [q, z, impulse]
    (11, (22,))
    """
    q0, z0 = scenario.initial_state(robot)
    h_s = 1.0 / scenario.rates.force_sensor
    duration = scenario.duration if duration is None else duration
    return LoopInputs(
        p=robot.p,
        surface=surface_vector(scenario.surface, robot.params),
        control=control_vector(scenario, robot, gains) if gains is not None else np.zeros(size(CONTROL_LAYOUT)),
        limits=actuator_limits(robot.params),
        x0=np.concatenate([q0, z0, np.zeros(3)]),
        fric0=np.zeros(NFRIC),
        cstate0=initial_cstate(q0),  # the joints hold their initial position during the approach
        n_samples=math.floor(duration / h_s + 1e-9),
        per_ctrl=scenario.rates.samples_per(scenario.rates.manipulator if ctrl_rate is None else ctrl_rate),
        n_sub=substeps_for(scenario, robot, h_s) if n_sub is None else n_sub,
        h_s=h_s,
    )


def _simulate_compiled(
    scenario: Scenario,
    gains: Gains | None,
    controller: Controller | None,
    duration: float,
    robot: Robot,
    progress: bool,
    n_sub: int,
    realtime: bool = False,
) -> Result:
    q0 = scenario.initial_state(robot)[0]
    ctrl_rate = scenario.rates.manipulator
    if controller is not None:
        controller.reset(robot, scenario, q0)
        ctrl_rate = getattr(controller, "rate", ctrl_rate)
        scenario.rates.samples_per(ctrl_rate, "controller.rate")  # refused here, by name, before the C driver
        gains = getattr(controller, "gains", None)
    case = loop_inputs(scenario, robot, gains if controller is None else None, duration, ctrl_rate, n_sub)
    h_s, n_samples, inputs = case.h_s, case.n_samples, case.args()
    rigid = rigid_vector(robot, scenario.surface.restitution) if scenario.contact_model == "rigid" else None
    # A rigid foot on a slope across the arm chatters between flat and tipped, two events a sample: room for
    # that from the start (2.6 MB for a 32.5 s run), not a second run.
    max_events = INITIAL_EVENTS if rigid is None else max(INITIAL_EVENTS, 2 * n_samples + 64)
    with progress_bar(n_samples, "samples", progress) as bar:
        while True:
            loop = ClosedLoop(
                *inputs,
                external=controller is not None,
                aligned=robot.aligned_geometry,
                max_events=max_events,
                sensor=scenario.sensor,
                realtime=realtime,
                rigid=rigid,
            )
            py_events: list[Event] = []
            phases = list(PHASES)
            try:
                if controller is None:
                    loop.run()
                else:
                    phases = _drive(loop, controller, h_s, py_events, bar)
                break
            except DriverError as exc:
                if exc.code != EVENTS_FULL:
                    raise SimulationDiverged(str(exc)) from None
            # A stick/slip chatter filled the event log: run again with room for eight times as many.
            max_events *= 8
            if controller is not None:
                controller.reset(robot, scenario, q0)
        bar.update(n_samples - bar.n)
    return _result_of(loop, scenario, gains, robot, phases, py_events, realtime)


def _result_of(
    loop: ClosedLoop,
    scenario: Scenario,
    gains: Gains | None,
    robot: Robot,
    phases: list[str],
    py_events: list[Event],
    realtime: bool = False,
) -> Result:
    """The :class:`Result` of a finished run from its driver's records, with its metrics."""
    n_samples, h_s = loop.sim.n_samples, loop.sim.h_s
    events = events_from_log(loop.events, phases, loop.event_values if loop.rigid else None)
    events = sorted(events + py_events, key=lambda e: e.t)  # stable: at a tie the driver's come first
    x, fric = loop.rec_x, loop.rec_fric
    result = result_from_records(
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
        stop_peak=None if loop.rigid else np.array(loop.sim.stop_peak),  # rigid: the stops hold to the drift
    )
    if loop.rigid:
        result.final_contact_state = rigid_state(loop.sim)
    else:
        result.final_contact_state = _friction_state(np.array(loop.sim.fric), scenario)
    if realtime:
        result.timing = {"late": loop.rec_late, "compute": loop.rec_compute}
    from spacemanip.metrics import evaluate

    result.metrics = evaluate(result, robot)
    return result


def simulate_many(
    scenarios: Sequence[Scenario],
    gains: Sequence[Gains],
    robots: dict | None = None,
    duration: float | None = None,
) -> list[Result | Exception]:
    """Run scenarios with the paper's controller, those that can :func:`~spacemanip.native.lanes` at a time.

    The compiled loop runs over SIMD lanes for every compliant run with the
    aligned geometry and one control sample per sensor sample (the paper's
    case and its campaigns), runs with as many RK4 substeps per sample
    together; any other run is :func:`simulate`'s.  Trajectories are :func:`simulate`'s to rounding
    (1e-13 m here): the lanes compute the contact in every RK4 stage, where
    the scalar path skips it while the foot is clear (it is exactly zero).

    Parameters
    ----------
    scenarios
        The cases.
    gains
        One set per scenario.
    robots
        Robots by parameter set, to reuse and to add to; none kept when None.
    duration
        Simulated time of every run (each scenario's own when None).

    Returns
    -------
    list
        Per scenario its :class:`Result`, or the :class:`SimulationDiverged`, ``ValueError`` or
        ``TypeError`` it ended with (a run refused or diverged never stops the others).

    Examples
    --------
    >>> from spacemanip import Scenario, load_gains
    >>> runs = simulate_many([Scenario.paper(**{"surface.restitution": e}) for e in (0.2, 0.8)], [load_gains()] * 2,
    ...                      duration=1.0)
    >>> [type(r).__name__ for r in runs]
    ['Result', 'Result']
    """
    scenarios, gains = _scenarios(scenarios), list(gains)
    if len(gains) != len(scenarios):  # zip would leave the runs past the shorter list None, without a word
        raise ValueError(f"gains: {len(gains)} sets for {len(scenarios)} scenarios (one set per scenario)")
    for i, g in enumerate(gains):
        if not isinstance(g, Gains):
            raise TypeError(f"gains[{i}]: expected Gains (e.g. load_gains()), got {type(g).__name__}")
    return _finish_many(*_run_many(scenarios, gains, robots, duration))


def _run_many(scenarios, gains, robots, duration):
    """:func:`simulate_many`'s simulations: the lanes' runs finished in C, the others' whole (C and Python).

    A run whose event log fills (a stick/slip chatter) runs again in lanes with room for eight times as many.
    """
    from spacemanip.native import run_lanes

    robots = {} if robots is None else robots
    out: list[Result | Exception | None] = [None] * len(scenarios)
    cases: dict[int, tuple[LoopInputs, Robot]] = {}
    loops: dict[int, ClosedLoop] = {}
    max_events = INITIAL_EVENTS

    def loop_of(i: int, case: LoopInputs, robot: Robot) -> ClosedLoop:
        aligned = robot.aligned_geometry
        return ClosedLoop(
            *case.args(), external=False, aligned=aligned, max_events=max_events, sensor=scenarios[i].sensor
        )

    for i, (scenario, g) in enumerate(zip(scenarios, gains)):
        robot = robots.get(scenario.params) or robots.setdefault(scenario.params, Robot(scenario.params))
        try:
            run_for = scenario.duration if duration is None else _seconds(duration)
            n_sub = check_run(scenario, run_for, robot)
            if scenario.contact_model == "compliant":
                case = loop_inputs(scenario, robot, g, run_for, scenario.rates.manipulator, n_sub)
                loop = loop_of(i, case, robot)
                if loop.lane_ready:  # the one rule of what runs in lanes
                    cases[i], loops[i] = (case, robot), loop
                    continue
            out[i] = simulate(scenario, g, duration=duration, robot=robot)
        except (SimulationDiverged, ValueError, TypeError) as exc:
            out[i] = exc
    finished = []
    while cases:
        again = {}
        for i, outcome in zip(loops, run_lanes(list(loops.values()))):
            if isinstance(outcome, DriverError) and outcome.code == EVENTS_FULL:
                again[i] = cases[i]
            else:
                finished.append((i, loops[i], cases[i][1], outcome))
        cases, max_events = again, 8 * max_events
        loops = {i: loop_of(i, case, robot) for i, (case, robot) in cases.items()}
    return scenarios, gains, out, finished


def _finish_many(scenarios, gains, out, finished) -> list[Result | Exception]:
    """:func:`simulate_many`'s results from :func:`_run_many`'s records (Python only)."""
    for i, loop, robot, outcome in finished:
        if isinstance(outcome, KeyboardInterrupt):
            raise KeyboardInterrupt
        if isinstance(outcome, DriverError):
            out[i] = SimulationDiverged(str(outcome))
        else:
            out[i] = _result_of(loop, scenarios[i], gains[i], robot, list(PHASES), [])
    return out


def _scenarios(scenarios) -> list[Scenario]:
    """``scenarios`` as a list, each a :class:`Scenario` (a TypeError naming the first that is not)."""
    out = list(scenarios)
    for i, s in enumerate(out):
        if not isinstance(s, Scenario):
            raise TypeError(f"scenarios[{i}]: expected a Scenario (e.g. Scenario.paper()), got {type(s).__name__}")
    return out


def _seconds(duration) -> float:
    """A duration given as a number of seconds (a string or a boolean is not one)."""
    if isinstance(duration, (bool, np.bool_)) or not isinstance(duration, (int, float, np.integer, np.floating)):
        raise TypeError(f"duration: expected a number of seconds, got {type(duration).__name__} {duration!r}")
    try:
        return float(duration)
    except OverflowError:
        return math.inf  # refused by check_run as not finite


def _friction_state(f: np.ndarray, scenario: Scenario) -> FrictionState:
    """The driver's ``fric`` vector as a :class:`FrictionState` (anchors back in inertial points)."""
    n, s = N_RIM, scenario.surface
    along = f[FRIC["anchor"] : FRIC["anchor"] + 2 * n].reshape(n, 2)
    anchors = (s.origin @ s.normal) * s.normal + along[:, :1] * s.fall_line + along[:, 1:] * s.lateral
    T, S, L = FRIC["touching"], FRIC["slipping"], FRIC["slid"]
    return FrictionState(anchors, f[T : T + n] > 0.5, f[S : S + n] > 0.5, f[L : L + n].copy())


def _drive(loop: ClosedLoop, controller: Controller, h_s: float, events: list, bar) -> list[str]:
    """The per-sample path: the driver stops at each control sample and ``controller`` answers.

    Returns the phase labels by the codes the driver recorded (the paper's, then any new ones the controller used).
    """
    phases = list(PHASES)
    phase = phases[0]
    code = 0
    x = np.ctypeslib.as_array(loop.sim.x)
    average = np.ctypeslib.as_array(loop.sim.average)
    rc = loop.run()
    while rc == NEED_COMMAND:
        k = loop.sim.k
        t = k * h_s
        m = Measurement(t, x[Q_BLOCK].copy(), x[Z_BLOCK].copy(), average[:3].copy(), average[3:].copy())
        cmd = controller_command(controller, t, m)
        events.extend(Event(t, kind, detail) for kind, detail in cmd.events)
        if k == 0 and cmd.phase != phase:  # the controller's own first label names the start
            phases = [cmd.phase, *(p for p in phases if p != cmd.phase)]
            phase = cmd.phase
        elif cmd.phase != phase:
            events.append(Event(t, "phase", f"{phase} → {cmd.phase}"))
            phase = cmd.phase
            if phase not in phases:
                phases.append(phase)
            code = phases.index(phase)
        bar.update(k - bar.n)
        rc = loop.resume(np.asarray(cmd.u, dtype=float), code)
    return phases
