"""What a run needs, checked and assembled once: the case, its initial state, its size and time, the driver's inputs.

:func:`prepare` takes a scenario, gains, a duration and a robot as a user gives them, checks each (a one-line
error naming the field), computes the initial state (:meth:`Scenario.initial_state`), refuses a run too big to
be sensible (:func:`check_run`: its records against this machine's memory, its RK4 substeps against an hour) and
returns a :class:`Case`; :func:`plant_case` does the same for the plant alone, stepped by its caller (no horizon
to size).  Every consumer takes the case from here: :func:`spacemanip.simulate` and its lanes, the real-time
runner, the UDP plant, the plant library and the FMU's start values, the C example's case file; the C driver's
positional inputs are :meth:`Case.inputs`, assembled by :func:`loop_inputs` and nowhere else.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

import spacemanip.config.schema as schema
from spacemanip.config.checked import checked_gains, checked_scenario
from spacemanip.config.gains import check_travel_margins
from spacemanip.config.robot import Robot
from spacemanip.config.scenario import Scenario
from spacemanip.model.contact import surface_vector
from spacemanip.model.layout import CONTROL_LAYOUT, NFRIC, Variant, size
from spacemanip.model.machine import RECORD_SHARE, measured, record_budget
from spacemanip.run.control import Gains, actuator_limits, control_vector, initial_cstate, load_gains
from spacemanip.run.native import RECORD_BYTES, Driver

__all__ = [
    "Case",
    "LoopInputs",
    "check_prepared",
    "check_run",
    "loop_inputs",
    "plant_case",
    "prepare",
    "record_budget",
    "substep_seconds",
    "substeps_for",
]

MAX_PREDICTED_SECONDS = 3600.0  # a run predicted to take longer than an hour is refused
MAX_SUBSTEPS = 1e6  # per sample: past it the step count itself overflows any sensible budget


def substep_seconds() -> float:
    """Seconds one RK4 substep of the compiled loop takes here: 1 s of the paper's case at 8 a sample, best of 5.

    Measured once per library and machine, then cached (:func:`spacemanip.model.machine.measured`).

    Examples
    --------
    >>> 1e-8 < substep_seconds() < 1e-3
    True
    """
    return measured("substep_seconds", _time_substeps)


def _time_substeps() -> float:
    robot, seconds = Robot(), []  # the best of 5: another process's load is not the machine's speed
    case = loop_inputs(Scenario.paper(), robot, load_gains(), duration=1.0, n_sub=8)
    for loop in [Driver(*case.args(), external=False, aligned=robot.aligned_geometry) for _ in range(5)]:
        start = time.perf_counter()
        loop.run()
        seconds.append(time.perf_counter() - start)
    return min(seconds) / (case.n_samples * case.n_sub)


def substeps_for(scenario: Scenario, robot: Robot, period: float, q0: np.ndarray | None = None) -> int:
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
    q0
        The initial coordinates (``scenario.initial_state(robot)``'s when None).

    Examples
    --------
    >>> from spacemanip import Robot, Scenario
    >>> substeps_for(Scenario.paper(), Robot(), 1e-3)  # the paper's ground, 1e4 N/m, at 1 kHz
    1
    >>> substeps_for(Scenario.from_settings(**{"surface.stiffness": 1e6}), Robot(), 1e-3)  # rock
    8
    """
    k = max(scenario.surface.stiffness, scenario.surface.tangential_stiffness)
    omega = math.sqrt(k / robot.params.end_effector.mass)
    q0 = scenario.initial_state(robot)[0] if q0 is None else q0
    inverse_inertia = np.diag(np.linalg.inv(robot.mass_matrix(q0)))
    for _, section, _, _, iz in robot.variant.joint_stops:
        stiffness = getattr(robot.params, section).stop_stiffness
        omega = max(omega, math.sqrt(stiffness * inverse_inertia[iz]))
    n = period * 1.5 * omega / 0.3
    if not n <= MAX_SUBSTEPS:
        raise ValueError(
            f"end_effector.mass: the stiffest mode rings at {omega:.3g} rad/s, {n:.3g} substeps per sample "
            f"(at most {MAX_SUBSTEPS:g}): raise end_effector.mass or lower surface.stiffness or stop_stiffness"
        )
    return max(1, math.ceil(n))


def check_run(scenario: Scenario, duration: float, robot: Robot, q0: np.ndarray | None = None) -> int:
    """Refuse a run too big to be sensible before it starts; return its substeps per sample.

    A run records every sample (``RECORD_BYTES`` each): past :func:`record_budget`
    (a sixth of this machine's memory) it is refused with its size.  Its cost is :func:`substep_seconds` (this
    machine's) per RK4 substep: past ``MAX_PREDICTED_SECONDS`` it is refused with its predicted time.
    Both name the keys that change them.

    Parameters
    ----------
    scenario, duration, robot
        The case, its simulated time (s) and its robot.
    q0
        The initial coordinates (computed when None).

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
    n_sub = substeps_for(scenario, robot, 1.0 / scenario.rates.force_sensor, q0)
    cost = substep_seconds()
    predicted = samples * n_sub * cost
    if predicted > MAX_PREDICTED_SECONDS:
        raise ValueError(
            f"surface.stiffness: {n_sub} RK4 substeps per sample for {duration:g} s would take ~{predicted:.3g} s "
            f"at {cost * 1e6:.2g} µs a substep, measured on this machine (budget {MAX_PREDICTED_SECONDS:g} s): "
            "lower surface.stiffness or the stops' stop_stiffness, raise end_effector.mass, or shorten duration"
        )
    return n_sub


@dataclass(frozen=True)
class LoopInputs:
    """What the C driver needs of a case, in :class:`spacemanip.run.native.Driver`'s order.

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
        """The fields in order, uncopied: :class:`~spacemanip.run.native.Driver`'s positional arguments."""
        return tuple(getattr(self, f.name) for f in fields(self))


def _drivers_state(v: Variant, q0: np.ndarray, z0: np.ndarray) -> np.ndarray:
    """The drivers' state ``x`` = [q, z, impulse] at the start (the manifest's layout), no impulse yet."""
    x = np.zeros(v.nx)
    x[v.q_block], x[v.z_block] = q0, z0
    return x


def loop_inputs(
    scenario: Scenario,
    robot: Robot,
    gains: Gains | None,
    duration: float | None = None,
    ctrl_rate: float | None = None,
    n_sub: int | None = None,
    initial: tuple[np.ndarray, np.ndarray] | None = None,
) -> LoopInputs:
    """The driver's inputs for ``scenario``: the one place they are assembled (:meth:`Case.inputs` calls it).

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
    initial
        The initial ``(q, z)`` (``scenario.initial_state(robot)`` when None).

    Examples
    --------
    >>> from spacemanip import Robot, Scenario, load_gains
    >>> inputs = loop_inputs(Scenario.paper(), Robot(), load_gains())
    >>> len(inputs.args()), inputs.x0.shape  # the driver's positional arguments; the state [q, z, impulse]
    (11, (22,))
    """
    q0, z0 = scenario.initial_state(robot) if initial is None else initial
    h_s = 1.0 / scenario.rates.force_sensor
    duration = scenario.duration if duration is None else duration
    return LoopInputs(
        p=robot.p,
        surface=surface_vector(scenario.surface, robot.params),
        control=control_vector(scenario, robot, gains) if gains is not None else np.zeros(size(CONTROL_LAYOUT)),
        limits=actuator_limits(robot.params),
        x0=_drivers_state(robot.variant, q0, z0),
        fric0=np.zeros(NFRIC),
        cstate0=initial_cstate(q0, robot.variant),  # the joints hold their initial position during the approach
        n_samples=math.floor(duration / h_s + 1e-9),
        per_ctrl=scenario.rates.samples_per(scenario.rates.manipulator if ctrl_rate is None else ctrl_rate),
        n_sub=substeps_for(scenario, robot, h_s, q0) if n_sub is None else n_sub,
        h_s=h_s,
    )


@dataclass(frozen=True)
class Case:
    """A run, checked and assembled: what every consumer of a case takes (:func:`prepare`, :func:`plant_case`).

    Parameters
    ----------
    scenario, robot
        The scenario and its robot.
    gains
        The gains that run: the paper controller's, or a caller's controller's own (``controller.gains``, or None).
    duration
        Simulated time, s (0 for a plant stepped by its caller).
    n_sub
        RK4 substeps per sensor sample.
    q0, z0
        The initial state (computed once, here).
    ctrl_rate
        The controller's rate, Hz.
    external
        A caller's controller closes the loop (the driver's ``control`` vector is zeros).
    """

    scenario: Scenario
    robot: Robot
    gains: Gains | None
    duration: float
    n_sub: int
    q0: np.ndarray
    z0: np.ndarray
    ctrl_rate: float
    external: bool = False

    @property
    def h_s(self) -> float:
        """The sensor period, s."""
        return 1.0 / self.scenario.rates.force_sensor

    @property
    def n_samples(self) -> int:
        """Sensor samples of the run (each recorded, with the one at t = 0 besides)."""
        return math.floor(self.duration / self.h_s + 1e-9)

    def inputs(self, stepped: bool = False) -> LoopInputs:
        """The C driver's inputs; ``stepped``: for the plant alone, no horizon, a caller's command every sample.

        Parameters
        ----------
        stepped
            The plant API's (:func:`spacemanip.hil.plant.plant`, the FMU): no samples to run, one per command.
        """
        inputs = loop_inputs(
            self.scenario,
            self.robot,
            None if self.external or stepped else self.gains,
            self.duration,
            self.ctrl_rate,
            self.n_sub,
            (self.q0, self.z0),
        )
        return replace(inputs, n_samples=0, per_ctrl=1) if stepped else inputs

    def driven_by(self, controller: Any) -> Case:
        """This case closed by a caller's ``controller`` (already reset): its rate checked, its gains (if any) kept.

        Parameters
        ----------
        controller
            A :class:`spacemanip.run.control.Controller`.
        """
        rate = getattr(controller, "rate", self.scenario.rates.manipulator)
        self.scenario.rates.samples_per(rate, "controller.rate")  # refused here, by name, before the C driver
        driven = replace(self, gains=getattr(controller, "gains", None), ctrl_rate=rate, external=True)
        return schema.mark_checked(driven) if schema.is_checked(self) else driven


def prepare(
    scenario: Scenario | None = None,
    gains: Gains | str | None = None,
    duration: float | None = None,
    robot: Robot | None = None,
    substeps: int | None = None,
) -> Case:
    """A whole run checked and assembled once: the inputs' types, the initial state, its size and time.

    Parameters
    ----------
    scenario
        The case to run (``Scenario.paper()`` when None).
    gains
        The paper controller's gains, or a path to a gains TOML file, in place of the scenario's own
        (:attr:`Scenario.gains`, which fly when None).  The case's scenario carries the gains that run.
    duration
        Simulated time, s (``scenario.duration`` when None).
    robot
        A :class:`Robot` for ``scenario.params`` to reuse (built when None).
    substeps
        RK4 substeps per sensor sample in place of the stiffest mode's count (:func:`check_run`): a finer
        reference run, never a coarser one.

    Raises
    ------
    TypeError, ValueError
        An input of the wrong kind, or a run refused by :func:`check_run`; in one line naming the field.

    Examples
    --------
    >>> case = prepare(duration=1.0)  # the paper's case, its default gains
    >>> case.n_samples, case.n_sub, case.inputs().x0.shape
    (1000, 1, (22,))
    """
    scenario = _scenario(scenario)
    if isinstance(gains, str) or hasattr(gains, "__fspath__"):
        gains = load_gains(gains)
    if gains is not None and not isinstance(gains, Gains):
        raise TypeError(f"gains: expected Gains, a path to a gains TOML file or None, got {type(gains).__name__}")
    robot = _robot(scenario, robot)
    duration = scenario.duration if duration is None else _seconds(duration)
    q0, z0 = scenario.initial_state(robot)
    n_sub = check_run(scenario, duration, robot, q0)
    if substeps is not None:
        if isinstance(substeps, bool) or not isinstance(substeps, int) or not n_sub <= substeps <= MAX_SUBSTEPS:
            raise ValueError(
                f"substeps: expected a whole number from the case's own {n_sub} to {MAX_SUBSTEPS:g}, got {substeps!r}"
            )
        n_sub = substeps
    if gains is None:
        gains = scenario.gains
    else:
        gains = checked_gains(gains)
        if gains != scenario.gains or gains.source != scenario.gains.source:
            # one configuration: the scenario names the gains it flies (both checked: the result is too)
            scenario = schema.mark_checked(replace(scenario, gains=gains))
    check_travel_margins(gains, scenario.params)
    return schema.mark_checked(Case(scenario, robot, gains, duration, n_sub, q0, z0, scenario.rates.manipulator))


def plant_case(scenario: Scenario | None = None, robot: Robot | None = None) -> Case:
    """The plant alone, stepped period by period by its caller (a test bench, an FMU's master): no horizon.

    Parameters
    ----------
    scenario
        The case (``Scenario.paper()`` when None).
    robot
        Its robot (built from ``scenario.params`` when None).

    Examples
    --------
    >>> case = plant_case()
    >>> case.inputs(stepped=True).n_samples, case.external
    (0, True)
    """
    scenario = _scenario(scenario)
    robot = _robot(scenario, robot)
    q0, z0 = scenario.initial_state(robot)
    n_sub = substeps_for(scenario, robot, 1.0 / scenario.rates.force_sensor, q0)
    case = Case(scenario, robot, None, 0.0, n_sub, q0, z0, scenario.rates.force_sensor, external=True)
    return schema.mark_checked(case)


def check_prepared(case: Case, name: str = "scenario") -> Case:
    """``case`` itself, if :func:`prepare` or :func:`plant_case` made it (else a ``ValueError``: a Case that
    ``dataclasses.replace`` or a caller built was never checked).

    Parameters
    ----------
    case
        The case handed to a run.
    name
        How a refusal names it.
    """
    if not schema.is_checked(case):
        raise ValueError(f"{name}: a Case not made by prepare() (replaced or built by hand): give its parts to it")
    return case


def _scenario(scenario) -> Scenario:
    scenario = scenario if scenario is not None else Scenario.paper()
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario: expected a Scenario (e.g. Scenario.paper()), got {type(scenario).__name__}")
    return checked_scenario(scenario)


def _robot(scenario: Scenario, robot) -> Robot:
    if robot is not None and not isinstance(robot, Robot):
        raise TypeError(f"robot: expected a Robot for the scenario's parameters or None, got {type(robot).__name__}")
    if robot is not None and robot.params != scenario.params:
        raise ValueError("robot: built for other parameters than the scenario's (Robot(scenario.params))")
    return robot if robot is not None else Robot(scenario.params)


def _seconds(duration) -> float:
    """A duration given as a number of seconds (a string or a boolean is not one)."""
    if isinstance(duration, (bool, np.bool_)) or not isinstance(duration, (int, float, np.integer, np.floating)):
        raise TypeError(f"duration: expected a number of seconds, got {type(duration).__name__} {duration!r}")
    try:
        return float(duration)
    except OverflowError:
        return math.inf  # refused by check_run as not finite
