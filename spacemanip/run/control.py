"""The hierarchical controller of Section 3 (Fig. 2), and the protocol any controller follows.

Force control of the manipulator (Eqs. 8–9) at the manipulator rate, attitude
control of the main body (Eq. 12) at the attitude rate, both fed by the force
sensor; a phase logic switches from position holding to force control at
touchdown and back at release.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from functools import lru_cache
from typing import Any, Protocol

import numpy as np

from spacemanip.config.gains import Gains, check_travel_margins, load_gains
from spacemanip.config.robot import Robot
from spacemanip.errors import SimulationDiverged, travel_event
from spacemanip.model.layout import (
    CONTROL_LAYOUT,
    CSTATE,
    CSTATE_LAYOUT,
    EXHAUSTED,
    LOOP_LAYOUT,
    LOOP_VARIANT,
    PHASES,
    Variant,
    size,
)

__all__ = [
    "Command",
    "Controller",
    "ForceHoldController",
    "Measurement",
    "PaperController",
    "actuator_limits",
    "control_vector",
    "controller_command",
    "initial_cstate",
    "paper_controller",
    "release_travel",
]


@dataclass(frozen=True)
class Measurement:
    """What the controller sees at a sample time.

    ``q`` and ``z`` come from the joint encoders and the attitude and position
    sensors (taken as perfect); ``force`` and ``torque`` are the force sensor's
    reading: the surface's force and moment on the end effector at its contact
    point, in the end effector's frame, averaged over the controller's period.
    """

    t: float
    q: np.ndarray
    z: np.ndarray
    force: np.ndarray
    torque: np.ndarray


@dataclass(frozen=True)
class Command:
    """Actuator commands ``u = [τ0 (3, base frame), τ1, f2]``, the controller's phase label and its events.

    ``phase`` names what the controller is doing (the paper's: approach, push,
    release, retract; the metrics take the push from its first ``"push"``
    sample, or from touchdown when a controller reports no phase, ``""``).
    ``events`` are ``(kind, detail)`` pairs the controller reports at this
    sample (e.g. ``("stroke exhausted", "linear joint")``); the simulator logs them.
    """

    u: np.ndarray
    phase: str = ""
    events: tuple[tuple[str, str], ...] = ()


class Controller(Protocol):
    """A controller the simulator can run.

    ``rate`` (Hz) is how often :meth:`update` is called; it must divide the
    force sensor's rate.  :meth:`reset` is called once before the run.
    """

    rate: float

    def reset(self, robot: Robot, scenario: Any, q0: np.ndarray) -> None: ...

    def update(self, t: float, measurement: Measurement) -> Command: ...


def release_travel(scenario: Any) -> float:
    """m the linear joint extends under the release ramp beyond its rate's run: ``F_d T_r² / (3 m_b)``.

    The ramp ``F_d (1 − τ/T_r)`` keeps accelerating the main body and link 1
    (``m_b``) away from the foot; integrated twice over ``T_r`` it moves them
    ``F_d T_r² / (3 m_b)`` (an upper bound on the joint's share of it).

    Parameters
    ----------
    scenario
        The case (its push, release and masses).
    """
    p = scenario.params
    return scenario.desired_force * scenario.release_duration**2 / (3.0 * (p.main_body.mass + p.link1.mass))


def control_vector(scenario: Any, robot: Robot, gains: Gains) -> np.ndarray:
    """The generated controller's ``control`` input (``CONTROL_LAYOUT``): gains, scenario and limits.

    Parameters
    ----------
    scenario
        The case.
    robot
        Its robot (the travel and limits).
    gains
        The controller's gains.
    """
    check_travel_margins(gains, robot.params)
    values = dict(_gain_values(gains))
    p = robot.params
    values.update(
        desired_force=scenario.desired_force,
        touchdown_force=scenario.touchdown_force,
        push_duration=scenario.push_duration,
        release_duration=scenario.release_duration,
        period=1.0 / scenario.rates.manipulator,
        attitude_every=max(1, round(scenario.rates.manipulator / scenario.rates.attitude)),
        limits=actuator_limits(p)[3:],
        base_torque_limit=p.main_body.torque_limit,
        travel=[*p.link1.angle_limits, *p.link2.stroke],
        travel_margin=[gains.travel_rotary_margin, gains.travel_linear_margin],
        release_travel=release_travel(scenario),
        push_rise=scenario.push_rise,
    )
    return np.hstack([np.atleast_1d(values[name]) for name, _ in CONTROL_LAYOUT])


@lru_cache(maxsize=8)
def _gain_values(gains: Gains) -> dict[str, float]:
    """``gains``' fields as floats, made once per set: every run of a campaign has the same (``asdict``'s deep
    copy took 7 % of a run's setup)."""
    return {k: float(v) for k, v in asdict(gains).items() if k != "source"}  # the file's name is no gain


def actuator_limits(params: Any) -> np.ndarray:
    """``|u|`` the actuators can give, ``[τ0 (3, per axis), τ1, f2]``: the one source of the saturation.

    Parameters
    ----------
    params
        The robot's parameters.
    """
    return np.array([params.main_body.torque_limit] * 3 + [params.link1.torque_limit, params.link2.force_limit])


def initial_cstate(q0: np.ndarray, v: Variant = LOOP_VARIANT) -> np.ndarray:
    """The paper controller's state at the start: approaching, the joints held where they are.

    Parameters
    ----------
    q0
        The initial configuration.
    v
        Its model variant (``Robot.variant``): where θ1 and d are in ``q0``.
    """
    cstate = np.zeros(size(CSTATE_LAYOUT))
    cstate[CSTATE["hold"] : CSTATE["hold"] + 2] = q0[v.q_index("theta1")], q0[v.q_index("d")]
    return cstate


def controller_command(controller: Controller, t: float, m: Measurement) -> Command:
    """Ask ``controller`` for its command at ``t``; refuse one that is not 5 finite numbers.

    Parameters
    ----------
    controller
        Any :class:`Controller`.
    t
        Time, s.
    m
        Its measurement.
    """
    cmd = controller.update(t, m)
    if not isinstance(cmd, Command):
        raise TypeError(f"{type(controller).__name__}.update must return a Command, got {type(cmd).__name__}")
    try:
        raw = np.asarray(cmd.u, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"Command.u at t={t:.4f} s: expected 5 numbers [τ0 (3), τ1, f2], got {cmd.u!r}") from None
    if raw.shape != (5,):
        raise ValueError(f"Command.u at t={t:.4f} s: expected 5 numbers [τ0 (3), τ1, f2], got shape {raw.shape}")
    if not np.all(np.isfinite(raw)):
        raise SimulationDiverged(f"controller command at t={t:.4f} s is not 5 finite numbers: {raw}")
    return cmd


@dataclass
class PaperController:
    """The hierarchical controller of Fig. 2, evaluated sample by sample from Python.

    - Approach: the joints hold their initial position (soft PD); the attitude law runs.
    - Touchdown (force sensor above ``scenario.touchdown_force``): force control,
      Eq. (9) ``[τ1, f2] = Jᵀ w`` with ``w = −Kp (Fs − Fd) − Ki ∫(Fs − Fd)``
      in the foot's normal/tangential frame (Eq. 8 is its linear-joint row);
      ``w`` also carries ``−B v_c``, damping of the contact point's inertial
      velocity (a PI on a mass against a spring needs damping; on the joint
      rates it would fight the base as it recedes and leave a force error).
      Fd rises linearly over ``scenario.push_rise`` from touchdown (0: a step).
    - Release (after ``push_duration``): Fd ramps to zero over ``release_duration``.
      The push ends early, with a ``stroke exhausted`` (or ``travel exhausted``)
      event, when the linear (or rotary) joint would otherwise come within its
      travel margin (``gains.travel_*_margin``) of an end by the release's end,
      at its present rate: force control never drives a joint into its stop.
    - Retract: the joints hold, the linear joint pulled 3 cm back (kept a margin inside its stroke).

    The attitude law, Eq. (12), ``τ0 = −KPθ θ − KDθ ω0`` runs at the attitude
    rate; with ``push_feedforward`` it also cancels the measured push's moment
    about the base's centre of mass (the ``F_s^d`` term of Eq. 13).

    The laws are not written here: each :meth:`update` evaluates the generated
    ``paper_control`` (``derive/closed_loop.py``), the same expression the
    compiled loop runs inside ``closed_loop_period``, so both paths give the
    same trajectory.  To write your own controller, start from
    :class:`ForceHoldController`.

    Parameters
    ----------
    gains
        Its gains.
    rate
        Hz (the scenario's manipulator rate once reset).
    """

    gains: Gains
    rate: float = 1000.0
    phase: str = field(default="approach", init=False)

    def reset(self, robot: Robot, scenario: Any, q0: np.ndarray) -> None:
        self._law = robot.function("paper_control")
        self._control = control_vector(scenario, robot, self.gains)
        self._loop = np.zeros(size(LOOP_LAYOUT))
        self._cstate = initial_cstate(q0, robot.variant)
        self.rate = scenario.rates.manipulator
        self.phase = PHASES[0]

    @property
    def touchdown_time(self) -> float | None:
        """When the push started (None before touchdown)."""
        return None if self._cstate[CSTATE["phase"]] == 0 else float(self._cstate[CSTATE["touchdown_time"]])

    @property
    def push_length(self) -> float:
        """How long the push lasts: ``push_duration``, or less when the travel ran out."""
        return float(self._cstate[CSTATE["push_length"]])

    @property
    def exhausted(self) -> str:
        """The joint whose travel ended the push early ("" when none did)."""
        return EXHAUSTED[int(self._cstate[CSTATE["exhausted"]])]

    def update(self, t: float, m: Measurement) -> Command:
        before = self.exhausted
        reading = np.concatenate([m.force, m.torque])
        self._cstate, u = self._law(self._cstate, np.array([t]), m.q, m.z, reading, self._control, self._loop)
        self.phase = PHASES[int(self._cstate[CSTATE["phase"]])]
        events = (travel_event(self.exhausted),) if self.exhausted and not before else ()
        return Command(u=u, phase=self.phase, events=events)


def paper_controller(gains: Gains | None = None) -> PaperController:
    """The paper's controller with ``gains`` (the defaults of ``data/gains.toml`` when None).

    Examples
    --------
    >>> from spacemanip import paper_controller
    >>> paper_controller().rate  # Hz: the manipulator's control rate
    1000.0
    """
    return PaperController(gains=gains if gains is not None else load_gains())


@dataclass
class ForceHoldController:
    """A small controller to start your own from: hold the arm, then push along the linear joint.

    Not the paper's (no attitude control, no Jacobian, no phases beyond two):
    before contact the linear joint holds its position with a PD; once the
    force sensor reads ``touchdown_force``, the joint pushes with the desired
    force plus a proportional correction on the measured normal force.  It
    shows the protocol: ``rate``, ``reset`` once, ``update`` every period
    returning a :class:`Command` with a phase label (the metrics take the
    push from the first ``"push"`` sample).

    Parameters
    ----------
    kp_force
        N/N on the force error.
    kp_hold, kd_hold
        The hold's PD, N/m and N s/m.
    rate
        The controller's rate, Hz.
    """

    kp_force: float = 0.5  # N/N on the force error
    kp_hold: float = 200.0  # N/m
    kd_hold: float = 30.0  # N s/m
    rate: float = 1000.0

    def reset(self, robot: Robot, scenario: Any, q0: np.ndarray) -> None:
        self._scenario = scenario
        self._hold = float(q0[8])
        self.phase = "approach"

    def update(self, t: float, m: Measurement) -> Command:
        s = self._scenario
        push = m.force[2]  # the surface pushes the foot along the sole's normal (end-effector z)
        if self.phase == "approach" and push > s.touchdown_force:
            self.phase = "push"
        if self.phase == "push":
            f2 = s.desired_force + self.kp_force * (s.desired_force - push)
        else:
            f2 = -self.kp_hold * (m.q[8] - self._hold) - self.kd_hold * m.z[3]
        return Command(u=np.array([0.0, 0.0, 0.0, 0.0, f2]), phase=self.phase)
