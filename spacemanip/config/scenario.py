"""Scenarios: the paper's Section 4 case (:meth:`Scenario.paper`), the presets (:meth:`Scenario.preset`), and any
other (:meth:`Scenario.from_settings`).

A scenario is a whole configuration: the robot (:attr:`Scenario.params`), the case, and the gains its controller
flies (:attr:`Scenario.gains`): ``data/gains.toml``'s unless a preset, a ``--config`` file (its ``gains`` key) or the
caller names others.  :func:`spacemanip.simulate` flies those gains unless it is given others.

``Scenario.from_settings(**overrides)`` takes dotted keys: scenario keys
(``"desired_force"``, ``"surface.stiffness"``, ``"surface.inclination_deg"``,
``"rates.attitude"``, …) and robot parameters (``"main_body.mass"``, …).
Everything is checked before anything runs, through the one schema of every
setting (:mod:`spacemanip.config.schema`: each key's unit, check, relations and bound).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

import spacemanip.config.schema as schema
from spacemanip.config.gains import Gains, default_gains, load_gains
from spacemanip.config.params import Params, load_params
from spacemanip.config.toml_reader import read_default, read_toml
from spacemanip.model.contact import Surface, rim_offsets
from spacemanip.model.layout import variant

__all__ = ["PRESETS", "Rates", "Scenario", "describe_configuration", "flight_settings", "preset_file", "refusal"]

FLIGHT = "flight.toml"  # the flight configuration's settings over the paper's (issue 25)

#: The shipped configurations by name (``--preset``): the file of settings over the paper's defaults (in
#: ``spacemanip/data``), which names its gains file; None for the paper's case itself and its ``data/gains.toml``.
PRESETS: dict[str, str | None] = {"paper": None, "flight": FLIGHT}

GAINS_KEY = "gains"  # a scenario file's key naming its gains file (relative to the scenario file's folder)

SCENARIO_FILES = ("scenario", "paper")  # a scenario's settings: its own file's keys and the robot's


@dataclass(frozen=True)
class Rates:
    """The three time scales of Section 3, Hz: force sensor ≥ manipulator ≥ attitude.

    Parameters
    ----------
    force_sensor, manipulator, attitude
        Rates, Hz.
    """

    force_sensor: float
    manipulator: float
    attitude: float

    def ratios(self) -> tuple[int, int]:
        """Force-sensor samples per manipulator period, manipulator periods per attitude period."""
        return round(self.force_sensor / self.manipulator), round(self.manipulator / self.attitude)

    def samples_per(self, rate: float, name: str = "controller rate") -> int:
        """Force-sensor samples per period of a controller running at ``rate`` Hz (which must divide it).

        The count reaches the C driver as its period (``k % per_ctrl``): ``rate`` must be a finite number
        between ``rates.manipulator``'s lowest bound and the force sensor's rate, so the count is ≥ 1 and
        small, never one that wraps to 0.

        Parameters
        ----------
        rate
            Hz.
        name
            How an error names it (e.g. ``"controller.rate"``).
        """
        if isinstance(rate, (bool, np.bool_)) or not isinstance(rate, numbers.Real):
            raise TypeError(f"{name}: expected a number of Hz, got {type(rate).__name__} {rate!r}")
        try:
            rate = float(rate)
        except OverflowError:  # a whole number too large for a float: as out of range as infinity
            rate = math.inf
        lowest = schema.setting("scenario", "rates.manipulator").low
        if not (math.isfinite(rate) and lowest <= rate <= self.force_sensor):
            raise ValueError(
                f"{name}: must be a finite number within [{lowest:g}, {self.force_sensor:g}] Hz (at most the force "
                f"sensor's rates.force_sensor, which it must divide), got {rate}"
            )
        ratio = self.force_sensor / rate
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"{name}: {rate} Hz must divide the force sensor's {self.force_sensor} Hz")
        return round(ratio)


@dataclass(frozen=True)
class Sensor:
    """The force sensor's errors: white Gaussian noise and a bias, per component of [force (3), torque (3)].

    Parameters
    ----------
    force_noise, torque_noise
        Standard deviations per component and sample, N and N m.
    force_bias, torque_bias
        Constant offsets in the sensor's (end-effector) frame.
    noise_seed
        The noise is a pure function of (``noise_seed``, sample, component).
    """

    force_noise: float = 0.0
    torque_noise: float = 0.0
    force_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    noise_seed: int = 0

    @property
    def std(self) -> np.ndarray:
        """The noise's standard deviation per component of [force, torque]."""
        return np.array([self.force_noise] * 3 + [self.torque_noise] * 3)

    @property
    def bias(self) -> np.ndarray:
        """The bias per component of [force, torque]."""
        return np.array([*self.force_bias, *self.torque_bias])


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run: robot, surface, approach, push and release.

    Parameters
    ----------
    params
        The robot.
    surface, rates
        The plane and the three time scales.
    contact_model
        ``"compliant"`` or ``"rigid"``.
    approach_speed, desired_force
        The approach speed (m/s) and the push (N).
    push_duration, release_duration, after_release
        Durations, s.
    push_rise
        S the push's force reference takes to rise linearly from touchdown to ``desired_force`` (0: the paper's
        step).
    initial_gap, initial_extension
        Lengths, m.
    touchdown_force
        N: the reading that starts force control.
    approach_angle, approach_azimuth
        The approach's direction: rad off its axis, and towards which side (rad about it, from the fall line
        along the normal, from the main body's x axis along the arm).
    approach_along
        The axis the approach follows: ``"normal"`` (the surface's, the paper's case) or ``"arm"`` (the linear
        joint's, where the sampler points: a descent that needs no knowledge of the slope).
    initial_attitude, initial_rate
        The main body's attitude error (rotation vector, rad) and angular velocity (rad/s, base frame) at t = 0.
    sensor
        The force sensor's noise and bias.
    gains
        The gains the paper's controller flies in this configuration (``data/gains.toml``'s unless named).

    Examples
    --------
    >>> from spacemanip import Scenario
    >>> s = Scenario.from_settings(**{"surface.stiffness": 1e5})
    >>> s.surface.stiffness, s.duration, round(s.longest_push, 2)  # N/m, s, s
    (100000.0, 7.5, 6.89)
    """

    params: Params
    surface: Surface
    rates: Rates
    contact_model: str
    approach_speed: float
    desired_force: float
    push_duration: float
    release_duration: float
    after_release: float
    initial_gap: float
    initial_extension: float
    touchdown_force: float
    approach_angle: float = 0.0  # rad off the approach's axis
    approach_azimuth: float = 0.0  # rad about that axis
    approach_along: str = "normal"  # or "arm"
    push_rise: float = 0.0  # s
    initial_attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)  # rotation vector, rad
    initial_rate: tuple[float, float, float] = (0.0, 0.0, 0.0)  # rad/s, base frame
    sensor: Sensor = Sensor()
    gains: Gains = field(default_factory=default_gains)

    @classmethod
    def paper(cls) -> Scenario:
        """The paper's Section 4 case: Table 1, a 10° slope approached at 1.0 cm/s, a push normal to it.

        Examples
        --------
        >>> Scenario.paper().surface.inclination == Scenario.from_settings().surface.inclination
        True
        """
        return cls.from_settings()

    @classmethod
    def from_settings(
        cls, config: str | Path | None = None, gains: Gains | str | Path | None = None, **overrides: Any
    ) -> Scenario:
        """Any case: the paper's, with the settings of a file and of dotted keys on top, and its gains.

        Parameters
        ----------
        config
            Optional TOML file with scenario keys (as in ``data/scenario.toml``)
            and robot sections (as in ``data/paper.toml``), and optionally ``gains = "FILE.toml"``: the gains file
            the configuration flies (a path relative to this file's folder).
        gains
            The gains (a :class:`Gains` or a gains file), in place of the file's ``gains`` (``data/gains.toml``
            when neither names any).
        **overrides
            Dotted keys of either file, e.g. ``Scenario.from_settings(**{"surface.stiffness": 1e5})``, or a
            section as a table (``surface={"stiffness": 1e5}``); they win over the file's.

        Raises
        ------
        ValueError
            An unknown key, or a value its check, a relation or its bound refuses (:mod:`spacemanip.config.schema`).

        Examples
        --------
        >>> Scenario.from_settings(**{"surface.stiffness": 1e5, "main_body.mass": 300.0}).params.main_body.mass
        300.0
        """
        tables = read_toml(config) if config is not None else {}
        named = tables.pop(GAINS_KEY, None)
        given = schema.dotted(tables, SCENARIO_FILES)
        given.update(schema.dotted(overrides, SCENARIO_FILES))
        robot = {key: value for key, value in given.items() if schema.file_of(key, SCENARIO_FILES) == "paper"}
        flies = _gains_of(gains) if gains is not None else _named_gains(named, config)
        return _scenario({key: value for key, value in given.items() if key not in robot}, _params(robot), flies)

    @classmethod
    def flight(cls, **overrides: Any) -> Scenario:
        """The flight configuration (``data/flight.toml``, issue 25) over the paper's case (``--preset flight``),
        with the gains that file names (``data/flight_gains.toml``).

        Parameters
        ----------
        **overrides
            Dotted keys over the flight configuration's, as for :meth:`from_settings`.

        Examples
        --------
        >>> s = Scenario.flight(**{"surface.stiffness": 1e5})
        >>> s.approach_along, s.push_rise, s.params.end_effector.sole_compliance, s.surface.stiffness
        ('arm', 1.5, 0.0007, 100000.0)
        >>> s.gains.tangential_ki, s.gains.source
        (0.0, 'flight_gains.toml')
        """
        return cls.preset("flight", **overrides)

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> Scenario:
        """A shipped configuration by name (:data:`PRESETS`): its settings, its robot and its gains.

        Parameters
        ----------
        name
            ``"paper"`` or ``"flight"``.
        **overrides
            Dotted keys over the preset's, as for :meth:`from_settings`.
        """
        return cls.from_settings(preset_file(name), **overrides)

    @classmethod
    def from_dict(cls, d: dict[str, Any], gains: Gains | None = None) -> Scenario:
        """The scenario :meth:`to_dict` wrote (as ``run.json`` keeps it with a result).

        Parameters
        ----------
        d
            Its scenario keys in the file's layout and units, and the robot's under ``"params"``.
        gains
            The gains it flew (kept beside it in ``run.json``; ``data/gains.toml``'s when None).
        """
        d = dict(d)
        robot = d.pop("params")
        return cls.from_settings(gains=gains, **schema.flat(d), **schema.flat(robot))

    @property
    def duration(self) -> float:
        """Approach time at constant speed, then push, release and the time after."""
        return self.approach_time + self.push_duration + self.release_duration + self.after_release

    @property
    def approach_time(self) -> float:
        """S from the start to touchdown at the approach velocity: ``initial_gap`` over the rate it closes at."""
        return self.initial_gap / -float(self.approach_velocity @ self.surface.normal)

    @property
    def initial_base_rotation(self) -> np.ndarray:
        """The main body's attitude at t = 0 (``initial_attitude``) as a rotation matrix, base to inertial."""
        return _rotation(tuple(self.initial_attitude))[0].copy()

    @cached_property
    def approach_velocity(self) -> np.ndarray:
        """The main body's velocity at t = 0 (inertial): ``approach_speed`` along the approach's axis, tilted.

        The axis is the surface's inward normal, or the arm's (the linear
        joint's axis, turned by the initial attitude, towards the surface).  Made once per scenario (its
        check, its state and its longest push each read it), read-only.
        """
        s, a, b = self.surface, self.approach_angle, self.approach_azimuth
        if self.approach_along == "normal":
            axis, first, second = -s.normal, s.fall_line, s.lateral
        else:
            base = self.initial_base_rotation
            axis = base @ np.array(self.params.link2.joint_axis)
            across = base[:, 0] if abs(base[:, 0] @ axis) < 0.9 else base[:, 1]  # the paper's: the base's x
            first = across - (across @ axis) * axis
            first /= np.linalg.norm(first)
            second = np.cross(axis, first)
        tilt = math.cos(b) * first + math.sin(b) * second
        velocity = self.approach_speed * (math.cos(a) * axis + math.sin(a) * tilt)
        velocity.setflags(write=False)
        return velocity

    def initial_state(self, robot: Any) -> tuple[np.ndarray, np.ndarray]:
        """q and z at t = 0: the base level, moving at :attr:`approach_velocity`, the foot ``initial_gap`` above.

        ``robot`` is a :class:`spacemanip.Robot` for ``self.params``.
        """
        v = robot.variant
        q = robot.rest_configuration.copy()
        q[v.q_index("d")] = self.initial_extension
        x, y, z_, w = _rotation(tuple(self.initial_attitude))[1]
        quat = v.q_index("qw")
        q[quat : quat + 4] = w, x, y, z_
        pos, R3 = robot.ee_pose(q)
        gaps = self.surface.gap(pos + rim_offsets(self.params) @ R3.T)
        r = v.q_index("x")
        q[r : r + 3] += self.surface.normal * (self.initial_gap - gaps.min())
        z = np.zeros(v.nz)
        vel, rate = v.velocities.index("vx"), v.velocities.index("wx")
        z[vel : vel + 3] = self.approach_velocity
        z[rate : rate + 3] = self.initial_rate
        return q, z

    @property
    def longest_push(self) -> float:
        """The longest ``push_duration`` the linear joint's stroke allows, predicted from momentum, s.

        Once the foot is down, the surface's push ``F_d`` is the only force on
        the robot along the normal.  Link 2 and the foot stay on the surface;
        the main body and link 1 (``m_b``) approach at ``v_a`` and are pushed
        back along the normal at ``F_d / m_b``, then under the release ramp
        ``F_d (1 − τ/T_r)``.  The linear joint takes the part along its axis:
        ``d(t) = d_0 − v_e t + cos α F_d t² / (2 m_b)`` with ``v_e`` the
        approach velocity's part along the arm (``v_a cos α`` along the
        normal, ``v_a`` along the arm) and ``α`` between the arm and the
        normal, and must stay inside ``link2.stroke`` through the push and the
        release.  Returns ``inf`` when no push length reaches an end.  The
        controller ends the push a little earlier (its travel margin); the
        rotary joint and the impact at touchdown are left out.
        """
        p = self.params
        m_b = p.main_body.mass + p.link1.mass
        axis = self.initial_base_rotation @ np.array(p.link2.joint_axis)
        cos_a = abs(float(axis @ self.surface.normal))
        lo, hi = p.link2.stroke
        d0, t_r = self.initial_extension, self.release_duration
        v, a = float(self.approach_velocity @ axis), cos_a * self.desired_force / m_b  # both along the arm

        def inside(push: float) -> bool:
            t = np.linspace(0.0, push, 400)
            x = -v * t + 0.5 * a * t**2
            x_end, v_end = x[-1], -v + a * push
            tau = np.linspace(0.0, t_r, 100)
            x_rel = x_end + v_end * tau + a * (tau**2 / 2 - tau**3 / (6 * t_r))
            d = d0 + np.concatenate([x, x_rel])
            return bool(d.min() >= lo and d.max() <= hi)

        if not inside(0.0):
            return 0.0
        top = 1e4
        if inside(top):
            return math.inf
        low = 0.0
        for _ in range(50):  # bisection to top / 2⁵⁰
            mid = 0.5 * (low + top)
            low, top = (mid, top) if inside(mid) else (low, mid)
        return low

    def to_dict(self) -> dict[str, Any]:
        """Scenario keys in the file's layout and units, and the robot parameters, for saving with a result."""
        values = {}
        for s in schema.settings("scenario"):
            holder = getattr(self, s.section) if s.section else self
            if s.key == "surface.tangential_stiffness_ratio":  # no ratio to a stiffness of 0: refused by its key
                k = self.surface.stiffness
                values[s.key] = self.surface.tangential_stiffness / k if k else math.nan
            else:
                values[s.key] = getattr(holder, s.field)
        return {**schema.write("scenario", values), "params": self.params.to_toml_dict()}


def describe_configuration(scenario: Scenario) -> str:
    """The configuration in words: the foot, the contact model and the preset it is (or how it differs).

    The preset is found by comparing the scenario's settings with each preset's (:data:`PRESETS`): the one it
    equals, or the nearest and the keys changed.  The replay's header and the dashboard's title show it.

    Parameters
    ----------
    scenario
        A scenario, a run's (``result.scenario``) or any.

    Examples
    --------
    >>> describe_configuration(Scenario.flight())
    'gimbal foot (pitch and roll hinges), compliant contact, flight preset'
    >>> describe_configuration(Scenario.from_settings(**{"surface.stiffness": 1e5}))
    'single-hinge foot, compliant contact, paper preset with surface.stiffness changed'
    """

    def flat(s: Scenario) -> dict[str, Any]:
        d = s.to_dict()
        return {**schema.flat({k: v for k, v in d.items() if k != "params"}), **schema.flat(d["params"])}

    foot = "gimbal foot (pitch and roll hinges)" if scenario.params.compliance.axes == 2 else "single-hinge foot"
    own = flat(scenario)
    changed = {}
    for name in PRESETS:
        theirs = flat(Scenario.preset(name))
        changed[name] = sorted(k for k in own.keys() | theirs.keys() if own.get(k) != theirs.get(k))
    nearest = min(changed, key=lambda name: len(changed[name]))
    keys = changed[nearest]
    if not keys:
        origin = f"{nearest} preset"
    elif len(keys) <= 3:
        origin = f"{nearest} preset with {', '.join(keys)} changed"
    else:
        origin = f"own settings ({len(keys)} keys differ from the {nearest} preset)"
    return f"{foot}, {scenario.contact_model} contact, {origin}"


def refusal(settings: dict[str, Any]) -> ValueError | TypeError | None:
    """Why these settings make no scenario (the error :meth:`Scenario.from_settings` raises), or None.

    Parameters
    ----------
    settings
        Dotted keys, as :meth:`Scenario.from_settings` takes them.

    Examples
    --------
    >>> print(refusal({"surface.restitution": 1.5}))
    surface.restitution: must be in (0, 1], got 1.5
    >>> refusal({"surface.restitution": 0.5}) is None
    True
    """
    try:
        Scenario.from_settings(**settings)
    except (ValueError, TypeError) as exc:
        return exc
    return None


def _params(robot: dict[str, Any]) -> Params:
    """``load_params(**robot)``, remembered: a campaign that varies no robot key validates the robot once."""
    try:
        return _params_of(tuple(sorted((k, _frozen(v)) for k, v in robot.items())))
    except TypeError:  # an unhashable value: checked, and refused or accepted, the long way
        return load_params(**robot)


def _frozen(value: Any) -> Any:
    return tuple(_frozen(v) for v in value) if isinstance(value, (list, tuple)) else value


@lru_cache(maxsize=256)
def _params_of(items: tuple[tuple[str, Any], ...]) -> Params:
    return load_params(**dict(items))


def flight_settings() -> dict[str, Any]:
    """The flight configuration's keys over the paper's (``data/flight.toml``), dotted for
    :meth:`Scenario.from_settings` (its gains are :meth:`Scenario.flight`'s, not among them).

    Examples
    --------
    >>> flight_settings()["approach_along"]
    'arm'
    """
    tables = read_default(FLIGHT)
    tables.pop(GAINS_KEY, None)
    return schema.flat(tables)


def preset_file(name: str) -> Path | None:
    """The settings file of the preset ``name`` (:data:`PRESETS`), or None for the paper's own defaults.

    Parameters
    ----------
    name
        A preset's name.

    Raises
    ------
    ValueError
        An unknown preset, naming the known ones.

    Examples
    --------
    >>> preset_file("flight").name, preset_file("paper")
    ('flight.toml', None)
    """
    if name not in PRESETS:
        raise ValueError(f"preset: unknown {name!r} (known: {', '.join(PRESETS)})")
    file = PRESETS[name]
    return None if file is None else Path(str(resources.files("spacemanip.data").joinpath(file)))


def _gains_of(gains: Any) -> Gains:
    """The ``gains`` a caller gave: a :class:`Gains`, or a gains file read through :func:`load_gains`."""
    if isinstance(gains, Gains):
        return gains
    if isinstance(gains, str) or hasattr(gains, "__fspath__"):
        return load_gains(gains)
    raise TypeError(f"gains: expected Gains, a path to a gains TOML file or None, got {type(gains).__name__}")


def _named_gains(named: Any, config: str | Path | None) -> Gains:
    """The gains a scenario file names with its ``gains`` key (a path relative to its folder), or the defaults."""
    if named is None:
        return default_gains()
    if not isinstance(named, str) or not named.strip():
        raise ValueError(f"gains: expected the path of a gains TOML file (relative to {config}), got {named!r}")
    path = Path(named)
    return load_gains(path if path.is_absolute() else Path(config).parent / path)


@lru_cache(maxsize=256)
def _robot_values(params: Params) -> dict[str, Any]:
    """The robot's keys in the file's units, for the scenario's relations to them (shared: never changed)."""
    return schema.flat(params.to_toml_dict())


@lru_cache(maxsize=256)
def _rotation(attitude: tuple[float, float, float]) -> tuple[np.ndarray, tuple[float, ...]]:
    """scipy's rotation of the rotation vector ``attitude``: its matrix and its quaternion (x, y, z, w).

    Made once per attitude: a campaign's runs share the base's (scipy's Rotation took 8 % of a run's setup).
    """
    from scipy.spatial.transform import Rotation

    rotation = Rotation.from_rotvec(attitude)
    matrix = rotation.as_matrix()
    matrix.setflags(write=False)
    return matrix, tuple(float(c) for c in rotation.as_quat())


def _scenario(case: dict[str, Any], params: Params, gains: Gains | None = None) -> Scenario:
    """The scenario of ``case`` (dotted scenario keys, file units) for ``params``, checked through the schema.

    Two rules need more than a key and its neighbours, and stay here: a rigid contact has no sole pad, and
    the approach, however it is tilted, must close on the surface within 60° of its normal.
    """
    v = schema.read("scenario", case, others=_robot_values(params))
    if v["contact_model"] == "rigid":
        variant(params.compliance.axes, part="the rigid contact model (contact_model = 'rigid')", needs="rigid")
    if v["contact_model"] == "rigid" and params.end_effector.sole_compliance > 0.0:
        raise ValueError(
            "end_effector.sole_compliance: must be 0 with contact_model = 'rigid' (its constraints hold the sole "
            f"itself on the surface, so a pad has no place in it), got {params.end_effector.sole_compliance}"
        )
    fields: dict[str, dict[str, Any]] = {section: {} for section in ("", *schema.sections("scenario"))}
    for s in schema.settings("scenario"):
        fields[s.section][s.field] = v[s.key]
    surface = fields["surface"]
    surface["tangential_stiffness"] = surface.pop("tangential_stiffness_ratio") * surface["stiffness"]
    scenario = Scenario(
        params=params,
        surface=Surface(**surface),
        rates=Rates(**fields["rates"]),
        sensor=Sensor(**fields["sensor"]),
        gains=gains if gains is not None else default_gains(),
        **fields[""],
    )
    closing = -float(scenario.approach_velocity @ scenario.surface.normal) / scenario.approach_speed
    if closing < 0.5:  # the same graze as 60° off the normal, whatever the axis
        off = math.degrees(math.acos(max(-1.0, min(1.0, closing))))
        given = {
            k: case.get(k, schema.setting("scenario", k).default)
            for k in ("approach_angle_deg", "surface.inclination_deg")
        }
        raise ValueError(
            f"approach_along: the approach runs {off:.1f}° off the surface's normal (approach_angle_deg "
            f"{given['approach_angle_deg']}° off the {scenario.approach_along}'s axis, on a "
            f"{given['surface.inclination_deg']}° slope); it must be within 60°"
        )
    schema.mark_checked(scenario)
    return scenario
