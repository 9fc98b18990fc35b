"""Contact with the asteroid's surface: a plane, and the laws of the force it gives.

Compliant model (default): at each contact point a Hunt–Crossley normal force
``Fn = k δ (1 + (λ/k) δ̇)``, clipped at zero so the surface never pulls, and a
regularized Coulomb friction: an elastic tangential spring-damper anchored
where the point stuck, capped at ``μ Fn``; when capped the point slips and
its anchor follows it.  The laws themselves are written once, for CasADi, in
:mod:`derive.closed_loop` (the compiled simulation runs them); this module
holds the surface and the Hunt–Crossley damping that gives a restitution.
Rigid model: :mod:`spacemanip.run.rigid_contact`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, cached_property
from typing import Any

import numpy as np
from scipy.optimize import brentq

from spacemanip.model.layout import FRIC, N_RIM, RIM_ANGLES, SURFACE_LAYOUT

__all__ = [
    "FrictionState",
    "Surface",
    "foot_contact",
    "friction_state_of",
    "hunt_crossley_beta",
    "hunt_crossley_lambda",
    "rim_offsets",
    "surface_vector",
]


@dataclass(frozen=True)
class Surface:
    """An inclined plane: the asteroid's surface near the sampling site.

    The plane is tilted by ``inclination`` α (rad) towards the direction
    ``azimuth`` β (rad from the inertial x axis, about z): its outward normal is
    ``(sin α cos β, sin α sin β, cos α)`` and its fall line
    ``(cos α cos β, cos α sin β, −sin α)``.  β = 0 tilts it about the y axis,
    in the arm's plane (the paper's case); β = 90° tilts it across.

    Parameters
    ----------
    inclination
        Slope, rad (the paper's 10°).
    height
        The plane passes through ``(0, 0, height)``.
    stiffness
        Normal stiffness of the whole foot, N/m (shared by its contact points).
    restitution
        Coefficient of restitution of a normal impact at ``reference_speed``.
    friction
        Coulomb coefficient μ.
    reference_speed
        Impact speed at which ``restitution`` holds, m/s (Hunt–Crossley damping
        makes restitution fall with speed).
    tangential_stiffness
        Stiffness of the stuck contact along the surface, N/m (of the whole foot).
    azimuth
        The direction the slope falls towards, rad about the inertial z axis.
    """

    inclination: float
    height: float
    stiffness: float
    restitution: float
    friction: float
    reference_speed: float
    tangential_stiffness: float
    azimuth: float = 0.0

    @cached_property
    def normal(self) -> np.ndarray:
        """Outward unit normal, inertial."""
        a, b = self.inclination, self.azimuth
        return np.array([math.sin(a) * math.cos(b), math.sin(a) * math.sin(b), math.cos(a)])

    @cached_property
    def fall_line(self) -> np.ndarray:
        """Unit tangent pointing downhill, inertial."""
        a, b = self.inclination, self.azimuth
        return np.array([math.cos(a) * math.cos(b), math.cos(a) * math.sin(b), -math.sin(a)])

    @cached_property
    def lateral(self) -> np.ndarray:
        """Unit tangent across the slope (fall line, lateral, normal: a right-handed frame)."""
        return np.cross(self.normal, self.fall_line)

    @cached_property
    def frame(self) -> np.ndarray:
        """Rows: fall line, lateral, normal (inertial components)."""
        return np.stack([self.fall_line, self.lateral, self.normal])

    @cached_property
    def origin(self) -> np.ndarray:
        return np.array([0.0, 0.0, self.height])

    def gap(self, points: np.ndarray) -> np.ndarray:
        """Signed distance of points (…, 3) above the plane (negative: penetration)."""
        return (points - self.origin) @ self.normal

    @property
    def damping_coefficient(self) -> float:
        """Hunt–Crossley λ, N s/m², from the restitution at the reference speed."""
        return hunt_crossley_lambda(self.stiffness, self.restitution, self.reference_speed)


@cache
def hunt_crossley_beta(restitution: float) -> float:
    """The dimensionless damping β = λ v / k that gives ``restitution``, from the impact's first integral.

    In units ``t·√(k/m)`` and ``δ·√(k/m)/v``, the Hunt–Crossley impact of any
    mass is ``x'' + β x x' + x = 0`` from ``x = 0, x' = 1``: restitution
    depends on β alone.  With ``v = x'`` as a function of ``x``,
    ``v dv / (1 + β v) = −x dx`` integrates to ``β v − ln(1 + β v) + β² x²/2``
    = const, and the foot leaves (``x = 0`` again) at ``v = −e``:
    ``β − ln(1 + β) = −β e − ln(1 − β e)``.  In ``y = β e`` ∈ (0, 1) the
    difference of the two sides goes from negative (near 0) to +∞ (at 1), and
    ``1 + β v`` stays positive throughout (the surface never pulls), so the
    one root is found by bracketing to machine precision.
    """
    if not 0.0 < restitution <= 1.0:
        raise ValueError(f"restitution: must be in (0, 1], got {restitution}")
    if restitution == 1.0:
        return 0.0
    e = restitution

    def gap(y: float) -> float:  # leaving side − entering side of the first integral, at β = y / e
        b = y / e
        return (-y - math.log1p(-y)) - (b - math.log1p(b))

    y = brentq(gap, 1e-6, 1.0 - 1e-16, xtol=1e-15, rtol=4 * np.finfo(float).eps)
    return y / e


def hunt_crossley_lambda(stiffness: float, restitution: float, impact_speed: float) -> float:
    """Hunt–Crossley λ (N s/m²) giving ``restitution`` for an impact at ``impact_speed``.

    Parameters
    ----------
    stiffness
        K, N/m.
    restitution
        E at ``impact_speed``.
    impact_speed
        The speed where the restitution holds, m/s.
    """
    return hunt_crossley_beta(restitution) * stiffness / impact_speed


def rim_offsets(params: Any) -> np.ndarray:
    """``N_RIM`` points evenly on the rim of the foot's sole (a disc), end-effector frame, from its centre.

    Parameters
    ----------
    params
        The robot's parameters (the sole's radius).
    """
    a = params.end_effector.foot_half_length
    return np.array([[a * c, a * s, 0.0] for c, s in RIM_ANGLES])


def foot_contact(surface: Surface, params: Any) -> tuple[float, float]:
    """The stiffness (N/m) and restitution of the ground with the foot's sole pad in series.

    Compliances in series add: ``1/k = 1/k_g + C_p``.  Under one force the
    ground stores the share ``c = (1/k_g) / (1/k)`` of the contact's elastic
    energy and the pad the rest; each returns its share times its own ``e²``,
    so ``e² = c e_g² + (1 − c) e_p²``.  The two act as one Hunt–Crossley
    contact with these (a massless pad: its own mass is a few grams against
    the foot's 0.5 kg).  With no pad (``C_p = 0``) it is the ground's own.

    Parameters
    ----------
    surface
        The ground.
    params
        The robot's parameters (``end_effector.sole_compliance``, ``sole_restitution``).
    """
    foot = params.end_effector
    if foot.sole_compliance == 0.0:
        return surface.stiffness, surface.restitution
    k = 1.0 / (1.0 / surface.stiffness + foot.sole_compliance)
    c = k / surface.stiffness
    return k, math.sqrt(c * surface.restitution**2 + (1.0 - c) * foot.sole_restitution**2)


def surface_vector(surface: Surface, params: Any) -> np.ndarray:
    """The generated functions' ``surface`` input (``SURFACE_LAYOUT``).

    The surface's stiffnesses belong to the whole foot and are shared by its
    rim points; the normal law is the ground's in series with the sole pad
    (:func:`foot_contact`), the tangential one the ground's alone (the pad is
    a spring-loaded sole plate on a guide, stiff across it); the tangential
    spring is critically damped for the foot's mass per point.

    Parameters
    ----------
    surface
        The plane and its laws.
    params
        The robot's parameters (the foot's mass and radius).
    """
    m_pt = params.end_effector.mass / N_RIM
    kt = surface.tangential_stiffness / N_RIM
    k, e = foot_contact(surface, params)
    values = {
        "normal": surface.normal,
        "fall_line": surface.fall_line,
        "lateral": surface.lateral,
        "offset": float(surface.origin @ surface.normal),
        "stiffness": k / N_RIM,
        "damping": hunt_crossley_lambda(k, e, surface.reference_speed) / N_RIM,
        "friction": surface.friction,
        "tangential_stiffness": kt,
        "tangential_damping": 2.0 * math.sqrt(kt * m_pt),
        "radius": params.end_effector.foot_half_length,
    }
    return np.hstack([np.atleast_1d(values[name]) for name, _ in SURFACE_LAYOUT])


@dataclass
class FrictionState:
    """Per contact point: the anchor where it stuck (inertial), whether it touches and slips, how far it slid.

    Parameters
    ----------
    anchor
        Where each point stuck, inertial.
    touching, slipping
        Per point.
    slid
        The path each slid, m.
    """

    anchor: np.ndarray  # (n, 3)
    touching: np.ndarray  # (n,) bool
    slipping: np.ndarray  # (n,) bool
    slid: np.ndarray  # (n,) path length slid so far, m


def friction_state_of(vector: np.ndarray, surface: Surface) -> FrictionState:
    """The C driver's contact vector (``fric``, :data:`~spacemanip.model.layout.FRIC`) as a :class:`FrictionState`.

    The driver keeps each anchor as its two coordinates along the surface; here they are inertial points again.

    Parameters
    ----------
    vector
        The driver's ``fric`` at the end of a run.
    surface
        The run's surface.
    """
    n, s, f = N_RIM, surface, vector
    along = f[FRIC["anchor"] : FRIC["anchor"] + 2 * n].reshape(n, 2)
    anchors = (s.origin @ s.normal) * s.normal + along[:, :1] * s.fall_line + along[:, 1:] * s.lateral
    T, S, L = FRIC["touching"], FRIC["slipping"], FRIC["slid"]
    return FrictionState(anchors, f[T : T + n] > 0.5, f[S : S + n] > 0.5, f[L : L + n].copy())
