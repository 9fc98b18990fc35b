"""Rigid contact: the end effector held by kinematic constraints with multipliers, Eqs. (3)–(7), compiled.

The model is ``derive/rigid.py``'s generated functions (the constrained
dynamics in every contact mode, an RK4 step, the impulse of a new
constraint) driven by ``spacemanip/run/native/rigid_*.c`` (the modes, impacts,
their location in the step and the transitions; its header describes
them).  This module gives the driver its constants and reads its run back.

Modes of the foot (a disc of radius ``foot_half_length``, its rim ``N_RIM``
points): ``free``; ``edge``, one rim point held or sliding; ``line``, the
sole on one side of its rim polygon (two rim points), the line's middle held
or sliding and the foot free to turn about the line only; ``flat``, the
paper's constraint, contact point and orientation held (λr, λθ), or sliding.
Every multiplier only pushes: where one would pull (a normal force, a line's
end, a sole's centre of pressure outside its polygon, a stop) the contact lets
go of it in that sample, at the sign change (``docs/guide/rigid_contact.md``).  A joint reaching
an end stop is an impact with the stop's restitution (``stop_restitution``);
one slower than a tenth of ``stop_speed`` is plastic and the stop then holds
the joint until its multiplier would pull.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spacemanip.config.robot import Robot
from spacemanip.errors import Event
from spacemanip.model.contact import rim_offsets
from spacemanip.model.layout import BOUNCED, LOOP_VARIANT, N_RIM, RIGID_MODES, VARIANTS, offsets, size, stop_detail

__all__ = ["STOP_BOUNCE", "RigidState", "rigid_event", "rigid_state", "rigid_vector"]

STOP_BOUNCE = 0.1  # of a stop's stop_speed: slower stop impacts are plastic (else a held joint re-bounces: Zeno)


def rigid_vector(robot: Robot, restitution: float) -> np.ndarray:
    """The rigid driver's constants (its variant's ``Variant.rigid`` layout): rim points, the surface's
    restitution, the joints' stops (the gimbal's roll hinge among them).

    Parameters
    ----------
    robot
        Its robot (the sole's radius; each joint's travel, stop restitution and ``stop_speed``; its variant).
    restitution
        Of the surface's impacts.
    """
    layout = robot.variant.rigid
    v, at = np.zeros(size(layout)), offsets(layout)
    rim = rim_offsets(robot.params).ravel()
    v[at["rim"] : at["rim"] + rim.size] = rim
    v[at["restitution"]] = restitution
    for j, (_, section, travel, _, _) in enumerate(robot.variant.joint_stops):
        joint = getattr(robot.params, section)
        v[at["travel"] + 2 * j : at["travel"] + 2 * j + 2] = getattr(joint, travel)
        v[at["stop_restitution"] + j] = joint.stop_restitution
        v[at["stop_plastic"] + j] = STOP_BOUNCE * joint.stop_speed
    return v


@dataclass(frozen=True)
class RigidState:
    """The rigid contact's state at the end of a run.

    Parameters
    ----------
    mode
        ``free``, ``edge``, ``flat`` or ``line``.
    point
        The rim point of an edge contact, a line's first (−1 otherwise).
    other
        A line's other rim point (−1 otherwise).
    sliding
        Whether the contact slides.
    anchor, anchor_rotation
        Where the contact is held (inertial point; the flat foot's orientation).
    slid
        M slid in all.
    stops
        Per joint of the variant's ``joint_stops``: +1 held at its upper stop, −1 at its lower, 0 free.
    time_steps
        Pieces of steps the run took as time steps of the rim's complementarity (at Painlevé's paradox).
    """

    mode: str
    point: int
    other: int
    sliding: bool
    anchor: np.ndarray
    anchor_rotation: np.ndarray
    slid: float
    stops: tuple[int, ...]
    time_steps: int = 0


def rigid_state(sim) -> RigidState:
    """The driver's rigid contact state (a :class:`spacemanip.run.native.Driver`'s ``sim``: its ``contact`` mode)."""
    c = sim.contact
    return RigidState(
        mode=RIGID_MODES[c.mode],
        point=int(c.point),
        other=int(c.other),
        sliding=bool(c.sliding),
        anchor=np.array(c.anchor),
        anchor_rotation=np.array(c.anchor_rotation).reshape(3, 3),
        slid=float(c.slid_total),
        stops=tuple(int(h) for h in c.held),
        time_steps=int(c.time_steps),
    )


def rigid_event(t: float, kind: str, detail: int, value: float) -> Event | None:
    """One of the rigid driver's contact or stop events as an :class:`Event`; None for the kinds both drivers log.

    Parameters
    ----------
    t, kind, detail
        As :attr:`spacemanip.run.native.Driver.events` gives them.
    value
        Its value (:attr:`~spacemanip.run.native.Driver.event_values`): an impact's impulse or speed.
    """
    bounced = ", bounced" if detail & BOUNCED else ""
    detail &= ~BOUNCED
    if kind == "touchdown":
        return Event(t, kind, f"rim point {detail}, impulse {value:.3g} N s{bounced}")
    if kind in ("lift-off", "slip", "stick"):
        return Event(t, kind, RIGID_MODES[detail])
    if kind == "flat":
        return Event(t, kind, "sole on the surface")
    if kind == "tip" and detail >= N_RIM:  # a sole onto one side of its rim polygon
        return Event(t, kind, f"onto rim points {detail // N_RIM - 1} and {detail % N_RIM}")
    if kind == "tip":
        return Event(t, kind, f"onto rim point {detail}")
    if kind == "end stop":
        stops = max((v.joint_stops for v in VARIANTS.values()), key=len)  # each variant's starts with the one before's
        unit = "m/s" if stops[detail // 2][4] == LOOP_VARIANT.z_index("d_dot") else "rad/s"
        return Event(t, kind, f"{stop_detail(detail // 2, bool(detail % 2))}, at {value:.3g} {unit}{bounced}")
    return None
