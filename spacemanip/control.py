"""The hierarchical controller of Section 3 (Fig. 2), and the protocol any controller follows.

Force control of the manipulator (Eqs. 8–9) at the manipulator rate, attitude
control of the main body (Eq. 12) at the attitude rate, both fed by the force
sensor; a phase logic switches from position holding to force control at
touchdown and back at release.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from derive.closed_loop import EXHAUSTED, RETRACT_STROKE
from spacemanip.params import _number, nonnegative, read_default, read_toml
from spacemanip.robot import Robot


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

    ``events`` are ``(kind, detail)`` pairs the controller reports at this
    sample (e.g. ``("stroke exhausted", "linear joint")``); the simulator logs them.
    """

    u: np.ndarray
    phase: str = "push"
    events: tuple[tuple[str, str], ...] = ()


class Controller(Protocol):
    """A controller the simulator can run.

    ``rate`` (Hz) is how often :meth:`update` is called; it must divide the
    force sensor's rate.  :meth:`reset` is called once before the run.
    """

    rate: float

    def reset(self, robot: Robot, scenario: Any, q0: np.ndarray) -> None: ...

    def update(self, t: float, measurement: Measurement) -> Command: ...


@dataclass(frozen=True)
class Gains:
    """Gains of the paper's controller (see ``data/gains.toml`` for the reasons)."""

    normal_kp: float
    normal_ki: float
    tangential_kp: float
    tangential_ki: float
    normal_damping: float
    tangential_damping: float
    hold_linear_kp: float
    hold_linear_kd: float
    hold_rotary_kp: float
    hold_rotary_kd: float
    attitude_kp: float
    attitude_kd: float
    attitude_push_feedforward: bool = True
    travel_rotary_margin: float = math.radians(2.0)  # rad
    travel_linear_margin: float = 0.01  # m

    def to_toml_dict(self) -> dict[str, dict[str, Any]]:
        d = asdict(self)
        return {
            "force": {
                k: d[k]
                for k in (
                    "normal_kp",
                    "normal_ki",
                    "tangential_kp",
                    "tangential_ki",
                    "normal_damping",
                    "tangential_damping",
                )
            },
            "hold": {k.removeprefix("hold_"): d[k] for k in d if k.startswith("hold_")},
            "attitude": {
                "kp": d["attitude_kp"],
                "kd": d["attitude_kd"],
                "push_feedforward": d["attitude_push_feedforward"],
            },
            "travel": {
                "rotary_margin_deg": math.degrees(d["travel_rotary_margin"]),
                "linear_margin": d["travel_linear_margin"],
            },
        }


_GAIN_KEYS = {
    "force": ("normal_kp", "normal_ki", "tangential_kp", "tangential_ki", "normal_damping", "tangential_damping"),
    "hold": ("linear_kp", "linear_kd", "rotary_kp", "rotary_kd"),
    "attitude": ("kp", "kd", "push_feedforward"),
    "travel": ("rotary_margin_deg", "linear_margin"),
}


def load_gains(path: str | Path | None = None, **overrides: Any) -> Gains:
    """Gains from ``data/gains.toml``, a user file with some of its keys, and dotted overrides.

    Raises ``ValueError`` naming the key for unknown keys, non-numbers and negative gains.
    """
    raw = read_default("gains.toml")
    updates: dict[str, Any] = {}
    if path is not None:
        user = read_toml(path)
        user.pop("report", None)  # a tuning report may sit beside the gains
        for section, table in user.items():
            if not isinstance(table, dict):
                raise ValueError(f"{section}: unknown key (known: {', '.join(_GAIN_KEYS)})")
            updates.update({f"{section}.{k}": v for k, v in table.items()})
    updates.update(overrides)
    for dotted, value in updates.items():
        section, _, key = dotted.partition(".")
        if section not in _GAIN_KEYS or key not in _GAIN_KEYS[section]:
            known = ", ".join(f"{s}.{k}" for s, ks in _GAIN_KEYS.items() for k in ks)
            raise ValueError(f"{dotted}: unknown gain (known: {known})")
        raw[section][key] = value
    values: dict[str, Any] = {}
    for section, keys in _GAIN_KEYS.items():
        for key in keys:
            name = f"{section}.{key}"
            v = raw[section][key]
            if key == "push_feedforward":
                if not isinstance(v, bool):
                    raise ValueError(f"{name}: expected true or false, got {v!r}")
                values["attitude_push_feedforward"] = v
                continue
            field_name = key if section == "force" else f"{section}_{key}"
            value = nonnegative(name, _number(name, v))
            if key.endswith("_deg"):  # degrees in the file, radians inside
                field_name, value = field_name.removesuffix("_deg"), math.radians(value)
            values[field_name] = value
    return Gains(**values)


def check_travel_margins(gains: Gains, params: Any) -> None:
    """Refuse travel margins that leave no room to push: each must be under half its joint's travel."""
    rotary = ("rotary_margin_deg", gains.travel_rotary_margin, "link1.angle_limits_deg", params.link1.angle_limits)
    linear = ("linear_margin", gains.travel_linear_margin, "link2.stroke", params.link2.stroke)
    for (key, margin, travel, (lo, hi)), scale in ((rotary, math.degrees(1.0)), (linear, 1.0)):  # shown in file units
        if not 2 * margin < hi - lo:
            raise ValueError(
                f"travel.{key}: must be < half the joint's travel ({travel} spans {(hi - lo) * scale:g}), "
                f"got {margin * scale:g}"
            )


def release_travel(scenario: Any) -> float:
    """m the linear joint extends under the release ramp beyond its rate's run: ``F_d T_r² / (3 m_b)``.

    The ramp ``F_d (1 − τ/T_r)`` keeps accelerating the main body and link 1
    (``m_b``) away from the foot; integrated twice over ``T_r`` it moves them
    ``F_d T_r² / (3 m_b)`` (an upper bound on the joint's share of it).
    """
    p = scenario.params
    return scenario.desired_force * scenario.release_duration**2 / (3.0 * (p.main_body.mass + p.link1.mass))


def attitude_error(quat: np.ndarray) -> np.ndarray:
    """Rotation vector (base frame) from the commanded attitude (level) to ``quat`` (w, x, y, z)."""
    w, v = quat[0], quat[1:4]
    if w < 0:
        w, v = -w, -v  # the shorter way round
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return 2.0 * v
    return 2.0 * math.atan2(s, w) * v / s


def base_rotation(quat: np.ndarray) -> np.ndarray:
    """A_{-1,0}: base-frame to inertial components."""
    w, x, y, z = quat
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass
class PaperController:
    """The hierarchical controller of Fig. 2.

    - Approach: the joints hold their initial position (soft PD); the attitude law runs.
    - Touchdown (force sensor above ``scenario.touchdown_force``): force control,
      Eq. (9) ``[τ1, f2] = Jᵀ w`` with ``w = −Kp (Fs − Fd) − Ki ∫(Fs − Fd)``
      in the foot's normal/tangential frame (Eq. 8 is its linear-joint row);
      ``w`` also carries ``−B v_c``, damping of the contact point's inertial
      velocity (a PI on a mass against a spring needs damping; on the joint
      rates it would fight the base as it recedes and leave a force error).
    - Release (after ``push_duration``): Fd ramps to zero over ``release_duration``.
      The push ends early, with a ``stroke exhausted`` (or ``travel exhausted``)
      event, when the linear (or rotary) joint would otherwise come within its
      travel margin (``gains.travel_*_margin``) of an end by the release's end,
      at its present rate: force control never drives a joint into its stop.
    - Retract: the joints hold, the linear joint pulled 3 cm back (kept a margin inside its stroke).

    The attitude law, Eq. (12), ``τ0 = −KPθ θ − KDθ ω0`` runs at the attitude
    rate; with ``push_feedforward`` it also cancels the measured push's moment
    about the base's centre of mass (the ``F_s^d`` term of Eq. 13).

    ``simulate`` runs the same laws compiled (``derive.closed_loop.paper_control``);
    this Python twin is the readable reference and a template for user
    controllers, and ``tests/test_compiled_loop.py`` holds the two to 1e-9.
    """

    gains: Gains
    rate: float = 1000.0
    attitude_rate: float = 10.0
    phase: str = field(default="approach", init=False)
    _robot: Robot | None = field(default=None, init=False, repr=False)

    def reset(self, robot: Robot, scenario: Any, q0: np.ndarray) -> None:
        self._robot = robot
        self._scenario = scenario
        self.rate = scenario.rates.manipulator
        self.attitude_rate = scenario.rates.attitude
        self._attitude_every = max(1, round(self.rate / self.attitude_rate))
        self._count = 0
        self._tau0 = np.zeros(3)
        self._hold = np.array([q0[7], q0[8]])
        self._integral = np.zeros(2)  # ∫(Fs − Fd) dt: tangential, normal
        self.phase = "approach"
        self.touchdown_time: float | None = None
        self._limits = np.array([robot.params.link1.torque_limit, robot.params.link2.force_limit])
        p = robot.params
        check_travel_margins(self.gains, p)
        self._travel = np.array([p.link1.angle_limits, p.link2.stroke])  # rows: θ1, d
        self._margin = np.array([self.gains.travel_rotary_margin, self.gains.travel_linear_margin])
        self.push_length = scenario.push_duration
        self.exhausted = ""  # the joint whose travel ended the push early, if any

    def _desired_force(self, t: float) -> float:
        s = self._scenario
        if self.touchdown_time is None:
            return 0.0
        t_push = t - self.touchdown_time
        if t_push <= self.push_length:
            return s.desired_force
        return s.desired_force * max(0.0, 1.0 - (t_push - self.push_length) / s.release_duration)

    def _travel_left(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """[θ1, d]'s travel left once the release has run, less the margin (``derive.closed_loop.travel_left``)."""
        run = self._scenario.release_duration
        lo, hi = self._travel[:, 0], self._travel[:, 1] - [0.0, release_travel(self._scenario)]
        return np.minimum(hi - x - np.maximum(v, 0) * run, x - lo - np.maximum(-v, 0) * run) - self._margin

    def update(self, t: float, m: Measurement) -> Command:
        robot = self._robot
        assert robot is not None, "reset() must be called before update()"
        g = self.gains
        q, z = m.q, m.z
        pos, R3 = robot.ee_pose(q)
        force_on_ee = R3 @ m.force  # inertial
        normal, tangent = R3[:, 2], R3[:, 0]  # the foot's sole: aligned with the surface by the compliance
        push = -force_on_ee  # what the end effector applies to the surface
        fn, ft = float(push @ -normal), float(push @ tangent)

        events: tuple[tuple[str, str], ...] = ()
        if self.phase == "approach" and fn > self._scenario.touchdown_force:
            self.phase, self.touchdown_time = "push", t
        if self.phase == "push":
            left = self._travel_left(np.array([q[7], q[8]]), np.array([z[7], z[3]]))
            if left.min() < 0:  # a joint would reach its end during the release: end the push now
                self.exhausted = EXHAUSTED[2 if left[1] < 0 else 1]
                self.push_length = t - self.touchdown_time
                self.phase = "release"
                events = (travel_event(self.exhausted),)
        if self.phase in ("push", "release") and self.touchdown_time is not None:
            t_push = t - self.touchdown_time
            s = self._scenario
            if t_push > self.push_length:
                self.phase = "release"
            if t_push > self.push_length + s.release_duration:
                self.phase = "retract"
                lo, hi = self._travel[1] + np.array([1, -1]) * self._margin[1]
                self._hold = np.array([q[7], min(max(q[8] - RETRACT_STROKE, lo), hi)])
                self._integral[:] = 0.0

        rates = np.array([z[7], z[3]])  # θ̇1, ḋ
        if self.phase in ("push", "release"):
            fd = self._desired_force(t)
            error = np.array([ft - 0.0, fn - fd])
            w = (
                -np.array([g.tangential_kp, g.normal_kp]) * error
                - np.array([g.tangential_ki, g.normal_ki]) * self._integral
            )
            J_ee = robot.ee_jacobian(q)[:3]
            v_c = J_ee @ z
            w_inertial = tangent * w[0] - normal * w[1]
            w_inertial -= g.normal_damping * normal * (normal @ v_c) + g.tangential_damping * (
                v_c - normal * (normal @ v_c)
            )
            joint = J_ee[:, [7, 3]].T @ w_inertial  # contact point velocity per (θ̇1, ḋ): Eq. (9)
            saturated = np.abs(joint) > self._limits
            # Conditional integration: an axis whose actuator is saturated stops winding up.
            if not saturated.any():
                self._integral += error / self.rate
        else:
            kp = np.array([g.hold_rotary_kp, g.hold_linear_kp])
            kd = np.array([g.hold_rotary_kd, g.hold_linear_kd])
            joint = -kp * (np.array([q[7], q[8]]) - self._hold) - kd * rates

        if self._count % self._attitude_every == 0:
            theta = attitude_error(q[3:7])
            tau = -g.attitude_kp * theta - g.attitude_kd * z[4:7]
            if g.attitude_push_feedforward:
                C0 = base_rotation(q[3:7])
                moment = np.cross(pos - q[0:3], force_on_ee) + R3 @ m.torque
                tau = tau - C0.T @ moment
            self._tau0 = tau
        self._count += 1
        return Command(u=np.concatenate([self._tau0, joint]), phase=self.phase, events=events)


def travel_event(joint: str) -> tuple[str, str]:
    """The (kind, detail) of the event that ends a push early because ``joint``'s travel ran out."""
    return ("stroke exhausted", "linear joint") if joint == "linear" else ("travel exhausted", f"{joint} joint")


def paper_controller(gains: Gains | None = None) -> PaperController:
    """The paper's controller with ``gains`` (the defaults of ``data/gains.toml`` when None)."""
    return PaperController(gains=gains if gains is not None else load_gains())
