"""The naive baseline: the paper's closed loop as a user of sympy and scipy would write it.

Kane's equations from ``sympy.physics.mechanics`` (``tests/kane_reference.py``:
Euler angles, ``lambdify(cse=True)``), the compliant contact in numpy, the
paper's controller (:class:`spacemanip.run.control.PaperController`) called every
control period, and ``scipy.integrate.solve_ivp`` (RK45) from one period to
the next with the command held.  No event location: the touchdown falls
where the adaptive steps put it.  Only ``make bench`` runs it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from spacemanip.config.robot import Robot
from spacemanip.config.scenario import Scenario
from spacemanip.model.contact import rim_offsets
from spacemanip.model.layout import N_RIM
from spacemanip.run.control import Measurement, paper_controller


@dataclass
class NaiveRun:
    t: np.ndarray
    force_normal: np.ndarray  # the push on the surface along its normal, N
    base_position: np.ndarray


def _contact(s, pts, vel, anchor, touching, m_pt):
    """Hunt–Crossley normal force and capped elastic friction at each rim point (forces on the robot)."""
    n = s.normal
    gap = (pts - s.origin) @ n
    rate = vel @ n
    depth = np.maximum(-gap, 0.0)
    fn = np.maximum(s.stiffness / N_RIM * depth + s.damping_coefficient / N_RIM * depth * (-rate), 0.0)
    kt = s.tangential_stiffness / N_RIM
    off = pts - anchor
    off -= np.outer(off @ n, n)
    ft = -kt * off - 2.0 * math.sqrt(kt * m_pt) * (vel - np.outer(rate, n))
    ft[~((fn > 0) & touching)] = 0.0
    mag = np.linalg.norm(ft, axis=1)
    cap = s.friction * fn
    ft *= np.where(mag > cap, cap / np.maximum(mag, 1e-300), 1.0)[:, None]
    return np.outer(fn, n) + ft


def run_naive(scenario: Scenario, kane, rtol: float = 1e-6, atol: float = 1e-9) -> NaiveRun:
    """Simulate ``scenario`` (compliant contact) the naive way; ``kane`` from ``tests.kane_reference``."""
    robot = Robot(scenario.params)
    s = scenario.surface
    rim = rim_offsets(robot.params)
    m_pt = robot.params.end_effector.mass / N_RIM
    limits = np.array(
        [robot.params.main_body.torque_limit] * 3 + [robot.params.link1.torque_limit, robot.params.link2.force_limit]
    )
    q0, z0 = scenario.initial_state(robot)
    controller = paper_controller()
    controller.reset(robot, scenario, q0)
    y = np.concatenate([kane.state_from_quaternion_model(q0), z0])
    anchor, touching = np.zeros((N_RIM, 3)), np.zeros(N_RIM, bool)
    h = 1.0 / scenario.rates.manipulator
    n = math.floor(scenario.duration / h + 1e-9)
    out_f, out_base = np.zeros(n + 1), np.zeros((n + 1, 3))

    def wrench(yk):
        pos, R, v, w = kane.end_effector(yk[:9], yk[9:])
        r = rim @ R.T
        F = _contact(s, pos + r, v + np.cross(w, r), anchor, touching, m_pt)
        return np.concatenate([F.sum(axis=0), np.cross(r, F).sum(axis=0)]), pos + r, R

    def rhs(_t, yk, u):
        f = wrench(yk)[0]
        return np.concatenate(
            [kane.qdot(yk[:9], yk[9:]), np.linalg.solve(kane.mass(yk[:9], yk[9:]), kane.forcing(yk[:9], yk[9:], u, f))]
        )

    for k in range(n + 1):
        f, pts, R = wrench(y)
        out_f[k], out_base[k] = s.normal @ f[:3], y[:3]
        if k == n:
            break
        # The stick/slip bookkeeping at the period's end: new contacts stick where they are.
        gap = (pts - s.origin) @ s.normal
        now = gap < 0
        anchor[now & ~touching] = pts[now & ~touching] - np.outer(gap, s.normal)[now & ~touching]
        touching = now
        w, x, yq, zq = Rotation.from_euler("XYZ", y[3:6]).as_quat()[[3, 0, 1, 2]]
        q = np.concatenate([y[:3], [w, x, yq, zq], y[6:9]])
        cmd = controller.update(k * h, Measurement(k * h, q, y[9:].copy(), R.T @ f[:3], R.T @ f[3:]))
        u = np.clip(cmd.u, -limits, limits)
        y = solve_ivp(rhs, (k * h, (k + 1) * h), y, args=(u,), rtol=rtol, atol=atol).y[:, -1]
    return NaiveRun(np.arange(n + 1) * h, out_f, out_base)
