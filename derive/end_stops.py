"""The joints' end stops: a stiff Hunt–Crossley spring-damper past each end of a joint's travel.

A stop is a unilateral contact between the two bodies of its joint, so its
reaction is a generalized force on that joint's coordinate only: it enters
``Q`` of ``M ż + h = Q`` beside the actuators and the compliance's spring, and
being internal it changes neither the linear nor the angular momentum of the
whole robot.  Past the upper end by ``δ = x − hi`` the stop pushes back with
``F = max(k δ + λ δ δ̇, 0)`` (never pulling); the lower end mirrors it.  With
``λ = 0`` the stop is elastic and stores ``½ k δ²``; in general it dissipates
``P = (F − k δ) δ̇ ≥ 0``, which the tests balance against the energy lost.
"""

from __future__ import annotations

import casadi as ca

#: (name, parameter section, its travel's key, index of the coordinate in q, of its rate in z).
JOINT_STOPS = (
    ("rotary", "link1", "angle_limits", 7, 7),
    ("linear", "link2", "stroke", 8, 3),
    ("hinge", "compliance", "angle_limits", 9, 8),
)
#: A two-axis compliance's roll hinge (``compliance.axes`` = 2): ψ and ψ̇.
ROLL_STOP = ("roll", "roll", "angle_limits", 10, 9)


def joint_stops(axes: int) -> tuple[tuple[str, str, str, int, int], ...]:
    """The stops of the model with ``axes`` compliance hinges."""
    return JOINT_STOPS + ((ROLL_STOP,) if axes == 2 else ())


def stop_law(x, v, lo, hi, k, lam) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """Force on the coordinate, stored energy, dissipated power and signed depth of one joint's two stops.

    ``x, v`` are the joint's coordinate and rate, ``[lo, hi]`` its travel,
    ``k`` and ``lam`` the stops' stiffness and Hunt–Crossley damping.  The
    depth is positive past the upper end, negative past the lower, 0 inside.
    """
    up, down = ca.fmax(x - hi, 0), ca.fmax(lo - x, 0)
    push_down = ca.fmax(k * up + lam * up * v, 0)
    push_up = ca.fmax(k * down - lam * down * v, 0)
    energy = 0.5 * k * (up * up + down * down)
    dissipation = (push_down - k * up) * v - (push_up - k * down) * v
    return push_up - push_down, energy, dissipation, up - down


def end_stops(q, z, p: dict[str, ca.SX], axes: int = 1) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """The stops of every joint: generalized force (one per velocity), stored energy, dissipated power, depths.

    ``p`` holds the parameter vector's named slices (``derive.symbols.variant_layouts``); with ``axes`` = 2
    the roll hinge has its stops too.
    """
    Q = [ca.SX(0)] * z.numel()
    energy, dissipation, depths = ca.SX(0), ca.SX(0), []
    for _, section, travel, iq, iz in joint_stops(axes):
        limits = p[f"{section}.{travel}"]
        f, e, d, depth = stop_law(
            q[iq], z[iz], limits[0], limits[1], p[f"{section}.stop_stiffness"], p[f"{section}.stop_damping"]
        )
        Q[iz] = f
        energy += e
        dissipation += d
        depths.append(depth)
    return ca.vertcat(*Q), energy, dissipation, ca.vertcat(*depths)
