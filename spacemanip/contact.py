"""Contact with the asteroid's surface: a plane, and the laws of the force it gives.

Compliant model (default): at each contact point a Hunt–Crossley normal force
``Fn = k δ (1 + (λ/k) δ̇)``, clipped at zero so the surface never pulls, and a
regularized Coulomb friction: an elastic tangential spring-damper anchored
where the point stuck, capped at ``μ Fn``; when capped the point slips and
its anchor follows it.  Rigid model: :mod:`spacemanip.rigid_contact`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq


@dataclass(frozen=True)
class Surface:
    """An inclined plane: the asteroid's surface near the sampling site.

    The plane is tilted by ``inclination`` (rad) about the inertial y axis: its
    outward normal is ``(sin α, 0, cos α)`` and its fall line ``(cos α, 0, −sin α)``.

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
    """

    inclination: float
    height: float
    stiffness: float
    restitution: float
    friction: float
    reference_speed: float
    tangential_stiffness: float

    @property
    def normal(self) -> np.ndarray:
        """Outward unit normal, inertial."""
        return np.array([math.sin(self.inclination), 0.0, math.cos(self.inclination)])

    @property
    def fall_line(self) -> np.ndarray:
        """Unit tangent pointing downhill, inertial."""
        return np.array([math.cos(self.inclination), 0.0, -math.sin(self.inclination)])

    @property
    def lateral(self) -> np.ndarray:
        """Unit tangent across the slope (completes the right-handed frame)."""
        return np.array([0.0, 1.0, 0.0])

    @property
    def frame(self) -> np.ndarray:
        """Rows: fall line, lateral, normal (inertial components)."""
        return np.stack([self.fall_line, self.lateral, self.normal])

    @property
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
def _restitution_of(beta: float) -> float:
    """Restitution of ``x'' + β x x' + x = 0`` (the Hunt–Crossley impact in its own units), force ≥ 0."""

    def rhs(_t, y):
        x, v = y
        force = max(x * (1.0 + beta * v), 0.0) if x > 0 else 0.0
        return [v, -force]

    def leaves(_t, y):
        return y[0]

    leaves.terminal, leaves.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 20.0), [1e-12, 1.0], events=leaves, rtol=1e-11, atol=1e-13, max_step=0.01)
    return float(-sol.y_events[0][0][1])


@cache
def hunt_crossley_beta(restitution: float) -> float:
    """The dimensionless damping β = λ v / k that gives ``restitution`` (exact, by root finding).

    In units ``t·√(k/m)`` and ``δ·√(k/m)/v``, the Hunt–Crossley impact of any
    mass is ``x'' + β x x' + x = 0``: restitution depends on β alone.
    """
    if not 0.0 < restitution <= 1.0:
        raise ValueError(f"restitution: must be in (0, 1], got {restitution}")
    if restitution == 1.0:
        return 0.0
    hi = 1.0
    while _restitution_of(hi) > restitution:
        hi *= 2.0
    return brentq(lambda b: _restitution_of(b) - restitution, 0.0, hi, xtol=1e-12, rtol=1e-10)


def hunt_crossley_lambda(stiffness: float, restitution: float, impact_speed: float) -> float:
    """Hunt–Crossley λ (N s/m²) giving ``restitution`` for an impact at ``impact_speed``."""
    return hunt_crossley_beta(restitution) * stiffness / impact_speed


def normal_force(gap: np.ndarray, gap_rate: np.ndarray, stiffness: float, lam: float) -> np.ndarray:
    """Hunt–Crossley normal force of each point, ≥ 0 (zero when not touching)."""
    depth = np.maximum(-gap, 0.0)
    return np.maximum(stiffness * depth + lam * depth * (-gap_rate), 0.0)


@dataclass
class FrictionState:
    """Per contact point: the anchor where it stuck (inertial) and whether it is in contact and slipping."""

    anchor: np.ndarray  # (n, 3)
    touching: np.ndarray  # (n,) bool
    slipping: np.ndarray  # (n,) bool
    slid: np.ndarray  # (n,) path length slid so far, m

    @classmethod
    def empty(cls, n: int) -> FrictionState:
        return cls(np.zeros((n, 3)), np.zeros(n, bool), np.zeros(n, bool), np.zeros(n))

    def copy(self) -> FrictionState:
        return FrictionState(self.anchor.copy(), self.touching.copy(), self.slipping.copy(), self.slid.copy())


def compliant_forces(
    surface: Surface,
    points: np.ndarray,
    velocities: np.ndarray,
    state: FrictionState,
    n_points: int,
    damping_ratio: float = 1.0,
    effective_mass: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forces of the surface on ``points`` (n, 3), and each point's normal and tangential magnitude.

    The stiffnesses of ``surface`` belong to the whole foot and are shared
    equally by its ``n_points``.  The tangential spring is damped at
    ``damping_ratio`` for ``effective_mass`` (kg) per point.  Pure: the
    friction ``state`` is read, not changed (see :func:`update_friction`).
    """
    n = surface.normal
    gap = surface.gap(points)
    gap_rate = velocities @ n
    k = surface.stiffness / n_points
    fn = normal_force(gap, gap_rate, k, surface.damping_coefficient / n_points)
    touching = fn > 0.0
    kt = surface.tangential_stiffness / n_points
    ct = 2.0 * damping_ratio * math.sqrt(kt * effective_mass)
    offset = points - state.anchor
    offset -= np.outer(offset @ n, n)
    v_t = velocities - np.outer(gap_rate, n)
    ft = -kt * offset - ct * v_t
    ft = np.where((touching & state.touching)[:, None], ft, 0.0)  # a new contact starts stuck where it is
    mag = np.linalg.norm(ft, axis=1)
    cap = surface.friction * fn
    scale = np.where(mag > cap, cap / np.maximum(mag, 1e-300), 1.0)
    ft *= scale[:, None]
    forces = np.outer(fn, n) + ft
    return forces, fn, np.linalg.norm(ft, axis=1)


def update_friction(surface: Surface, points: np.ndarray, state: FrictionState, n_points: int) -> FrictionState:
    """Advance the stick/slip state after a step: new contacts stick where they are; capped ones slip.

    A slipping point's anchor is moved so that its spring force equals the cap
    ``μ Fn`` (the damping part is left out of the cap here, which is the
    usual elasto-plastic bristle).
    """
    n = surface.normal
    gap = surface.gap(points)
    touching = gap < 0.0
    new = state.copy()
    kt = surface.tangential_stiffness / n_points
    fn = surface.stiffness / n_points * np.maximum(-gap, 0.0)
    cap = surface.friction * fn
    offset = points - state.anchor
    offset -= np.outer(offset @ n, n)
    spring = kt * np.linalg.norm(offset, axis=1)
    slipping = touching & state.touching & (spring > cap)
    stretch = np.where(slipping, cap / np.maximum(kt, 1e-300), 0.0)
    direction = offset / np.maximum(np.linalg.norm(offset, axis=1), 1e-300)[:, None]
    # Anchors live on the surface: project the contact point and keep the allowed stretch.
    projected = points - np.outer(gap, n)
    anchor = np.where(slipping[:, None], projected - direction * stretch[:, None], state.anchor)
    anchor = np.where((touching & ~state.touching)[:, None], projected, anchor)
    new.slid = state.slid + np.where(slipping, np.linalg.norm(anchor - state.anchor, axis=1), 0.0)
    new.anchor = anchor
    new.touching = touching
    new.slipping = slipping
    return new
