"""Closed-loop simulation of Section 4: the plant, the contact and a multi-rate controller.

The plant is integrated with fixed-step RK4 substeps inside each force-sensor
period, the controller's command held between its samples (zero-order hold).
Touchdown and lift-off are located as events inside the substep in which
they happen (bisection on the gap to 1e-7 of the substep), so their times and
the phase switch do not depend on the step size.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from spacemanip.contact import FrictionState, Surface, compliant_forces, update_friction
from spacemanip.control import Command, Controller, Gains, Measurement, load_gains, paper_controller
from spacemanip.robot import Robot
from spacemanip.scenario import Scenario
from spacemanip.stepping import rk4_step

N_RIM = 8  # points on the foot's rim: with 4, the centre line lands at once and the load jumps (1.27 F_d at 1e5 N/m)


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
    ang = 2 * np.pi * np.arange(N_RIM) / N_RIM
    return a * np.stack([np.cos(ang), np.sin(ang), np.zeros(N_RIM)], axis=1)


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


class _Plant:
    """The robot against the compliant surface; one RK4 step at a time."""

    def __init__(self, robot: Robot, surface: Surface):
        self.robot = robot
        self.surface = surface
        self.rim = rim_offsets(robot.params)
        self.m_ee = robot.params.end_effector.mass

    def contact(self, q: np.ndarray, z: np.ndarray, fs: FrictionState):
        """Wrench on the end effector at its contact point (inertial), the rim points and their forces."""
        pos, R3 = self.robot.ee_pose(q)
        twist = self.robot.ee_jacobian(q) @ z
        r = self.rim @ R3.T
        pts = pos + r
        vel = twist[:3] + np.cross(twist[3:], r)
        F, _, _ = compliant_forces(self.surface, pts, vel, fs, N_RIM, effective_mass=self.m_ee / N_RIM)
        wrench = np.concatenate([F.sum(axis=0), np.cross(r, F).sum(axis=0)])
        return wrench, pts, F, R3

    def derivative(self, x: np.ndarray, u: np.ndarray, fs: FrictionState) -> np.ndarray:
        """[q̇, ż, contact force]: the last three integrate the surface's impulse on the robot."""
        q, z = x[:10], x[10:19]
        wrench = self.contact(q, z, fs)[0]
        return np.concatenate([self.robot.qdot(q, z), self.robot.forward_dynamics(q, z, u, wrench), wrench[:3]])

    def sense(self, x: np.ndarray, u: np.ndarray, fs: FrictionState) -> np.ndarray:
        """The surface's wrench on the end effector at its contact point (inertial)."""
        return self.contact(x[:10], x[10:19], fs)[0]

    def step(self, x: np.ndarray, u: np.ndarray, fs: FrictionState, h: float) -> np.ndarray:
        return rk4_step(self.derivative, x, u, fs, h)

    def gaps(self, x: np.ndarray) -> np.ndarray:
        pos, R3 = self.robot.ee_pose(x[:10])
        return self.surface.gap(pos + self.rim @ R3.T)


def substeps_for(scenario: Scenario, robot: Robot, period: float) -> int:
    """RK4 substeps per sensor period: the foot's contact mode ω = √(k/m_ee) resolved at ω h ≤ 0.3."""
    k = max(scenario.surface.stiffness, scenario.surface.tangential_stiffness)
    omega = 1.5 * math.sqrt(k / robot.params.end_effector.mass)
    return max(1, math.ceil(period * omega / 0.3))


def simulate(
    scenario: Scenario | None = None,
    gains: Gains | str | None = None,
    controller: Controller | None = None,
    duration: float | None = None,
    robot: Robot | None = None,
    progress: bool = False,
) -> Result:
    """Run a closed-loop simulation.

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
        controller = paper_controller(gains)
    robot = robot if robot is not None else Robot(scenario.params)
    duration = scenario.duration if duration is None else float(duration)
    if not duration > 0:
        raise ValueError(f"duration: must be > 0, got {duration}")

    if scenario.contact_model == "rigid":
        from spacemanip.rigid_contact import RigidPlant, RigidState, advance_rigid

        plant = RigidPlant(robot, scenario.surface, rim_offsets(robot.params), scenario.surface.restitution)
        fs = RigidState(N_RIM)
        advance = advance_rigid
    else:
        plant = _Plant(robot, scenario.surface)
        fs = FrictionState.empty(N_RIM)
        advance = _advance
    q0, z0 = initial_state(robot, scenario)
    controller.reset(robot, scenario, q0)
    ctrl_rate = getattr(controller, "rate", scenario.rates.manipulator)
    ratio = scenario.rates.force_sensor / ctrl_rate
    if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
        raise ValueError(
            f"controller rate {ctrl_rate} Hz must divide the force sensor's {scenario.rates.force_sensor} Hz"
        )
    per_ctrl = round(ratio)
    h_s = 1.0 / scenario.rates.force_sensor
    n_sub = 1 if scenario.contact_model == "rigid" else substeps_for(scenario, robot, h_s)
    h = h_s / n_sub
    n_samples = math.floor(duration / h_s + 1e-9)

    limits = np.array(
        [robot.params.main_body.torque_limit] * 3 + [robot.params.link1.torque_limit, robot.params.link2.force_limit]
    )
    x = np.concatenate([q0, z0, np.zeros(3)])
    rec = _Recorder(n_samples + 1)
    events: list[Event] = []
    sensor_sum = np.zeros(6)
    u = np.zeros(5)
    saturated = False
    phase = "approach"
    peak = 0.0
    frame = scenario.surface.frame

    def sense(x_: np.ndarray, wrench: np.ndarray):
        """The force sensor's reading (end-effector frame) of the contact wrench (inertial)."""
        _, R3 = robot.ee_pose(x_[:10])
        return np.concatenate([R3.T @ wrench[:3], R3.T @ wrench[3:]]), wrench

    reading, wrench = sense(x, plant.sense(x, u, fs))
    mean_force = scenario.contact_model == "rigid"
    for k in range(n_samples + 1):
        t = k * h_s
        push = np.array([-1.0, -1.0, 1.0]) * (frame @ wrench[:3])  # [along fall line, lateral, into the surface]
        rec.add(t, x, u, saturated, push, fs, phase, plant)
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
            if cmd.phase != phase:
                events.append(Event(t, "phase", f"{phase} → {cmd.phase}"))
                phase = cmd.phase
        impulse_before = x[19:22].copy()
        for j in range(n_sub):
            t_sub = t + j * h
            x, fs = advance(plant, x, u, fs, h, t_sub, events)
            contact = plant.sense(x, u, fs)  # the last substep's is also the sample's
            peak = max(peak, float(scenario.surface.normal @ contact[:3]))
        if not np.all(np.isfinite(x)) or np.max(np.abs(x[10:19])) > 1e3:
            raise SimulationDiverged(f"state diverged at t={t + h_s:.4f} s (max |z| = {np.max(np.abs(x[10:19])):.3g})")
        depth = -plant.gaps(x).min()
        if depth > 0.05:
            raise SimulationDiverged(f"the foot is {depth:.3f} m into the surface at t={t + h_s:.4f} s")
        reading, wrench = sense(x, contact)
        if mean_force:
            # A rigid contact's impacts are impulses: the sensor reports the mean force over its sample.
            impulse_step = (x[19:22] - impulse_before) / h_s
            _, R3 = robot.ee_pose(x[:10])
            reading = np.concatenate([R3.T @ impulse_step, reading[3:]])
            wrench = np.concatenate([impulse_step, wrench[3:]])
        if progress and k % max(1, n_samples // 20) == 0:
            print(f"\rsimulating: {100 * k / n_samples:5.1f} % (t = {t:6.2f} s)", end="", file=sys.stderr)
    if progress:
        print("\rsimulating: 100.0 %                 ", file=sys.stderr)

    from spacemanip.metrics import evaluate

    result = rec.result(scenario, getattr(controller, "gains", None), events, peak)
    result.final_contact_state = fs
    result.metrics = evaluate(result)
    return result


def _advance(plant: _Plant, x, u, fs: FrictionState, h: float, t: float, events: list[Event]):
    """One substep, split at a touchdown or lift-off inside it; then the stick/slip update."""
    before = plant.gaps(x)
    trial = plant.step(x, u, fs, h)
    after = plant.gaps(trial)
    was, now = bool((before < 0).any()), bool((after < 0).any())
    if was != now:
        # Locate the event: the fraction of the substep at which min gap crosses zero.
        lo, hi = 0.0, 1.0
        for _ in range(24):
            mid = 0.5 * (lo + hi)
            touching = bool((plant.gaps(plant.step(x, u, fs, mid * h)) < 0).any())
            lo, hi = (mid, hi) if touching == was else (lo, mid)
        x_event = plant.step(x, u, fs, hi * h)
        events.append(Event(t + hi * h, "touchdown" if now else "lift-off"))
        fs = update_friction(plant.surface, _rim(plant, x_event), fs, N_RIM)
        trial = plant.step(x_event, u, fs, (1.0 - hi) * h) if hi < 1.0 else x_event
    new_fs = update_friction(plant.surface, _rim(plant, trial), fs, N_RIM)
    for i in np.flatnonzero(new_fs.slipping != fs.slipping):
        events.append(Event(t + h, "slip" if new_fs.slipping[i] else "stick", f"rim point {i}"))
    return trial, new_fs


def _rim(plant: _Plant, x: np.ndarray) -> np.ndarray:
    pos, R3 = plant.robot.ee_pose(x[:10])
    return pos + plant.rim @ R3.T


class _Recorder:
    """Pre-allocated time histories."""

    def __init__(self, n: int):
        self.n = 0
        self.t = np.zeros(n)
        self.q = np.zeros((n, 10))
        self.z = np.zeros((n, 9))
        self.u = np.zeros((n, 5))
        self.sat = np.zeros(n, bool)
        self.push = np.zeros((n, 3))
        self.ee = np.zeros((n, 3))
        self.tilt = np.zeros(n)
        self.contacts = np.zeros(n, int)
        self.slipping = np.zeros(n, bool)
        self.slid = np.zeros(n)
        self.phase = np.empty(n, dtype=object)
        self.impulse = np.zeros((n, 3))

    def add(self, t, x, u, sat, push, fs, phase, plant):
        i = self.n
        self.t[i], self.q[i], self.z[i], self.u[i], self.sat[i] = t, x[:10], x[10:19], u, sat
        self.impulse[i] = x[19:22]
        self.push[i] = push
        pos, R3 = plant.robot.ee_pose(x[:10])
        self.ee[i] = pos
        s = plant.surface
        # Signed tilt of the foot's sole from the surface, about the lateral axis.
        sole = R3[:, 2]
        self.tilt[i] = math.atan2(float(np.cross(s.normal, sole) @ s.lateral), float(sole @ s.normal))
        self.contacts[i] = int(fs.touching.sum())
        self.slipping[i] = bool(fs.slipping.any())
        self.slid[i] = float(fs.slid.max())
        self.phase[i] = phase
        self.n += 1

    def result(self, scenario, gains, events, peak) -> Result:
        n = self.n
        return Result(
            scenario=scenario,
            gains=gains,
            t=self.t[:n],
            q=self.q[:n],
            z=self.z[:n],
            commands=self.u[:n],
            saturated=self.sat[:n],
            force=np.stack([self.push[:n, 2], self.push[:n, 0]], axis=1),
            force_lateral=self.push[:n, 1],
            ee_position=self.ee[:n],
            ee_tilt=self.tilt[:n],
            contacts=self.contacts[:n],
            slipping=self.slipping[:n],
            slid=self.slid[:n],
            phase=self.phase[:n].astype(str),
            events=events,
            peak_force=peak,
            contact_impulse=self.impulse[:n],
        )
