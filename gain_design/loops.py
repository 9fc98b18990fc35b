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

from spacemanip.config.gains import Gains, load_gains
from spacemanip.gain_design.linearization import LinearLoop, linearize, operating_point

__all__ = [
    "Margins",
    "attitude_loop",
    "delay",
    "force_loop",
    "frequencies",
    "linear_loops",
    "loop_frd",
    "margins",
    "paper_attitude_plant",
    "paper_force_plant",
    "pi_controller",
    "state_space",
    "valid_band",
]


def pi_controller(kp: float, ki: float, dt: float) -> ct.StateSpace:
    """The PI of Eqs. (8)–(9) as sampled: ``Kp + Ki T / (z − 1)`` (the integral updated after use).

    Parameters
    ----------
    kp, ki
        The gains.
    dt
        The period, s.
    """
    return ct.tf2ss(ct.tf([kp, ki * dt - kp], [1.0, -1.0], dt))


def delay(samples: int, dt: float) -> ct.StateSpace:
    """``z^-samples``: a sensor's transport delay in whole samples.

    Parameters
    ----------
    samples
        How many.
    dt
        The period, s.
    """
    if samples == 0:
        return ct.ss([], [], [], [[1.0]], dt)
    A = np.eye(samples, k=-1)
    B = np.zeros((samples, 1))
    B[0, 0] = 1.0
    C = np.zeros((1, samples))
    C[0, -1] = 1.0
    return ct.ss(A, B, C, [[0.0]], dt)


def state_space(loop: LinearLoop, name: str = "plant") -> ct.StateSpace:
    """A :class:`~spacemanip.gain_design.linearization.LinearLoop` as a python-control system, its signals named.

    Parameters
    ----------
    loop
        The linearization's plant.
    name
        The system's name.
    """
    return ct.ss(
        loop.A,
        loop.B,
        loop.C,
        loop.D,
        loop.dt,
        inputs=list(loop.inputs),
        outputs=list(loop.outputs),
        states=list(loop.states),
        name=name,
    )


def _labels(P: ct.StateSpace, prefix: str) -> list[str]:
    """State names of ``P`` where it has them (python-control numbers the states of a product)."""
    named = P.state_labels if not P.state_labels[0].startswith("x[") else [f"{prefix}_x[{i}]" for i in range(P.nstates)]
    return list(named)


def force_loop(P: ct.StateSpace, gains: Gains, sensor_delay: int = 0) -> ct.StateSpace:
    """``L(z) = C_PI(z) z^-d P(z)`` for the normal force (P: commanded push w_n → measured F_n).

    Named: input ``w_n`` (the loop broken at the plant input), output
    ``w_n_fb`` (what the PI of the measured force feeds back), states the
    plant's, the sensor delay's and the PI's integrator.

    Parameters
    ----------
    P
        The force plant.
    gains
        Its ``normal_kp``, ``normal_ki``.
    sensor_delay
        Whole samples of sensor delay.
    """
    dt = P.dt
    L = pi_controller(gains.normal_kp, gains.normal_ki, dt) * delay(sensor_delay, dt) * P
    states = [*_labels(P, "plant"), *(f"sensor_delay[{i}]" for i in range(sensor_delay)), "pi_integral"]
    L.update_names(inputs=["w_n"], outputs=["w_n_fb"], states=states, name="force_loop")
    return L


def attitude_loop(P: ct.StateSpace, gains: Gains, sensor_delay: int = 0) -> ct.StateSpace:
    """``L(z) = [KPθ, KDθ] z^-d P(z)`` for Eq. (12) (P: base torque → attitude error and rate).

    Named: input ``tau0_y``, output ``tau0_y_fb`` (the PD's torque from the
    measured attitude error and rate), states the plant's and the delays'.

    Parameters
    ----------
    P
        The attitude plant.
    gains
        Its ``attitude_kp``, ``attitude_kd``.
    sensor_delay
        Whole samples of sensor delay.
    """
    dt = P.dt
    pd = ct.ss([], [], [], [[gains.attitude_kp, gains.attitude_kd]], dt)
    d = delay(sensor_delay, dt)
    L = pd * ct.append(d, d) * P
    delays = [f"{y}_delay[{i}]" for y in ("theta_y", "omega_y") for i in range(sensor_delay)]
    L.update_names(
        inputs=["tau0_y"], outputs=["tau0_y_fb"], states=[*_labels(P, "plant"), *delays], name="attitude_loop"
    )
    return L


def valid_band(scenario, loop: str) -> tuple[float, float]:
    """rad/s where a loop's linearization means something: from the push's length to the loop's Nyquist rate.

    Below ``2π/T_push`` (force) or ``π/T_push`` (attitude: its crossover sits
    lower) the push is over before a cycle is; there the free-floating base's
    drift (modes at z ≈ 1: the base receding under the push, its lever arm
    changing) dominates the state-space model, and python-control's margins of
    the whole state space find crossings there that mean nothing.  Give
    python-control :func:`loop_frd` instead: the loop over this band.

    Parameters
    ----------
    scenario
        The case (its push and rates).
    loop
        ``"force"`` or ``"attitude"``.
    """
    rate = scenario.rates.manipulator if loop == "force" else scenario.rates.attitude
    low = (2.0 if loop == "force" else 1.0) * math.pi / scenario.push_duration
    return low, math.pi * rate


def loop_frd(L: ct.StateSpace, band: tuple[float, float], n: int = 3000) -> ct.FrequencyResponseData:
    """``L`` as a python-control FRD over ``band``, log-spaced up to the Nyquist frequency π/T and one point past it.

    Past π/T a discrete loop's response is the mirror image of the one just
    below (complex conjugate), so python-control's interpolation sees a phase
    crossover at π/T itself (a pure delay's) that a grid stopping there misses.
    """
    top = np.pi / L.dt
    omega = np.logspace(np.log10(band[0]), np.log10(min(band[1], top)), n)
    if band[1] >= top:
        omega = np.append(omega, top * 1.0005)
    return ct.frd(L, omega)


def linear_loops(scenario, gains: Gains | None = None, sensor_delay: int = 0) -> dict[str, ct.StateSpace]:
    """The report's loops for one surface, as named python-control systems.

    Parameters
    ----------
    scenario
        The case (its surface, rates and push); the loops are linearized at a
        pushing state of its nonlinear run (:func:`spacemanip.gain_design.linearization.operating_point`).
    gains
        The controller's gains (``data/gains.toml`` when None).
    sensor_delay
        Whole samples of force-sensor delay in the loops.

    Returns
    -------
    dict
        ``force`` and ``attitude``: the open loops ``L(z)`` broken at the
        plant input (negative feedback: ``ct.feedback(L)`` is the closed
        loop); ``force_plant`` and ``attitude_plant``: the plants alone.
        Margins: ``ct.stability_margins(loop_frd(L, valid_band(scenario, name)))``.
    """
    gains = gains if gains is not None else load_gains()
    lin = linearize(operating_point(scenario, gains))
    Pf, Pa = state_space(lin["force"], "force_plant"), state_space(lin["attitude"], "attitude_plant")
    return {
        "force": force_loop(Pf, gains, sensor_delay),
        "attitude": attitude_loop(Pa, gains, sensor_delay),
        "force_plant": Pf,
        "attitude_plant": Pa,
    }


def paper_force_plant(dt: float) -> ct.StateSpace:
    """Eq. (11): the manipulator produces the commanded push; the sensor sees it one sample later.

    With the linear joint's force transmitted straight to the surface (a rigid
    contact, or any surface at frequencies well below its contact mode), the
    force loop is ``F_k = w_{k−1}``: ``P(z) = z⁻¹``.

    Parameters
    ----------
    dt
        The manipulator period, s.
    """
    return delay(1, dt)


def paper_attitude_plant(inertia: float, dt: float) -> ct.StateSpace:
    """Eq. (14): ``K33 ω̇ = τ`` about one axis, held over the attitude period; outputs θ and ω.

    Parameters
    ----------
    inertia
        K33 about the axis, kg m².
    dt
        The attitude period, s.
    """
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0 / inertia]])
    return ct.c2d(ct.ss(A, B, np.eye(2), np.zeros((2, 1))), dt, "zoh")


@dataclass(frozen=True)
class Margins:
    """Stability margins of one loop: gain margin (dB), phase margin (deg), delay margin (s), crossovers (rad/s).

    Parameters
    ----------
    gm_db, pm_deg, delay_margin_s
        Gain (dB), phase (°) and delay (s) margins.
    w_gain_crossover, w_phase_crossover
        Their frequencies, rad/s.
    stable
        Whether the closed loop is stable (the base's drift aside).
    closed_loop_poles
        Its poles.
    """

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
    """A log grid from ``w_min`` to (just short of) the Nyquist frequency π/dt, for plots."""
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
    gm, pm, _, wpc, wgc, _ = ct.stability_margins(loop_frd(L, (w_min, np.pi / L.dt)))
    gm_db = float(20 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else float("inf")
    pm = float(pm) if np.isfinite(pm) else float("inf")
    wgc = float(wgc) if np.isfinite(wgc) else float("nan")
    dm = np.deg2rad(pm) / wgc if np.isfinite(pm) and np.isfinite(wgc) and wgc > 0 else float("inf")
    cl = ct.feedback(L, 1)
    poles = cl.poles()
    growth = np.log(np.maximum(np.abs(poles), 1e-300)) / L.dt
    stable = bool(np.all(growth <= drift_rate + 1e-9))
    return Margins(gm_db, pm, float(dm), wgc, float(wpc) if np.isfinite(wpc) else float("nan"), stable, poles)
