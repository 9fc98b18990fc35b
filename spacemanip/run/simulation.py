"""Closed-loop simulation of Section 4: running a prepared case through the compiled loop.

:func:`simulate` runs one :class:`~spacemanip.run.case.Case` (checked and assembled once by
:func:`spacemanip.run.case.prepare`) in the compiled loop: the compliant contact's generated functions driven by
``spacemanip/run/native/compliant_loop.c``, or the rigid model's by ``rigid_loop.c``
(:mod:`spacemanip.run.rigid_contact`);
paced to the wall clock with ``realtime``, or closed by a Python controller at each of its samples.
:func:`simulate_many` runs many compliant cases in SIMD lanes of the compiled period, and :func:`simulate_batch`
those groups on threads.  In the compliant loop the plant is integrated with fixed-step RK4 substeps inside each
force-sensor period, the controller's command held between its samples (zero-order hold); touchdown and lift-off
are located inside their substep (bisection to 2⁻²⁴ of it).  The driver's records become a :class:`Result`
through :func:`spacemanip.outcome.results.result_from_records`, as every other run's do.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from spacemanip.config.robot import Robot
from spacemanip.config.scenario import Scenario
from spacemanip.errors import Event, SimulationDiverged
from spacemanip.model.contact import friction_state_of
from spacemanip.model.layout import PHASES
from spacemanip.outcome.metrics import evaluate
from spacemanip.outcome.records import Judged, run_records
from spacemanip.outcome.results import Result, result_from_records
from spacemanip.run.case import Case, check_prepared, prepare
from spacemanip.run.control import Controller, Gains, Measurement, controller_command, load_gains
from spacemanip.run.events import events_from_log
from spacemanip.run.native import EVENTS_FULL, NEED_COMMAND, Driver, DriverError, interrupt_all, lanes, run_lanes
from spacemanip.run.progress import progress_bar
from spacemanip.run.rigid_contact import rigid_state, rigid_vector

__all__ = ["Result", "SimulationDiverged", "simulate", "simulate_batch", "simulate_many"]

INITIAL_EVENTS = 4096  # room in the compiled loop's event log; a run that fills it runs again with more


def simulate(
    scenario: Scenario | Case | None = None,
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
    (Eqs. 8, 9, 12, 13) driven by ``spacemanip/run/native/compliant_loop.c``.  A
    Python ``controller`` is called at each of its samples from the same
    driver, so both give the same trajectory (to rounding) for the same laws.

    Parameters
    ----------
    scenario
        The case to run (``Scenario.paper()`` when None), or a :class:`~spacemanip.run.case.Case` already prepared
        (:func:`spacemanip.run.case.prepare`: its gains, duration, robot and substeps; none of them given again here).
    gains
        Gains of the paper's controller, or a path to a gains TOML file, in place of the scenario's own
        (:attr:`Scenario.gains`: ``Scenario.flight()`` flies its own, a scenario that names none
        ``data/gains.toml``'s).  Ignored when ``controller`` is given.
    controller
        Any object following :class:`spacemanip.run.control.Controller`.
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
        RK4 substeps per sensor sample in place of the stiffest mode's count (:func:`spacemanip.run.case.check_run`):
        a finer reference run, never a coarser one.

    Raises
    ------
    SimulationDiverged
        When the state becomes non-finite or leaves any physical range.

    Examples
    --------
    >>> from spacemanip import Scenario, simulate
    >>> result = simulate(Scenario.paper(), duration=1.0)  # 1 s: touched down, the push not done
    >>> result.metrics["touchdown_time"], result.verdict.passed
    (0.5, False)
    >>> result.verdict.failed
    ['push_completed']
    """
    if controller is not None and not all(callable(getattr(controller, name, None)) for name in ("reset", "update")):
        raise TypeError(
            f"controller: expected an object with rate, reset(robot, scenario, q0) and update(t, m) "
            f"(spacemanip.run.control.Controller), got {type(controller).__name__}"
        )
    if isinstance(scenario, Case):
        given = [
            n
            for n, v in (("gains", gains), ("duration", duration), ("robot", robot), ("substeps", substeps))
            if v is not None
        ]
        if given:
            raise TypeError(f"{', '.join(given)}: a prepared Case carries its own; give them to prepare()")
        case = check_prepared(scenario)
    else:
        case = prepare(scenario, gains, duration, robot, substeps)
    if realtime and controller is not None:
        raise ValueError("realtime: paces the paper's compiled controller only; a Python controller runs offline")
    if controller is not None:
        controller.reset(case.robot, case.scenario, case.q0)
        case = case.driven_by(controller)
    with progress_bar(case.n_samples, "samples", progress) as bar:
        return _run(case, controller, bar, bool(realtime))


def _run(case: Case, controller: Controller | None, bar, realtime: bool) -> Result:
    """One case through the driver: the paper's controller in C, or ``controller`` (reset) answering at its samples."""
    inputs = case.inputs().args()
    robot, scenario = case.robot, case.scenario
    rigid = rigid_vector(robot, scenario.surface.restitution) if scenario.contact_model == "rigid" else None
    # A rigid foot on a slope across the arm chatters between flat and tipped, two events a sample: room for
    # that from the start (2.6 MB for a 32.5 s run), not a second run.
    max_events = INITIAL_EVENTS if rigid is None else max(INITIAL_EVENTS, 2 * case.n_samples + 64)
    while True:
        loop = Driver(
            *inputs,
            external=controller is not None,
            aligned=robot.aligned_geometry,
            max_events=max_events,
            sensor=scenario.sensor,
            realtime=realtime,
            rigid=rigid,
            variant=robot.variant,
        )
        py_events: list[Event] = []
        phases = list(PHASES)
        try:
            if controller is None:
                loop.run()
            else:
                phases = _drive(loop, controller, case.h_s, py_events, bar)
            break
        except DriverError as exc:
            if exc.code != EVENTS_FULL:
                raise SimulationDiverged(str(exc)) from None
        # A stick/slip chatter filled the event log: run again with room for eight times as many.
        max_events *= 8
        if controller is not None:
            controller.reset(robot, scenario, case.q0)
    bar.update(case.n_samples - bar.n)
    return _result_of(loop, case, phases, py_events, realtime)


def _result_of(loop: Driver, case: Case, phases: list[str], py_events: list[Event], realtime: bool) -> Result:
    """The :class:`Result` of a finished run: its driver's records, decoded, to the one builder."""
    sim, surface = loop.sim, case.scenario.surface
    events = events_from_log(loop.events, phases, loop.event_values if loop.rigid else None)
    return result_from_records(
        case.scenario,
        case.gains,
        case.robot,
        **_records(loop),
        u=loop.rec_u,
        phase=np.array(phases),  # by the codes the driver recorded: the per-sample labels built when read
        phase_codes=loop.rec_flags[:, 1],
        events=events + py_events,  # the driver's first: at a tie they stay first
        final_contact_state=rigid_state(sim) if loop.rigid else friction_state_of(np.array(sim.fric), surface),
        timing={"late": loop.rec_late, "compute": loop.rec_compute} if realtime else None,
    )


def _judged_of(loop: Driver, case: Case) -> Judged:
    """A finished lane run's metrics and verdict, no :class:`Result` made: the same records measured the same way
    (:func:`spacemanip.outcome.records.run_records`) as :func:`_result_of`'s Result is."""
    events = events_from_log(loop.events, list(PHASES), None)
    records = run_records(
        case.scenario, case.robot, **_records(loop), phase=_LABELS, phase_codes=loop.rec_flags[:, 1], events=events
    )
    return Judged(case.scenario, *evaluate(records, case.robot))


_LABELS = np.array(PHASES)  # the compiled controller's phase labels, by the code it records


def _records(loop: Driver) -> dict:
    """A finished driver's per-sample records and reductions, as :func:`spacemanip.outcome.records.run_records` takes
    them."""
    sim = loop.sim
    return {
        "x": loop.rec_x,
        "saturated": loop.rec_flags[:, 0].astype(bool),
        "contact_force": loop.rec_force,
        "fric": loop.rec_fric,
        "peak": sim.peak,
        "foot": loop.rec_foot,
        "stop_peak": None if loop.rigid else np.array(sim.stop_peak),  # rigid: the stops hold to the drift
        "depth_peak": None if loop.rigid else sim.depth_peak,  # the rigid driver's rim has its own modes
    }


def simulate_batch(
    scenarios: Sequence[Scenario],
    gains: Gains | str | Sequence[Gains] | None = None,
    duration: float | None = None,
    workers: int | None = None,
    errors: str = "raise",
    progress: bool = False,
) -> list[Result | SimulationDiverged]:
    """Run many scenarios with the paper's controller at once; one result per scenario, in the order given.

    Runs go :func:`~spacemanip.run.native.lanes` at a time through
    :func:`simulate_many` (SIMD lanes of the compiled period); ``ctypes``
    releases the GIL while C runs, so ``workers`` threads (one per core by
    default) run in parallel.  Robots are built once per thread and parameter set.

    Parameters
    ----------
    scenarios
        The cases (e.g. ``[Scenario.from_settings(**{"surface.stiffness": k}) for k in ks]``).
    gains
        One set for all, a path to a gains file, or one set per scenario (None: each scenario's own,
        :attr:`Scenario.gains`).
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
    >>> runs = simulate_batch([Scenario.from_settings(**{"surface.stiffness": k}) for k in (1e3, 1e5)], duration=1.0)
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
    elif gains is None:
        per_run = [s.gains for s in scenarios]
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


def simulate_many(
    scenarios: Sequence[Scenario | Case],
    gains: Sequence[Gains],
    robots: dict | None = None,
    duration: float | None = None,
    series: bool = True,
) -> list[Result | Judged | Exception]:
    """Run scenarios with the paper's controller, those that can :func:`~spacemanip.run.native.lanes` at a time.

    The compiled loop runs over SIMD lanes for every compliant run with the
    aligned geometry and one control sample per sensor sample (the paper's
    case and its campaigns), runs of nearly as many RK4 substeps per sample
    together; any other run is :func:`simulate`'s.  Trajectories are :func:`simulate`'s to rounding
    (1e-13 m here): the lanes compute the contact in every RK4 stage, where
    the scalar path skips it while the foot is clear (it is exactly zero).

    Parameters
    ----------
    scenarios
        The cases: scenarios, or cases prepared already (:func:`spacemanip.run.case.prepare`, as a campaign's runner
        does to place them in lanes: their duration and robot are their own).
    gains
        One set per scenario (a prepared case's must be its own).
    robots
        Robots by parameter set, to reuse and to add to; none kept when None.
    duration
        Simulated time of every run (each scenario's own when None).
    series
        False: a run in lanes gives its metrics and verdict only (a :class:`~spacemanip.outcome.records.Judged`, what a
        campaign's row needs: the same numbers, without the cost of its time series); the others' are Results.

    Returns
    -------
    list
        Per scenario its :class:`Result` (or :class:`~spacemanip.outcome.records.Judged`), or the
        :class:`SimulationDiverged`, ``ValueError`` or ``TypeError`` it ended with (a run refused or diverged
        never stops the others).

    Examples
    --------
    >>> from spacemanip import Scenario, load_gains
    >>> cases = [Scenario.from_settings(**{"surface.restitution": e}) for e in (0.2, 0.8)]
    >>> runs = simulate_many(cases, [load_gains()] * 2, duration=1.0)
    >>> [type(r).__name__ for r in runs]
    ['Result', 'Result']
    """
    scenarios, gains = _scenarios(scenarios, cases=True), list(gains)
    if len(gains) != len(scenarios):  # zip would leave the runs past the shorter list None, without a word
        raise ValueError(f"gains: {len(gains)} sets for {len(scenarios)} scenarios (one set per scenario)")
    for i, g in enumerate(gains):
        if not isinstance(g, Gains):
            raise TypeError(f"gains[{i}]: expected Gains (e.g. load_gains()), got {type(g).__name__}")
        if isinstance(scenarios[i], Case) and scenarios[i].gains != g:
            raise ValueError(f"gains[{i}]: scenarios[{i}] is a Case prepared with other gains (give it its own)")
    return _finish_many(*_run_many(scenarios, gains, robots, duration), series=series)


def _run_many(scenarios, gains, robots, duration):
    """:func:`simulate_many`'s simulations: the lanes' runs finished in C, the others' whole (C and Python).

    A run whose event log fills (a stick/slip chatter) runs again in lanes with room for eight times as many.
    """
    robots = {} if robots is None else robots
    out: list[Result | Exception | None] = [None] * len(scenarios)
    cases: dict[int, Case] = {}
    loops: dict[int, Driver] = {}
    max_events = INITIAL_EVENTS

    def loop_of(case: Case) -> Driver:
        aligned = case.robot.aligned_geometry
        inputs = case.inputs().args()
        sensor, variant = case.scenario.sensor, case.robot.variant
        return Driver(*inputs, external=False, aligned=aligned, max_events=max_events, sensor=sensor, variant=variant)

    for i, (scenario, g) in enumerate(zip(scenarios, gains)):
        try:
            if isinstance(scenario, Case):  # checked and assembled once, by the caller
                check_prepared(scenario, f"scenarios[{i}]")
                case, scenario = scenario, scenario.scenario
            else:
                robot = robots.get(scenario.params) or robots.setdefault(scenario.params, Robot(scenario.params))
                case = prepare(scenario, g, duration, robot)
            if scenario.contact_model == "compliant":
                loop = loop_of(case)
                if loop.lane_ready:  # the one rule of what runs in lanes
                    cases[i], loops[i] = case, loop
                    continue
            out[i] = simulate(case)
        except (SimulationDiverged, ValueError, TypeError) as exc:
            out[i] = exc
    finished = []
    while cases:
        again = {}
        for i, outcome in zip(loops, run_lanes(list(loops.values()))):
            if isinstance(outcome, DriverError) and outcome.code == EVENTS_FULL:
                again[i] = cases[i]
            else:
                finished.append((i, loops[i], cases[i], outcome))
        cases, max_events = again, 8 * max_events
        loops = {i: loop_of(case) for i, case in cases.items()}
    return out, finished


def _finish_many(out, finished, series: bool = True) -> list[Result | Judged | Exception]:
    """:func:`simulate_many`'s results from :func:`_run_many`'s records (Python only); ``series`` False: Judged."""
    for i, loop, case, outcome in finished:
        if isinstance(outcome, KeyboardInterrupt):
            raise KeyboardInterrupt
        if isinstance(outcome, DriverError):
            out[i] = SimulationDiverged(str(outcome))
        else:
            out[i] = _result_of(loop, case, list(PHASES), [], False) if series else _judged_of(loop, case)
    return out


def _scenarios(scenarios, cases: bool = False) -> list:
    """``scenarios`` as a list, each a :class:`Scenario` (or a :class:`Case` with ``cases``; a TypeError naming
    the first that is not)."""
    out = list(scenarios)
    for i, s in enumerate(out):
        if not isinstance(s, Scenario) and not (cases and isinstance(s, Case)):
            raise TypeError(f"scenarios[{i}]: expected a Scenario (e.g. Scenario.paper()), got {type(s).__name__}")
    return out


def _drive(loop: Driver, controller: Controller, h_s: float, events: list, bar) -> list[str]:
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
        q, z = x[loop.variant.q_block].copy(), x[loop.variant.z_block].copy()
        m = Measurement(t, q, z, average[:3].copy(), average[3:].copy())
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
