"""Loop transfer functions: the paper's reduced models (Eqs. 11 and 14) and the exact linearization.

Every loop is broken at the plant input and returned as a discrete-time
python-control system ``L(z)`` with negative feedback meaning stability of
``L / (1 + L)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np

from spacemanip.control import Gains
from spacemanip.linearization import LinearLoop


def pi_controller(kp: float, ki: float, dt: float) -> ct.StateSpace:
    """The PI of Eqs. (8)–(9) as sampled: ``Kp + Ki T / (z − 1)`` (the integral updated after use)."""
    return ct.tf2ss(ct.tf([kp, ki * dt - kp], [1.0, -1.0], dt))


def delay(samples: int, dt: float) -> ct.StateSpace:
    """``z^-samples``: a sensor's transport delay in whole samples."""
    if samples == 0:
        return ct.ss([], [], [], [[1.0]], dt)
    A = np.eye(samples, k=-1)
    B = np.zeros((samples, 1))
    B[0, 0] = 1.0
    C = np.zeros((1, samples))
    C[0, -1] = 1.0
    return ct.ss(A, B, C, [[0.0]], dt)


def plant(loop: LinearLoop) -> ct.StateSpace:
    """A :class:`~spacemanip.linearization.LinearLoop` as a python-control system."""
    return ct.ss(loop.A, loop.B, loop.C, loop.D, loop.dt)


def force_loop(P: ct.StateSpace, gains: Gains, sensor_delay: int = 0) -> ct.StateSpace:
    """``L(z) = C_PI(z) z^-d P(z)`` for the normal force (P: commanded push w_n → measured F_n)."""
    dt = P.dt
    return pi_controller(gains.normal_kp, gains.normal_ki, dt) * delay(sensor_delay, dt) * P


def attitude_loop(P: ct.StateSpace, gains: Gains, sensor_delay: int = 0) -> ct.StateSpace:
    """``L(z) = [KPθ, KDθ] z^-d P(z)`` for Eq. (12) (P: base torque → attitude error and rate)."""
    dt = P.dt
    pd = ct.ss([], [], [], [[gains.attitude_kp, gains.attitude_kd]], dt)
    d = delay(sensor_delay, dt)
    return pd * ct.append(d, d) * P


def paper_force_plant(dt: float) -> ct.StateSpace:
    """Eq. (11): the manipulator produces the commanded push; the sensor sees it one sample later.

    With the linear joint's force transmitted straight to the surface (a rigid
    contact, or any surface at frequencies well below its contact mode), the
    force loop is ``F_k = w_{k−1}``: ``P(z) = z⁻¹``.
    """
    return delay(1, dt)


def paper_attitude_plant(inertia: float, dt: float) -> ct.StateSpace:
    """Eq. (14): ``K33 ω̇ = τ`` about one axis, held over the attitude period; outputs θ and ω."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0 / inertia]])
    return ct.c2d(ct.ss(A, B, np.eye(2), np.zeros((2, 1))), dt, "zoh")


@dataclass(frozen=True)
class Margins:
    """Stability margins of one loop: gain margin (dB), phase margin (deg), delay margin (s), crossovers (rad/s)."""

    gm_db: float
    pm_deg: float
    delay_margin_s: float
    w_gain_crossover: float
    w_phase_crossover: float
    stable: bool
    closed_loop_poles: np.ndarray

    def meets(self, gm_db: float, pm_deg: float, delay_margin_s: float) -> bool:
        return bool(
            self.stable and self.gm_db >= gm_db and self.pm_deg >= pm_deg and self.delay_margin_s >= delay_margin_s
        )


def frequencies(dt: float, w_min: float, n: int = 3000) -> np.ndarray:
    """A log grid from ``w_min`` to the Nyquist frequency π/dt."""
    return np.logspace(np.log10(w_min), np.log10(np.pi / dt * 0.999), n)


def margins(L: ct.StateSpace, w_min: float, drift_rate: float = 0.0) -> Margins:
    """python-control's margins of ``L`` over [w_min, π/T], with closed-loop stability.

    Below ``w_min`` the push has ended, and the free-floating base's drift
    makes the linearization meaningless there.  Closed-loop modes growing
    slower than ``drift_rate`` (1/s) are that drift (the base receding under
    the push changes the push's lever arm), not an instability of the loop.
    """
    if not np.all(np.isfinite(L.A)):  # a lifted inner loop that was unstable already
        return Margins(-math.inf, -math.inf, 0.0, math.nan, math.nan, False, np.array([math.inf]))
    om = frequencies(L.dt, w_min)
    gm, pm, _, wpc, wgc, _ = ct.stability_margins(ct.frd(L, om))
    # The grid stops short of π/T; a phase crossover exactly there (a pure delay's) is checked apart.
    at_nyquist = complex(np.squeeze(L(-1.0)))
    if at_nyquist.real < 0 and abs(at_nyquist.imag) <= 1e-9 * max(abs(at_nyquist), 1e-300):
        if not np.isfinite(gm) or -1.0 / at_nyquist.real < gm:
            gm, wpc = -1.0 / at_nyquist.real, np.pi / L.dt
    gm_db = float(20 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else float("inf")
    pm = float(pm) if np.isfinite(pm) else float("inf")
    wgc = float(wgc) if np.isfinite(wgc) else float("nan")
    dm = np.deg2rad(pm) / wgc if np.isfinite(pm) and np.isfinite(wgc) and wgc > 0 else float("inf")
    cl = ct.feedback(L, 1)
    poles = cl.poles()
    growth = np.log(np.maximum(np.abs(poles), 1e-300)) / L.dt
    stable = bool(np.all(growth <= drift_rate + 1e-9))
    return Margins(gm_db, pm, float(dm), wgc, float(wpc) if np.isfinite(wpc) else float("nan"), stable, poles)
