"""Equations of motion, Eqs. (3)–(7), and the quantities tests rely on.

The paper writes the motion as rates of the bodies' momenta in their own
rotating frames, ``ṗ + ω̃ᵀ p`` and ``l̇ + ω̃ᵀ l + ṽᵀ p̂``, projected on each
joint and balanced against inputs and the constraint multipliers λr, λθ.
Collecting those projections with the partial velocities of Eq. (2) gives

    M(q) ż + h(q, z) = Q(q, z, u) + Jeeᵀ [λr; λθ],

with ``h = Σi Viᵀ mi (V̇i z + ω̂i × vi) + Wiᵀ (Ji Ẇi z + ω̂i × Ji ω̂i)``
(:func:`bias`).  Sympy derives the bodies' velocities ``vi = Vi z`` and
rates ``ω̂i = Wi z``; the rates of change at fixed ż, ``V̇i z = (∂vi/∂q) q̇``,
are taken by forward-mode AD once the expressions are in CasADi, which is
exact and avoids sympy's expression swell on 10×3 Jacobians.  The
printed Eq. (5) lacks a ``+`` between ``E1 λr`` and ``A31ᵀ λθ``, and
Eqs. (4)–(5) carry the multipliers through the joint maps ``E0, E1`` that the
paper never defines; here the multiplier enters through the end-effector
Jacobian, which is the same virtual work and needs no extra symbols.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import sympy as sp

from derive.model import Model, inertia


def cross(a, b):
    """a × b for sympy or CasADi column vectors."""
    comps = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    return ca.vertcat(*comps) if isinstance(a, ca.SX) else sp.Matrix(comps)


def bias(V: dict, W: dict, mass: dict, J: dict, z, rate_of: Callable):
    """h of ``M ż + h = Q``: Kane's form of the momentum rates in Eqs. (3)–(7).

    Parameters
    ----------
    V, W
        Per body i, the 3×9 maps of z to the centre-of-mass velocity and the
        angular velocity, both in body i's frame.
    mass, J
        Per body, the mass and the 3×3 inertia about the centre of mass.
    z
        The generalized velocities.
    rate_of
        ``e ↦ (∂e/∂q) q̇``, the time derivative at fixed ż.

    Works on sympy matrices and on CasADi SX alike.
    """
    h = None
    for i in V:
        v = V[i] @ z
        w = W[i] @ z
        a = rate_of(v) + cross(w, v)  # inertial acceleration, frame i
        alpha = J[i] @ rate_of(w) + cross(w, J[i] @ w)
        term = V[i].T @ (mass[i] * a) + W[i].T @ alpha
        h = term if h is None else h + term
    return h


@dataclass(frozen=True)
class Dynamics:
    """Expressions derived from a :class:`~derive.model.Model`."""

    mass: dict[int, sp.Expr]
    inertia: dict[int, sp.Matrix]
    compliance_torque: sp.Expr  # τ3, Section 3: passive spring-damper
    generalized_force: sp.Matrix  # Q (one per velocity), without the end-effector wrench
    kinetic_energy: sp.Expr
    spring_energy: sp.Expr
    linear_momentum: sp.Matrix  # inertial
    angular_momentum: sp.Matrix  # inertial, about the inertial origin


def build_dynamics(m: Model) -> Dynamics:
    """Derive the forces, energies and momenta of the model ``m``."""
    s = m.s
    P = s.params
    z = s.z
    names = ("main_body", "link1", "link2", "end_effector")
    mass = {i: P[f"{b}.mass"][0] for i, b in enumerate(names)}
    J = {i: inertia(P[f"{b}.inertia"]) for i, b in enumerate(names)}

    T = sp.Integer(0)
    lin = sp.zeros(3, 1)
    ang = sp.zeros(3, 1)
    for i in range(4):
        v = m.body_velocity[i] * z
        w = m.body_rate[i] * z
        T += sp.Rational(1, 2) * (mass[i] * (v.T * v)[0] + (w.T * J[i] * w)[0])
        p_inertial = mass[i] * (m.body_rotation[i] * v)
        lin += p_inertial
        ang += cross(m.body_position[i], p_inertial) + m.body_rotation[i] * (J[i] * w)

    phi, phi_dot = s.q[9], z[8]
    k, c, phi0 = P["compliance.stiffness"][0], P["compliance.damping"][0], P["compliance.rest_angle"][0]
    tau3 = -k * (phi - phi0) - c * phi_dot
    u = s.u
    Q = sp.Matrix([0, 0, 0, u[4], u[0], u[1], u[2], u[3], tau3])
    spring = sp.Rational(1, 2) * k * (phi - phi0) ** 2
    if s.axes == 2:
        # The roll hinge's spring-damper, between the gimbal's massless ring and the foot: its torque's virtual
        # work is on ψ alone (the ring and the foot share the pitch rate).
        psi, psi_dot = s.q[10], z[9]
        kr, cr, psi0 = P["roll.stiffness"][0], P["roll.damping"][0], P["roll.rest_angle"][0]
        Q = sp.Matrix.vstack(Q, sp.Matrix([-kr * (psi - psi0) - cr * psi_dot]))
        spring += sp.Rational(1, 2) * kr * (psi - psi0) ** 2
    return Dynamics(
        mass=mass,
        inertia=J,
        compliance_torque=tau3,
        generalized_force=Q,
        kinetic_energy=T,
        spring_energy=spring,
        linear_momentum=lin,
        angular_momentum=ang,
    )
