"""Rigid contact: the end effector held by kinematic constraints with multipliers, Eqs. (3)–(7).

Modes of the foot (a disc of radius ``foot_half_length``):

- ``free``: no contact;
- ``edge``: one rim point on the surface, held in place (λr only: the foot
  can still pivot about it, which is how the compliance turns it flat), or
  sliding with Coulomb friction μλn against its slip;
- ``flat``: the sole on the surface, the paper's constraint: contact point and
  orientation held, multipliers λr and λθ (the generated
  ``constrained_dynamics``); or sliding, the normal and rotations held.

Every constraint is drift-stabilized (Baumgarte, ω_b = 50 rad/s).  A new
contact is an impact: restitution on the normal, plastic along the surface
(within the friction cone).  Contact is left when the normal multiplier would
pull; a flat foot tips onto its edge when the moment it must carry exceeds
``λn · radius``; a stuck contact slides when ``|λt| > μ λn``.

The joints' end stops are one-sided constraints on the joint's coordinate,
``q_j ≤ hi`` (or ``≥ lo``), solved with the contact's rows in one KKT system.
Reaching a stop is an impact with the stop's restitution (``stop_restitution``)
in which the contact keeps its velocity; a slow one (under a tenth of
``stop_speed``) is plastic and the stop holds the joint until its multiplier
would pull.  The generalized force of the compliant stops that ``Q`` carries
(``derive.end_stops``) sees only the Baumgarte residue here and is absorbed by
the multiplier.

The module holds the whole rigid model — plant, impacts, mode transitions
and its simulation loop (:func:`simulate_rigid`) — in one place, which makes
it longer than the others: it is one model, and it stays whole until it is
compiled like the compliant loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial.transform import Rotation

from spacemanip.contact import rim_offsets
from spacemanip.control import Controller, Measurement, actuator_limits, controller_command
from spacemanip.layout import DIVERGED_SPEED, JOINT_STOPS, N_RIM, TOO_DEEP
from spacemanip.native import sensor_offset
from spacemanip.progress import progress_bar
from spacemanip.results import Event, Result, SimulationDiverged, result_from_records, stop_detail
from spacemanip.robot import Robot
from spacemanip.scenario import Scenario

__all__ = ["RigidPlant", "RigidState", "advance_rigid", "rk4_step", "simulate_rigid"]

BAUMGARTE = 50.0  # rad/s: constraint drift decays in ~20 ms, ω_b h = 0.05 at 1 kHz
STICK_SPEED = 1e-6  # m/s: a sliding contact slower than this sticks again
BOUNCE_SPEED = 5e-3  # m/s: slower impacts are plastic; else a foot pushed at 3 N re-bounces every step (Zeno)
STOP_BOUNCE = 0.1  # of a stop's stop_speed: slower stop impacts are plastic, for the same reason
EVENTS_PER_STEP = 8  # impacts located inside one step at most; a later one waits for the next step


def _point_map(r: np.ndarray) -> np.ndarray:
    """3×6: the velocity of the point ``r`` off the contact point from the twist, ``v + ω × r``."""
    return np.hstack([np.eye(3), np.cross(np.eye(3), r).T])


def rk4_step(derivative, x: np.ndarray, u: np.ndarray, state, h: float) -> np.ndarray:
    """One classical RK4 step of ``ẋ = derivative(x, u, state)``, the base quaternion renormalized after it.

    The rigid loop's own integrator: its derivative is a mode-dependent KKT
    solve in Python, so it cannot use the generated substep of the compliant
    loop (``derive/closed_loop.py``'s ``rk4``) until the rigid model is compiled too.

    Parameters
    ----------
    derivative
        Ẋ(x, u, state).
    x, u, state
        Held over the step.
    h
        The step, s.
    """
    k1 = derivative(x, u, state)
    k2 = derivative(x + 0.5 * h * k1, u, state)
    k3 = derivative(x + 0.5 * h * k2, u, state)
    k4 = derivative(x + h * k3, u, state)
    out = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    out[3:7] /= np.linalg.norm(out[3:7])
    return out


@dataclass
class RigidState:
    """The contact mode, where it is anchored and the bookkeeping the metrics read.

    Parameters
    ----------
    n_rim
        Rim points.
    mode, point
        Free, edge (on rim point ``point``) or flat.
    sliding, slide_direction
        Whether the contact slides, and which way.
    anchor, anchor_rotation
        Where the contact is held.
    slid_total
        M slid so far.
    impulses
        (t, |impulse|) of each impact.
    stops
        The joints held at a stop.
    """

    n_rim: int
    mode: str = "free"  # free | edge | flat
    point: int = -1  # the rim point of an edge contact
    sliding: bool = False
    anchor: np.ndarray = field(default_factory=lambda: np.zeros(3))
    anchor_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    slide_direction: np.ndarray = field(default_factory=lambda: np.zeros(3))
    slid_total: float = 0.0
    impulses: list = field(default_factory=list)
    stops: tuple[tuple[int, int], ...] = ()  # joints held at a stop: (index in JOINT_STOPS, +1 upper / −1 lower)

    @property
    def touching(self) -> np.ndarray:
        out = np.zeros(self.n_rim, bool)
        if self.mode == "flat":
            out[:] = True
        elif self.mode == "edge":
            out[self.point] = True
        return out

    @property
    def slipping(self) -> np.ndarray:
        return self.touching & self.sliding

    @property
    def slid(self) -> np.ndarray:
        return np.full(self.n_rim, self.slid_total)


class RigidPlant:
    """The robot against a rigid surface, for :func:`spacemanip.simulation.simulate`.

    Parameters
    ----------
    robot
        The robot.
    surface
        The plane.
    rim
        The foot's rim points, end-effector frame.
    restitution
        Of the surface's impacts.
    """

    def __init__(self, robot: Robot, surface, rim: np.ndarray, restitution: float):
        self.robot = robot
        self.surface = surface
        self.rim = rim
        self.restitution = restitution
        self.radius = float(np.linalg.norm(rim[0]))
        # Per joint: coordinate index in q, rate index in z, travel, restitution and plastic speed of its stops.
        self.joints = []
        for _, section, travel, iq, iz in JOINT_STOPS:
            j = getattr(robot.params, section)
            self.joints.append((iq, iz, getattr(j, travel), j.stop_restitution, STOP_BOUNCE * j.stop_speed))

    # ------------------------------------------------------------ geometry
    def _kinematics(self, q, z):
        pos, R3 = self.robot.ee_pose(q)
        J = self.robot.ee_jacobian(q)
        return pos, R3, J, J @ z

    def gaps(self, x: np.ndarray) -> np.ndarray:
        pos, R3 = self.robot.ee_pose(x[:10])
        return self.surface.gap(pos + self.rim @ R3.T)

    def _rows(self, st: RigidState, pos, R3, twist):
        """Constraint rows G (k×6 on the twist), force map D (k×6), acceleration bias and position error."""
        n = self.surface.normal
        mu = self.surface.friction
        omega = twist[3:]
        if st.mode == "edge":
            r = R3 @ self.rim[st.point]
            P = _point_map(r)
            bias_extra = np.cross(omega, np.cross(omega, r))
            p = pos + r
            if st.sliding:
                G = n[None] @ P
                D = (n - mu * st.slide_direction)[None] @ P
                return G, D, n @ bias_extra, np.array([self.surface.gap(p)])
            return P, P, bias_extra, p - st.anchor
        # flat
        E = R3 @ st.anchor_rotation.T
        rot_err = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
        if st.sliding:
            G = np.zeros((4, 6))
            G[0, :3] = n
            G[1:, 3:] = np.eye(3)
            D = G.copy()
            D[0, :3] = n - mu * st.slide_direction
            return G, D, np.zeros(4), np.concatenate([[self.surface.gap(pos)], rot_err])
        return np.eye(6), np.eye(6), np.zeros(6), np.concatenate([pos - st.anchor, rot_err])

    # ------------------------------------------------------------ dynamics
    def solve(self, x: np.ndarray, u: np.ndarray, st: RigidState):
        """ż and the constraint's wrench on the end effector at its contact point (inertial)."""
        zdot, wrench, _ = self.solve_all(x, u, st)
        return zdot, wrench

    def solve_all(self, x: np.ndarray, u: np.ndarray, st: RigidState):
        """ż, the contact's wrench (inertial) and the stops' generalized forces (one per ``st.stops``)."""
        q, z = x[:10], x[10:19]
        robot = self.robot
        if st.mode == "free" and not st.stops:
            return robot.forward_dynamics(q, z, u), np.zeros(6), np.zeros(0)
        E, a_stop = self._stop_rows(q, z, st)
        if st.mode == "free":
            zdot, lam = self.kkt(q, z, u, np.zeros((0, 9)), np.zeros((0, 9)), np.zeros(0), E, a_stop)
            return zdot, np.zeros(6), lam
        pos, R3, J, twist = self._kinematics(q, z)
        G, D, bias_extra, err = self._rows(st, pos, R3, twist)
        a_stab = -2.0 * BAUMGARTE * (G @ twist) - BAUMGARTE**2 * err
        if st.mode == "flat" and not st.sliding and not st.stops:
            # The paper's constraint: the generated constrained dynamics of Eqs. (3)–(7).
            zdot, lam = robot.constrained_dynamics(q, z, u, a_stab)
            return zdot, np.concatenate([R3 @ lam[:3], R3 @ lam[3:]]), np.zeros(0)
        Jb = robot.ee_bias_acceleration(q, z)
        k = G.shape[0]
        zdot, lam = self.kkt(q, z, u, G @ J, D @ J, a_stab - G @ Jb - bias_extra, E, a_stop)
        return zdot, D.T @ lam[:k], lam[k:]

    def _stop_rows(self, q, z, st: RigidState):
        """Rows on ż of the held stops and their drift-stabilized accelerations."""
        E = np.zeros((len(st.stops), 9))
        a = np.zeros(len(st.stops))
        for r, (j, side) in enumerate(st.stops):
            iq, iz, (lo, hi), _, _ = self.joints[j]
            E[r, iz] = 1.0
            a[r] = -2.0 * BAUMGARTE * z[iz] - BAUMGARTE**2 * (q[iq] - (hi if side > 0 else lo))
        return E, a

    def kkt(self, q, z, u, C, Dz, rhs, E=None, a_stop=None):
        """Solve ``M ż = Q − h + Dzᵀ λc + Eᵀ λs`` with ``C ż = rhs`` and ``E ż = a_stop``; return ż and ``[λc, λs]``.

        ``C`` and ``Dz`` are the contact's rows on ż (``G J`` and ``D J``:
        ``D ≠ G`` for a sliding contact, whose normal multiplier also pushes
        ``μ λn`` against the slip), ``E`` the held stops' rows.
        """
        if E is not None and len(E):
            C, Dz, rhs = np.vstack([C, E]), np.vstack([Dz, E]), np.concatenate([rhs, a_stop])
        robot = self.robot
        M = robot.mass_matrix(q)
        free = robot.generalized_force(q, z, u) - robot.bias(q, z)
        L = np.linalg.cholesky(M)
        Y = np.linalg.solve(L.T, np.linalg.solve(L, np.column_stack([Dz.T, free])))
        A = C @ Y[:, :-1]
        lam = np.linalg.solve(A, rhs - C @ Y[:, -1])
        return Y[:, -1] + Y[:, :-1] @ lam, lam

    def derivative(self, x, u, st):
        q, z = x[:10], x[10:19]
        zdot, wrench = self.solve(x, u, st)
        return np.concatenate([self.robot.qdot(q, z), zdot, wrench[:3]])

    def step(self, x, u, st, h):
        return rk4_step(self.derivative, x, u, st, h)

    def sense(self, x, u, st):
        """The constraint wrench (inertial) at state ``x`` under the held command ``u``."""
        return self.solve(x, u, st)[1]

    # ------------------------------------------------------------ impacts
    def impact(self, x: np.ndarray, st: RigidState, mode: str, point: int, t: float) -> tuple[np.ndarray, RigidState]:
        """Apply the impulse of a new contact and return the state after it and the new mode."""
        q, z = x[:10], x[10:19]
        pos, R3, J, twist = self._kinematics(q, z)
        n = self.surface.normal
        new = RigidState(
            self.rim.shape[0], mode=mode, point=point, slid_total=st.slid_total, impulses=st.impulses, stops=st.stops
        )
        if mode == "edge":
            r = R3 @ self.rim[point]
            G = _point_map(r)
            v = G @ twist
            vn = float(v @ n)
            e = self.restitution if -vn > BOUNCE_SPEED else 0.0
            target = -e * vn * n
        else:
            G = np.eye(6)
            v = G @ twist
            target = np.zeros(6)
        M = self.robot.mass_matrix(q)
        # The held stops keep their joints still through the impact: extra rows with a zero target.
        E, _ = self._stop_rows(q, z, st)
        C = np.vstack([G @ J, E])
        Lam_all = np.linalg.solve(C @ np.linalg.solve(M, C.T), np.concatenate([target - v, -E @ z]))
        Lam = Lam_all[: G.shape[0]]
        if mode == "edge":
            ln = float(Lam @ n)
            lt = Lam - ln * n
            if np.linalg.norm(lt) > self.surface.friction * ln:  # outside the cone: slide during the impact
                lt *= self.surface.friction * ln / np.linalg.norm(lt)
                Lam = ln * n + lt
                Lam_all = np.concatenate([Lam, Lam_all[G.shape[0] :]])
        dz = np.linalg.solve(M, C.T @ Lam_all)
        out = x.copy()
        out[10:19] = z + dz
        out[19:22] += (G.T @ Lam)[:3]  # the impulse counts in the surface's impulse on the robot
        new.impulses.append((t, float(np.linalg.norm((G.T @ Lam)[:3]))))
        pos, R3 = self.robot.ee_pose(q)
        if mode == "edge":
            p = pos + R3 @ self.rim[point]
            new.anchor = p - self.surface.gap(p) * n
            if e > 0.0:
                new.mode, new.point = "free", -1  # it bounces
        else:
            new.anchor = pos - self.surface.gap(pos) * n
            sole = R3[:, 2]
            axis = np.cross(sole, n)
            s = np.linalg.norm(axis)
            # Hold the sole exactly on the surface: the orientation at the impact turned by its tilt.
            tilt = axis / s * math.atan2(s, float(sole @ n)) if s > 1e-15 else np.zeros(3)
            new.anchor_rotation = Rotation.from_rotvec(tilt).as_matrix() @ R3
        return out, new

    def stop_crossed(self, x: np.ndarray, st: RigidState) -> tuple[int, int] | None:
        """The first joint (index, side) past an end of its travel that no stop holds yet, or None."""
        held = {j for j, _ in st.stops}
        for j, (iq, _, (lo, hi), _, _) in enumerate(self.joints):
            if j not in held and not lo <= x[iq] <= hi:
                return j, 1 if x[iq] > hi else -1
        return None

    def stop_impact(self, x: np.ndarray, st: RigidState, joint: int, side: int) -> tuple[np.ndarray, RigidState, str]:
        """A joint reaching its stop: the impulse that reverses its rate with the stop's restitution.

        The contact's rows (as ``st.mode`` holds them) and the stops already
        held keep their velocities through the impact; the impulse is a
        generalized impulse on the joints alone, so momentum is unchanged.
        """
        q, z = x[:10], x[10:19]
        _, iz, _, e, plastic = self.joints[joint]
        rows, target = [], []
        if st.mode != "free":
            pos, R3, J, twist = self._kinematics(q, z)
            G = self._rows(st, pos, R3, twist)[0]
            rows.append(G @ J)
            target.append(G @ twist)
        E, _ = self._stop_rows(q, z, st)
        rows.append(E)
        target.append(np.zeros(len(E)))
        v = float(z[iz])
        bounces = abs(v) > plastic
        rows.append(np.eye(9)[iz][None])
        target.append([-e * v if bounces else 0.0])
        C = np.vstack(rows)
        M = self.robot.mass_matrix(q)
        Lam = np.linalg.solve(C @ np.linalg.solve(M, C.T), np.concatenate(target) - C @ z)
        out = x.copy()
        out[10:19] = z + np.linalg.solve(M, C.T @ Lam)
        new = replace(st, stops=st.stops if bounces else (*st.stops, (joint, side)))
        return out, new, f"at {abs(v):.3g} {'m/s' if iz == 3 else 'rad/s'}" + (", bounced" if bounces else "")

    # ------------------------------------------------------------ transitions
    def transition(self, x, u, st: RigidState, t: float, events: list) -> RigidState:
        """Leave contact, tip, slide or stick, from the multipliers at the end of a step."""
        if st.stops:
            _, _, lam = self.solve_all(x, u, st)
            keep = tuple(held for held, f in zip(st.stops, lam) if held[1] * f <= 0.0)  # a stop only pushes
            for j, side in set(st.stops) - set(keep):
                events.append(Event(t, "end stop left", stop_detail(j, side > 0)))
            st = replace(st, stops=keep)
        if st.mode == "free":
            return st

        q, z = x[:10], x[10:19]
        wrench = self.sense(x, u, st)
        n = self.surface.normal
        f = wrench[:3]
        fn = float(f @ n)
        ft = f - fn * n
        pos, R3, _, twist = self._kinematics(q, z)
        if fn < 0.0:
            events.append(Event(t, "lift-off", st.mode))
            return RigidState(st.n_rim, slid_total=st.slid_total, impulses=st.impulses, stops=st.stops)
        r = R3 @ self.rim[st.point] if st.mode == "edge" else np.zeros(3)
        v = twist[:3] + np.cross(twist[3:], r)
        vt = v - (v @ n) * n
        if st.mode == "flat":
            m = wrench[3:]
            m_tilt = m - (m @ n) * n
            if np.linalg.norm(m_tilt) > self.radius * fn:
                towards = np.cross(n, m_tilt)
                rim_world = self.rim @ R3.T
                i = int(np.argmax(rim_world @ towards))
                events.append(Event(t, "tip", f"onto rim point {i}"))
                p = pos + rim_world[i]
                return RigidState(
                    st.n_rim,
                    "edge",
                    i,
                    anchor=p - self.surface.gap(p) * n,
                    slid_total=st.slid_total,
                    impulses=st.impulses,
                    stops=st.stops,
                )
        new = replace(st)
        if not st.sliding and np.linalg.norm(ft) > self.surface.friction * fn:
            speed = np.linalg.norm(vt)
            new.sliding = True
            new.slide_direction = vt / speed if speed > 1e-12 else -ft / np.linalg.norm(ft)
            events.append(Event(t, "slip", st.mode))
        elif st.sliding:
            if np.linalg.norm(vt) < STICK_SPEED or vt @ st.slide_direction < 0.0:
                new.sliding = False
                p = pos + r
                new.anchor = p - self.surface.gap(p) * n
                events.append(Event(t, "stick", st.mode))
            else:
                new.slide_direction = vt / np.linalg.norm(vt)
        return new

    def slide_increment(self, x_before, x_after, st: RigidState) -> float:
        if not st.sliding or st.mode == "free":
            return 0.0
        r_idx = st.point if st.mode == "edge" else None

        def point(x):
            pos, R3 = self.robot.ee_pose(x[:10])
            return pos + (R3 @ self.rim[r_idx] if r_idx is not None else 0.0)

        d = point(x_after) - point(x_before)
        return float(np.linalg.norm(d - (d @ self.surface.normal) * self.surface.normal))


def _locate(plant: RigidPlant, x, u, st, h, crossed) -> float:
    """The fraction of a step at which ``crossed(x)`` first becomes true (bisection to 1e-7)."""
    lo, hi = 0.0, 1.0
    for _ in range(24):
        mid = 0.5 * (lo + hi)
        if crossed(plant.step(x, u, st, mid * h)):
            hi = mid
        else:
            lo = mid
    return hi


def advance_rigid(plant: RigidPlant, x, u, st: RigidState, h: float, t: float, events: list):
    """One step of the rigid plant, split at each impact inside it: a new contact, or a joint reaching a stop.

    Parameters
    ----------
    plant
        The rigid plant.
    x, u
        The state and the held command.
    st
        The contact's mode.
    h, t
        The step and its start, s.
    events
        Where the step's events go.
    """
    x_start, st_start = x, st
    done = 0.0  # the fraction of the step already taken
    for _ in range(EVENTS_PER_STEP):
        rest = (1.0 - done) * h
        trial = plant.step(x, u, st, rest)
        contact = _contact_crossing(plant, st)
        candidates = []
        if contact is not None and contact(trial):
            candidates.append((_locate(plant, x, u, st, rest, contact), "contact"))
        if plant.stop_crossed(trial, st) is not None:
            held = st

            def crossed(y, held=held):
                return plant.stop_crossed(y, held) is not None

            candidates.append((_locate(plant, x, u, st, rest, crossed), "stop"))
        if not candidates:
            break
        frac, kind = min(candidates)
        x = plant.step(x, u, st, frac * rest)
        t_event = t + done * h + frac * rest
        if kind == "stop":
            joint, side = plant.stop_crossed(x, st)
            x, st, detail = plant.stop_impact(x, st, joint, side)
            events.append(Event(t_event, "end stop", f"{stop_detail(joint, side > 0)}, {detail}"))
        elif st.mode == "free":
            i = int(np.argmin(plant.gaps(x)))
            x, st = plant.impact(x, st, "edge", i, t_event)
            impulse = st.impulses[-1][1]
            detail = f"rim point {i}, impulse {impulse:.3g} N s" + (", bounced" if st.mode == "free" else "")
            events.append(Event(t_event, "touchdown", detail))
        else:
            x, st = plant.impact(x, st, "flat", -1, t_event)
            events.append(Event(t_event, "flat", "sole on the surface"))
        done += frac * (1.0 - done)
        if done >= 1.0:
            trial = x
            break
    else:
        trial = plant.step(x, u, st, (1.0 - done) * h)
    new_st = plant.transition(trial, u, st, t + h, events)
    new_st.slid_total += plant.slide_increment(x_start, trial, st_start)
    return trial, new_st


def _contact_crossing(plant: RigidPlant, st: RigidState):
    """The test that a step made a new contact: any rim point below the surface (free), another one (edge)."""
    if st.mode == "free":
        return lambda y: plant.gaps(y).min() < 0.0
    if st.mode == "edge":
        others = np.arange(plant.rim.shape[0]) != st.point
        return lambda y: plant.gaps(y)[others].min() < 0.0
    return None


def simulate_rigid(scenario: Scenario, controller: Controller, duration: float, robot: Robot, progress: bool) -> Result:
    """The rigid contact model: a Python loop, one step per sensor sample (:func:`spacemanip.simulate` calls it).

    Parameters
    ----------
    scenario
        The case.
    controller
        Any :class:`~spacemanip.control.Controller`.
    duration
        Simulated time, s.
    robot
        Its robot.
    progress
        Show a progress bar.
    """
    plant = RigidPlant(robot, scenario.surface, rim_offsets(robot.params), scenario.surface.restitution)
    fs = RigidState(N_RIM)
    q0, z0 = scenario.initial_state(robot)
    controller.reset(robot, scenario, q0)
    per_ctrl = scenario.rates.samples_per(getattr(controller, "rate", scenario.rates.manipulator))
    h_s = 1.0 / scenario.rates.force_sensor
    n_samples = math.floor(duration / h_s + 1e-9)

    limits = actuator_limits(robot.params)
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
    with progress_bar(n_samples, "samples", progress) as bar:
        for k in range(n_samples + 1):
            t = k * h_s
            rec.add(t, x, u, saturated, wrench[:3], fs, phase)
            if k == n_samples:
                break
            sensor_sum += reading + sensor_offset(scenario.sensor, k)
            if k % per_ctrl == 0:
                avg = sensor_sum / (1 if k == 0 else per_ctrl)
                sensor_sum[:] = 0.0
                m = Measurement(t, x[:10].copy(), x[10:19].copy(), avg[:3], avg[3:])
                cmd = controller_command(controller, t, m)
                raw = np.asarray(cmd.u, dtype=float)
                u = np.clip(raw, -limits, limits)
                saturated = bool(np.any(np.abs(raw) > limits))
                events.extend(Event(t, kind, detail) for kind, detail in cmd.events)
                if k == 0:  # the controller's own first label names the start
                    phase = rec.phase[0] = cmd.phase
                elif cmd.phase != phase:
                    events.append(Event(t, "phase", f"{phase} → {cmd.phase}"))
                    phase = cmd.phase
            impulse_before = x[19:22].copy()
            x, fs = advance_rigid(plant, x, u, fs, h_s, t, events)
            contact = plant.sense(x, u, fs)
            peak = max(peak, float(scenario.surface.normal @ contact[:3]))
            if not np.all(np.isfinite(x)) or np.max(np.abs(x[10:19])) > DIVERGED_SPEED:
                raise SimulationDiverged(
                    f"state diverged at t={t + h_s:.4f} s (max |z| = {np.max(np.abs(x[10:19])):.3g})"
                )
            depth = -plant.gaps(x).min()
            if depth > TOO_DEEP:
                raise SimulationDiverged(f"the foot is {depth:.3f} m into the surface at t={t + h_s:.4f} s")
            # A rigid contact's impacts are impulses: the sensor reports the mean force over its sample.
            impulse_step = (x[19:22] - impulse_before) / h_s
            _, R3 = robot.ee_pose(x[:10])
            reading = np.concatenate([R3.T @ impulse_step, R3.T @ contact[3:]])
            wrench = np.concatenate([impulse_step, contact[3:]])
            bar.update(1)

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
        return result_from_records(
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
