"""The closed loop as CasADi functions: contact laws, one RK4 substep, the stick/slip update, the paper's controller.

These are the one home of the compliant contact law and of the controller
that the compiled simulation runs (:mod:`spacemanip.simulation` drives them
from C, ``spacemanip/native/compliant_loop.c``).  Vectors the C driver passes:

``x``, ``fric``, ``surface``, ``control``, ``cstate`` and ``loop``, laid
out as :mod:`derive.layouts` says (``STATE_LAYOUT``, ``FRIC_LAYOUT``, …).

The contact is computed in the surface's frame (normal, fall line, lateral):
a rim point is ``(gap, x1, x2)``, its anchor ``(a1, a2)``, and the foot's
wrench is summed there, which costs about half of doing it in 3D per point.

The loop's functions are SX inside and MX outside: an RK4 substep is a
first stage under the wrench its contact update computed (``loaded_derivative``)
and three calls of ``closed_loop_derivative`` (``touching_derivative``, or
``free_derivative`` when the foot cannot touch), and a control period is the
contact update, the controller's head (controller, saturation) and that
substep.  Calls keep a sample's code small enough for the instruction cache;
the period inlined into one SX function ran 1.15× slower.  The same loop as
SX functions (``*_lanes_aligned``) is what :mod:`derive.lanes` prints over
SIMD lanes.

Longer than the other derive modules: it is the one home of the contact law,
the controller and every loop function built from them.

Every law is written for SX, branch-free (``if_else``), so that the same
expression is the simulation's, the Python controller's (``paper_control``,
evaluated by :class:`spacemanip.control.PaperController`) and the
linearization's (:mod:`spacemanip.gain_design.linearization`, which opens one loop at a
time by the ``loop`` argument).
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca

from derive.layouts import (
    CONTROL_LAYOUT,
    CSTATE_LAYOUT,
    FRIC_LAYOUT,
    LOOP_LAYOUT,
    NFRIC,
    RETRACT_STROKE,
    SURFACE_LAYOUT,
    offsets,
    rim_angles,
    size,
)
from derive.rigid import build_rigid
from derive.symbols import COORDINATES, VELOCITIES
from derive.to_casadi import named_function, unpack

TOUCHING, SLIPPING, SLID = (offsets(FRIC_LAYOUT)[k] for k in ("touching", "slipping", "slid"))
# The controller's joints, by name: every variant keeps the paper's coordinates first, in the paper's order.
THETA1, D = COORDINATES.index("theta1"), COORDINATES.index("d")
THETA1_DOT, D_DOT = VELOCITIES.index("theta1_dot"), VELOCITIES.index("d_dot")
CLEAR_MARGIN = 1e-9  # m of clearance under which the contact's forces are computed (zero or not)


def _norm(v: ca.SX) -> ca.SX:
    return ca.sqrt(ca.dot(v, v))


def point_force(gap, gap_rate, offset, slide_velocity, stuck, s: dict[str, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """The surface's force on one contact point: normal part (a scalar) and tangential part (2, surface frame).

    Hunt–Crossley ``Fn = k δ (1 + (λ/k) δ̇)`` clipped at zero (the surface
    never pulls); an elastic tangential spring-damper from the anchor
    (``offset`` = point − anchor along the surface), only for a point that
    was touching already (a new contact starts stuck where it is:
    ``stuck`` = 1), capped at ``μ Fn`` (regularized Coulomb).
    """
    depth = ca.fmax(-gap, 0)
    fn = ca.fmax(s["stiffness"] * depth + s["damping"] * depth * (-gap_rate), 0)
    ft = -s["tangential_stiffness"] * offset - s["tangential_damping"] * slide_velocity
    ft = ft * ca.logic_and(fn > 0, stuck > 0.5)  # a 0/1 factor: cheaper than a branch per component
    cap = s["friction"] * fn
    return fn, ft * ca.fmin(1, cap / ca.fmax(_norm(ft), 1e-300))


def rim_state(q, z, p, s: dict[str, ca.SX], ee_pose: ca.Function, ee_jacobian: ca.Function):
    """Each rim point's ``(gap, x1, x2)`` and their rates in the surface's frame, the rim's two radius vectors.

    A rim point is ``pos + cᵢ e1 + sᵢ e2`` with ``e1, e2`` the sole's radius
    vectors (inertial); its velocity ``v + cᵢ ω×e1 + sᵢ ω×e2``.  Also returns
    the foot's position and rotation.
    """
    pos, R3 = ee_pose(q, p)
    twist = ee_jacobian(q, p) @ z
    e1, e2 = s["radius"] * R3[:, 0], s["radius"] * R3[:, 1]
    frame = ca.horzcat(s["normal"], s["fall_line"], s["lateral"]).T

    def local(v):
        return frame @ v

    p0 = local(pos) - ca.vertcat(s["offset"], 0, 0)
    p1, p2 = local(e1), local(e2)
    v0, v1, v2 = local(twist[:3]), local(ca.cross(twist[3:], e1)), local(ca.cross(twist[3:], e2))
    points = [p0 + c * p1 + sn * p2 for c, sn in rim_angles()]
    rates = [v0 + c * v1 + sn * v2 for c, sn in rim_angles()]
    return points, rates, (e1, e2), pos, R3


def contact_wrench(q, z, fric, p, s: dict[str, ca.SX], ee_pose, ee_jacobian) -> ca.SX:
    """The surface's wrench on the end effector at its contact point (force; moment about it), inertial.

    The moment of the rim forces is ``e1 × Σ cᵢ Fᵢ + e2 × Σ sᵢ Fᵢ``: sums of
    scalars per point, one cross product per radius vector.
    """
    points, rates, (e1, e2), _, _ = rim_state(q, z, p, s, ee_pose, ee_jacobian)
    total, by_c, by_s = ca.SX.zeros(3), ca.SX.zeros(3), ca.SX.zeros(3)
    for i, (c, sn) in enumerate(rim_angles()):
        pt, rate = points[i], rates[i]
        fn, ft = point_force(pt[0], rate[0], pt[1:3] - fric[2 * i : 2 * i + 2], rate[1:3], fric[TOUCHING + i], s)
        f_local = ca.vertcat(fn, ft)
        total += f_local
        by_c += c * f_local
        by_s += sn * f_local
    frame = ca.horzcat(s["normal"], s["fall_line"], s["lateral"])
    return ca.vertcat(frame @ total, ca.cross(e1, frame @ by_c) + ca.cross(e2, frame @ by_s))


def friction_update(points: list[ca.SX], fric: ca.SX, s: dict[str, ca.SX], rates: list[ca.SX]) -> ca.SX:
    """The stick/slip state after a step: new contacts stick where they are; capped ones slip.

    ``points`` are ``(gap, x1, x2)`` in the surface's frame and ``rates`` their
    rates.  A point slips when its tangential spring pulls harder than ``μ Fn``,
    ``Fn`` the whole Hunt–Crossley normal force of :func:`point_force` (its
    damping part too: a sole sinking into soft, lossy ground is pressed harder
    than its depth alone says); its anchor then moves so that the spring's force
    equals that cap (the tangential damper left out: the usual elasto-plastic bristle).
    """
    kt = s["tangential_stiffness"]
    anchors, touching, slipping, slid = [], [], [], []
    for i, pt in enumerate(points):
        anchor = fric[2 * i : 2 * i + 2]
        was = fric[TOUCHING + i] > 0.5
        gap, x = pt[0], pt[1:3]
        now = gap < 0
        depth = ca.fmax(-gap, 0)
        cap = s["friction"] * ca.fmax(s["stiffness"] * depth + s["damping"] * depth * (-rates[i][0]), 0)
        offset = x - anchor
        length = _norm(offset)
        slips = ca.logic_and(ca.logic_and(now, was), kt * length > cap)
        moved = x - offset / ca.fmax(length, 1e-300) * (cap / ca.fmax(kt, 1e-300))
        new_anchor = ca.if_else(slips, moved, anchor)
        new_anchor = ca.if_else(ca.logic_and(now, ca.logic_not(was)), x, new_anchor)
        anchors.append(new_anchor)
        touching.append(ca.if_else(now, 1, 0))
        slipping.append(ca.if_else(slips, 1, 0))
        slid.append(fric[SLID + i] + ca.if_else(slips, _norm(new_anchor - anchor), 0))
    return ca.vertcat(*anchors, *touching, *slipping, *slid)


def min_gap(points: list[ca.SX]) -> ca.SX:
    """The lowest rim point's height above the plane (negative: touching)."""
    out = points[0][0]
    for pt in points[1:]:
        out = ca.fmin(out, pt[0])
    return out


def rk4(derivative: Callable[[ca.SX], ca.SX], x: ca.SX, h: ca.SX, k1: ca.SX | None = None) -> ca.SX:
    """One classical RK4 step; the base quaternion renormalized after it (RK4 keeps it unit only to its error).

    ``k1``: the rate at ``x`` when the caller has it already.
    """
    k1 = derivative(x) if k1 is None else k1
    k2 = derivative(x + 0.5 * h * k1)
    k3 = derivative(x + 0.5 * h * k2)
    k4 = derivative(x + h * k3)
    out = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    quat = out[3:7] / _norm(out[3:7])
    return ca.vertcat(out[0:3], quat, out[7:])


def attitude_error(quat: ca.SX) -> ca.SX:
    """Rotation vector (base frame) from the commanded attitude (level) to ``quat`` (w, x, y, z)."""
    flip = ca.if_else(quat[0] < 0, -1, 1)  # the shorter way round
    w, v = flip * quat[0], flip * quat[1:4]
    s = _norm(v)
    return ca.if_else(s < 1e-12, 2 * v, 2 * ca.atan2(s, w) * v / ca.fmax(s, 1e-300))


def travel_left(x, v, g: dict[str, ca.SX]) -> ca.SX:
    """Travel left to the rotary and the linear joint once the release has run, less the margin (2).

    ``x, v``: [θ1, d] and their rates; ``g``: the ``control`` vector's named slices (its
    ``travel`` [θ1 lo, θ1 hi, d lo, d hi], ``travel_margin``, ``release_duration``, ``release_travel``).
    A joint moving towards an end at ``v`` covers ``|v| T_release`` while
    the force ramps down, and the ramp's push adds ``release_travel`` to the
    linear joint's extension (the base keeps accelerating away), so the push
    must end that much before the end, plus a fixed margin for the hold's
    transient.  Negative: the push must end now.
    """
    travel = g["travel"]
    lo, hi = ca.vertcat(travel[0], travel[2]), ca.vertcat(travel[1], travel[3] - g["release_travel"])
    run = g["release_duration"]
    return ca.fmin(hi - x - ca.fmax(v, 0) * run, x - lo - ca.fmax(-v, 0) * run) - g["travel_margin"]


def retract_target(d, g: dict[str, ca.SX]) -> ca.SX:
    """Where the linear joint holds after the release: ``RETRACT_STROKE`` back, kept a margin inside the stroke."""
    travel, margin = g["travel"], g["travel_margin"][1]
    return ca.fmin(ca.fmax(d - RETRACT_STROKE, travel[2] + margin), travel[3] - margin)


def paper_control(
    cstate, t, q, z, reading, control, p, ee_pose, ee_jacobian, base_rotation, loop=None
) -> tuple[ca.SX, ca.SX]:
    """One sample of the hierarchical controller of Fig. 2 (:class:`spacemanip.control.PaperController`).

    Returns the controller's next state and the raw command ``u`` (before the
    actuators' saturation).  Force control: Eq. (9) ``[τ1, f2] = Jᵀ w`` with
    ``w = −Kp (Fs − Fd) − Ki ∫(Fs − Fd) − B v_c`` in the foot's
    tangential/normal frame (Eq. 8 is its linear-joint row); attitude: Eq. (12)
    with Eq. (13)'s push moment fed forward, every ``attitude_every`` samples.
    Phases: approach (hold), push from touchdown (its reference Fd rising
    over ``push_rise``, a step when 0), release (the force ramps
    down) after ``push_duration`` or as soon as a joint's travel would run
    out (:func:`travel_left`), retract.  ``loop`` (``LOOP_LAYOUT``; none: the
    closed loop) injects a command and leaves out a law, for the linearization.
    ``ee_pose``, ``ee_jacobian`` and ``base_rotation`` are the model's generated functions.
    """
    g = unpack(CONTROL_LAYOUT, control)
    c = unpack(CSTATE_LAYOUT, cstate)
    lp = unpack(LOOP_LAYOUT, ca.DM.zeros(size(LOOP_LAYOUT)) if loop is None else loop)
    closed = 1 - lp["open"]
    pos, R3 = ee_pose(q, p)
    force_on_ee = R3 @ reading[0:3]
    normal, tangent = R3[:, 2], R3[:, 0]  # the sole, aligned with the surface by the compliance
    fn = ca.dot(force_on_ee, normal)  # the push on the surface, along −normal
    ft = -ca.dot(force_on_ee, tangent)

    phase, td = c["phase"], c["touchdown_time"]
    lands = ca.logic_and(phase == 0, fn > g["touchdown_force"])
    td = ca.if_else(lands, t, td)
    push_length = ca.if_else(lands, g["push_duration"], c["push_length"])
    phase = ca.if_else(lands, 1, phase)
    t_push = t - td
    # The travel: the push ends early when a joint would reach its end during the release.
    left = travel_left(ca.vertcat(q[THETA1], q[D]), ca.vertcat(z[THETA1_DOT], z[D_DOT]), g)
    ends = ca.logic_and(phase == 1, ca.logic_or(left[0] < 0, left[1] < 0))
    exhausted = ca.if_else(ends, ca.if_else(left[1] < 0, 2, 1), c["exhausted"])
    push_length = ca.if_else(ends, t_push, push_length)
    phase = ca.if_else(ends, 2, phase)
    forcing = ca.logic_or(phase == 1, phase == 2)
    phase = ca.if_else(ca.logic_and(forcing, t_push > push_length), 2, phase)
    retracts = ca.logic_and(forcing, t_push > push_length + g["release_duration"])
    phase = ca.if_else(retracts, 3, phase)
    hold = ca.if_else(retracts, ca.vertcat(q[THETA1], retract_target(q[D], g)), c["hold"])
    integral = ca.if_else(retracts, ca.DM.zeros(2), c["integral"])

    ramp = ca.fmax(0, 1 - (t_push - push_length) / g["release_duration"])
    # The reference rises from touchdown over push_rise (0: the paper's step, F_d from the landing sample on).
    rise = ca.if_else(g["push_rise"] > 0, ca.fmin(1, t_push / ca.fmax(g["push_rise"], 1e-9)), 1)
    fd = g["desired_force"] * ca.if_else(t_push <= push_length, rise, ramp)
    error = ca.vertcat(ft, fn - fd)
    w = -ca.vertcat(g["tangential_kp"], g["normal_kp"]) * error
    w -= ca.vertcat(g["tangential_ki"], g["normal_ki"]) * integral
    w = ca.vertcat(w[0], closed[0] * w[1] + lp["inject"][0])
    J_ee = ee_jacobian(q, p)[:3, :]
    v_c = J_ee @ z
    v_n = ca.dot(normal, v_c) * normal
    w_inertial = tangent * w[0] - normal * w[1] - g["normal_damping"] * v_n - g["tangential_damping"] * (v_c - v_n)
    force_joint = (
        ca.horzcat(J_ee[:, THETA1_DOT], J_ee[:, D_DOT]).T @ w_inertial
    )  # contact-point velocity per (θ̇1, ḋ): Eq. (9)
    saturated = ca.logic_or(ca.fabs(force_joint[0]) > g["limits"][0], ca.fabs(force_joint[1]) > g["limits"][1])
    forcing = ca.logic_or(phase == 1, phase == 2)
    # Conditional integration: while an actuator saturates, the integrators stop winding up.
    integral = ca.if_else(ca.logic_and(forcing, ca.logic_not(saturated)), integral + error * g["period"], integral)
    kp = ca.vertcat(g["hold_rotary_kp"], g["hold_linear_kp"])
    kd = ca.vertcat(g["hold_rotary_kd"], g["hold_linear_kd"])
    hold_joint = -kp * (ca.vertcat(q[THETA1], q[D]) - hold) - kd * ca.vertcat(z[THETA1_DOT], z[D_DOT])
    joint = ca.if_else(forcing, force_joint, hold_joint)

    tau = -g["attitude_kp"] * attitude_error(q[3:7]) - g["attitude_kd"] * z[4:7]
    tau = ca.vertcat(tau[0], closed[1] * tau[1] + lp["inject"][1], tau[2])
    moment = ca.cross(pos - q[0:3], force_on_ee) + R3 @ reading[3:6]
    tau -= g["attitude_push_feedforward"] * (base_rotation(q, p).T @ moment)
    tau0 = ca.if_else(ca.fmod(c["count"], g["attitude_every"]) == 0, tau, c["tau0"])
    cstate_next = ca.vertcat(phase, td, hold, integral, tau0, c["count"] + 1, push_length, exhausted)
    return cstate_next, ca.vertcat(tau0, joint)


# The paper's geometry: each joint axis along a body axis, each centre of mass, hinge and contact
# point on its link's axis.  Fixing these entries (masses, inertias, lengths and springs stay free)
# folds the zeros of the kinematics away: the RK4 substep drops from 19.5k to 10.5k operations.
ALIGNED_GEOMETRY = {
    "main_body.joint_position": (0.0, 0.0, None),
    "link1.com": (0.0, 0.0, 0.0),
    "link1.joint_axis": (0.0, 1.0, 0.0),
    "link2.com": (0.0, 0.0, None),
    "link2.joint_axis": (0.0, 0.0, -1.0),
    "link2.hinge_position": (0.0, 0.0, None),
    "end_effector.com": (0.0, 0.0, None),
    "end_effector.contact_point": (0.0, 0.0, None),
    "compliance.axis": (0.0, 1.0, 0.0),
}


def aligned_entries(layout) -> list[tuple[int, float]]:
    """(index in ``p``, value) of the entries :data:`ALIGNED_GEOMETRY` fixes, for a parameter layout."""
    out, i = [], 0
    for name, n in layout:
        for j, v in enumerate(ALIGNED_GEOMETRY.get(name, (None,) * n)):
            if v is not None:
                out.append((i + j, v))
        i += n
    return out


def build_closed_loop(
    fns: dict[str, ca.Function], layout, variant: str = "", rigid: bool = True, lanes: bool = True, axes: int = 1
) -> list[ca.Function]:
    """The closed loop's functions, built on the model's ee_pose, ee_jacobian, qdot and forward_dynamics.

    The compliant contact's (here) and, with ``rigid``, the rigid one's (:func:`derive.rigid.build_rigid`).
    Each comes twice: for any geometry, and ``<name>_aligned`` for the :data:`ALIGNED_GEOMETRY` (which ignores
    the entries of ``p`` it fixes); with ``lanes``, the aligned loop's SIMD lanes' forms as well
    (``*_lanes_aligned``).  ``fns`` are one model variant's functions by their plain names, ``layout`` its
    parameter layout; ``variant`` (``""`` for the paper's hinge, ``"_axes2"`` for the gimbal) ends every name;
    ``axes``: the variant's compliance hinges.
    """
    fixed = dict(aligned_entries(layout))

    def general(p: ca.SX) -> ca.SX:
        return p

    def aligned(p: ca.SX) -> ca.SX:
        return ca.vertcat(*[ca.SX(fixed[i]) if i in fixed else p[i] for i in range(p.numel())])

    out = []
    for geometry, suffix in ((general, ""), (aligned, "_aligned")):
        out += _closed_loop_functions(fns, geometry, suffix, variant, lanes and suffix == "_aligned")
        out += build_rigid(fns, geometry, suffix + variant, rk4, axes) if rigid else []
    return out


def _closed_loop_functions(
    fns: dict[str, ca.Function], geometry: Callable, geometry_suffix: str, variant: str, lanes: bool
) -> list[ca.Function]:
    ee_pose, ee_jacobian, rotation = fns["ee_pose"], fns["ee_jacobian"], fns["base_rotation"]
    suffix = geometry_suffix + variant
    nq, nz = fns["qdot"].size1_in(0), fns["qdot"].size1_in(1)  # the variant's sizes, from its own model
    x = ca.SX.sym("x", nq + nz + 3)
    fric = ca.SX.sym("fric", NFRIC)
    u = ca.SX.sym("u", 5)
    p_in = ca.SX.sym("p", fns["ee_pose"].size1_in(1))
    p = geometry(p_in)
    surface = ca.SX.sym("surface", size(SURFACE_LAYOUT))
    control = ca.SX.sym("control", size(CONTROL_LAYOUT))
    cstate = ca.SX.sym("cstate", size(CSTATE_LAYOUT))
    t = ca.SX.sym("t")
    s = unpack(SURFACE_LAYOUT, surface)

    def F(name, ins, outs):
        return named_function(name + suffix, ins, outs)

    Ix, Ifr, Ip, Is, Iu = ("x", x), ("fric", fric), ("p", p_in), ("surface", surface), ("u", u)
    q, z = x[:nq], x[nq : nq + nz]

    def xdot(wrench: ca.SX) -> ca.SX:  # the state's rate under the surface's wrench on the end effector
        q_ext = ee_jacobian(q, p).T @ wrench
        return ca.vertcat(fns["qdot"](q, z), fns["generalized_forward_dynamics"](q, z, u, q_ext, p), wrench[:3])

    # One SX function per stage kind, so that the kinematics (and their sines) are shared by the contact
    # and the dynamics; the free one for a foot clear of the surface, the loaded one for a wrench known already.
    touching = F(
        "touching_derivative",
        [Ix, Ifr, Iu, Ip, Is],
        [("xdot", xdot(contact_wrench(q, z, fric, p, s, ee_pose, ee_jacobian)))],
    )
    free = F("free_derivative", [Ix, Iu, Ip], [("xdot", xdot(ca.SX.zeros(6)))])  # SX folds the zero wrench
    wrench_in = ca.SX.sym("wrench", 6)
    loaded = F("loaded_derivative", [Ix, Iu, ("wrench", wrench_in), Ip], [("xdot", xdot(wrench_in))])
    clearance = ca.dot(s["normal"], ee_pose(q, p)[0]) - s["offset"] - s["radius"]
    clearance = F("foot_clearance", [Ix, Ip, Is], [("clearance", clearance)])
    derivative = _derivative(clearance, touching, free, suffix)
    substep = _substep(derivative, loaded, suffix)

    # The contact update at x: the stick/slip state, the wrench and the sensor's reading of it.
    pts, rts, _, pos, R3 = rim_state(q, z, p, s, ee_pose, ee_jacobian)
    fric_next = friction_update(pts, fric, s, rts)
    wrench = contact_wrench(q, z, fric_next, p, s, ee_pose, ee_jacobian)
    sensed = ca.vertcat(R3.T @ wrench[:3], R3.T @ wrench[3:])
    update = [("fric_next", fric_next), ("wrench", wrench), ("reading", sensed), ("min_gap", min_gap(pts))]
    update.append(("foot", ca.vertcat(pos, R3[:, 2])))  # recorded: the contact point and the sole's normal
    update.append(("stop_depth", fns["end_stops"](q, z, p)[3]))  # each joint's depth past its travel

    update_fn = F("contact_update", [Ix, Ifr, Ip, Is], update)

    # A control period: the update, the controller on the averaged reading, the actuators' saturation, then the
    # first substep.  The update is the plant's own function (sm_plant_step's), so that both paths agree exactly.
    sensor_sum, scale, sensed_in = ca.SX.sym("sensor_sum", 6), ca.SX.sym("scale"), ca.SX.sym("reading", 6)
    cs_next, u_raw = paper_control(
        cstate, t, q, z, (sensor_sum + sensed_in) * scale, control, p, ee_pose, ee_jacobian, rotation
    )
    g = unpack(CONTROL_LAYOUT, control)
    limits = ca.vertcat(g["base_torque_limit"] * ca.DM.ones(3), g["limits"])
    u_sat = ca.fmin(ca.fmax(u_raw, -limits), limits)
    head_ins = [Ix, ("cstate", cstate), ("sensor_sum", sensor_sum), ("scale", scale), ("t", t), Ip]
    head_ins += [("control", control), ("reading", sensed_in)]
    head = F("closed_loop_period_head", head_ins, [("cstate_next", cs_next), ("u_raw", u_raw), ("u", u_sat)])

    # The simulator table (the paper's Section 5): the plant driven by the measured wrench instead of the contact.
    reading = ca.SX.sym("reading", 6)  # the force sensor's: on the end effector at its contact point, foot frame
    _, R3 = ee_pose(q, p)
    measured = ca.vertcat(R3 @ reading[:3], R3 @ reading[3:])
    table_xdot = ca.vertcat(fns["qdot"](q, z), fns["forward_dynamics"](q, z, u, measured, p), measured[:3])
    table = F("table_derivative", [Ix, ("u", u), ("reading", reading), Ip], [("xdot", table_xdot)])

    # The controller alone, for a Python-side caller and the linearization (which opens loops by ``loop``).
    q_in, z_in, reading, loop = ca.SX.sym("q", nq), ca.SX.sym("z", nz), ca.SX.sym("reading", 6), ca.SX.sym("loop", 4)
    cs_alone, u_alone = paper_control(cstate, t, q_in, z_in, reading, control, p, ee_pose, ee_jacobian, rotation, loop)
    controller = [("cstate", cstate), ("t", t), ("q", q_in), ("z", z_in), ("reading", reading), ("control", control)]

    def inline_substep(x0, fric0, u0, p0, surface0, h0, wrench0):  # closed_loop_substep as SX, for the lanes
        return rk4(lambda xs: touching(xs, fric0, u0, p0, surface0), x0, h0, loaded(x0, u0, wrench0, p0))

    return [
        F("paper_control", [*controller, Ip, ("loop", loop)], [("cstate_next", cs_alone), ("u_raw", u_alone)]),
        derivative,
        substep,
        update_fn,
        _period(update_fn, head, substep, suffix),
        *(_lanes(update_fn, head, inline_substep, suffix) if lanes else []),
        _table_substep(table, suffix),
    ]


def _lanes(update: ca.Function, head: ca.Function, inline_substep: Callable, suffix: str) -> list[ca.Function]:
    """The loop's functions as SX for :mod:`derive.lanes` (aligned geometry): a period, a substep, an update.

    ``suffix`` is the aligned geometry's and the variant's (``_aligned``, ``_aligned_axes2``): the names are
    ``closed_loop_period_lanes<suffix>`` and so on.

    A run with several substeps per sample takes the first in the period and each further one as an
    update and a substep, as ``sm_run`` does.
    """
    x, fric, u = ca.SX.sym("x", update.size1_in(0)), ca.SX.sym("fric", NFRIC), ca.SX.sym("u", 5)
    p, surface = ca.SX.sym("p", update.size1_in(2)), ca.SX.sym("surface", update.size1_in(3))
    h, wrench = ca.SX.sym("h"), ca.SX.sym("wrench", 6)
    ins = [("x", x), ("fric", fric), ("u", u), ("p", p), ("surface", surface), ("h", h), ("wrench", wrench)]
    substep = named_function(
        "closed_loop_substep_lanes" + suffix, ins, [("x_next", inline_substep(x, fric, u, p, surface, h, wrench))]
    )
    outs = [update.name_out(i) for i in range(update.n_out())]
    update_ins = [("x", x), ("fric", fric), ("p", p), ("surface", surface)]
    contact = named_function("contact_update_lanes" + suffix, update_ins, list(zip(outs, update(x, fric, p, surface))))
    return [_period(update, head, inline_substep, suffix, lanes=True), substep, contact]


def _derivative(clearance: ca.Function, touching: ca.Function, free: ca.Function, suffix: str) -> ca.Function:
    """``closed_loop_derivative``: the state's rate, the contact's forces evaluated only when the foot can touch.

    Every rim point lies within the sole's radius of its centre, so a centre
    higher than the radius (plus :data:`CLEAR_MARGIN`, far above the rotation's round-off) over the
    surface means no point touches: the surface's wrench is exactly zero and
    its computation (half of a stage's operations) is skipped.
    """
    x, fric, u = ca.MX.sym("x", touching.size1_in(0)), ca.MX.sym("fric", NFRIC), ca.MX.sym("u", 5)
    p, surface = ca.MX.sym("p", touching.size1_in(3)), ca.MX.sym("surface", touching.size1_in(4))
    clear = clearance(x, p, surface) > CLEAR_MARGIN
    xdot = ca.if_else(clear, free(x, u, p), touching(x, fric, u, p, surface), True)
    names = ["x", "fric", "u", "p", "surface"]
    return ca.Function("closed_loop_derivative" + suffix, [x, fric, u, p, surface], [xdot], names, ["xdot"])


def _substep(derivative: ca.Function, loaded: ca.Function, suffix: str) -> ca.Function:
    """``closed_loop_substep``: RK4 over calls of one generated derivative, its first stage under a known wrench.

    ``wrench`` is the surface's wrench at the substep's start, which the
    contact update there has computed already: the first stage reuses it
    (``loaded``) instead of evaluating the contact again.  Calls, not the
    four stages inlined: the generated code of one stage is a quarter of
    the size, and the loop runs out of the instruction cache when a
    sample's code does not fit in it (measured: 1.3× faster per substep).
    """
    x, fric, u = ca.MX.sym("x", derivative.size1_in(0)), ca.MX.sym("fric", NFRIC), ca.MX.sym("u", 5)
    p, surface = ca.MX.sym("p", derivative.size1_in(3)), ca.MX.sym("surface", derivative.size1_in(4))
    h, wrench = ca.MX.sym("h"), ca.MX.sym("wrench", 6)
    x_next = rk4(lambda xs: derivative(xs, fric, u, p, surface), x, h, loaded(x, u, wrench, p))
    names = ["x", "fric", "u", "p", "surface", "h", "wrench"]
    return ca.Function("closed_loop_substep" + suffix, [x, fric, u, p, surface, h, wrench], [x_next], names, ["x_next"])


def _table_substep(derivative: ca.Function, suffix: str) -> ca.Function:
    """``table_substep``: one RK4 substep of the simulator table's plant, the sensor's reading held over it."""
    x, u, reading = ca.MX.sym("x", derivative.size1_in(0)), ca.MX.sym("u", 5), ca.MX.sym("reading", 6)
    p, h = ca.MX.sym("p", derivative.size1_in(3)), ca.MX.sym("h")
    x_next = rk4(lambda xs: derivative(xs, u, reading, p), x, h)
    names = ["x", "u", "reading", "p", "h"]
    return ca.Function("table_substep" + suffix, [x, u, reading, p, h], [x_next], names, ["x_next"])


def _period(update: ca.Function, head: ca.Function, substep: Callable, suffix: str, lanes: bool = False) -> ca.Function:
    """``closed_loop_period``: the contact update, the head (controller, saturation) and the first substep, one call.

    With ``lanes``, ``closed_loop_period_lanes``: the same as one SX function,
    for :mod:`derive.lanes`.  Lanes run one instruction stream, so the
    contact is not skipped when the foot is clear: its forces are exactly
    zero there, and the result is the short-circuited period's to rounding.
    """
    sym = ca.SX.sym if lanes else ca.MX.sym
    x, fric, cstate = sym("x", update.size1_in(0)), sym("fric", NFRIC), sym("cstate", head.size1_in(1))
    sensor_sum, scale, t = sym("sensor_sum", 6), sym("scale"), sym("t")
    p, surface, control, h = (
        sym("p", update.size1_in(2)),
        sym("surface", update.size1_in(3)),
        sym("control", head.size1_in(6)),
        sym("h"),
    )
    fric_next, wrench, reading, gap, foot, stop_depth = update(x, fric, p, surface)
    cstate_next, u_raw, u_sat = head(x, cstate, sensor_sum, scale, t, p, control, reading)
    x_next = substep(x, fric_next, u_sat, p, surface, h, wrench)
    ins = [("x", x), ("fric", fric), ("cstate", cstate), ("sensor_sum", sensor_sum), ("scale", scale), ("t", t)]
    ins += [("p", p), ("surface", surface), ("control", control), ("h", h)]
    outs = [("fric_next", fric_next), ("wrench", wrench), ("reading", reading), ("min_gap", gap), ("foot", foot)]
    outs += [("stop_depth", stop_depth), ("cstate_next", cstate_next), ("u_raw", u_raw), ("x_next", x_next)]
    if lanes:
        return named_function("closed_loop_period_lanes" + suffix, ins, outs)
    names_in, names_out = [n for n, _ in ins], [n for n, _ in outs]
    return ca.Function("closed_loop_period" + suffix, [v for _, v in ins], [v for _, v in outs], names_in, names_out)
