"""The rigid contact as CasADi functions: the constrained dynamics of Eqs. (3)–(7) in every contact mode, its impacts.

The foot is held by kinematic constraints whose multipliers are the contact's
wrench.  One function covers every mode because a mode is data, the
``rigid_mode_layout`` vector the C driver (``spacemanip/run/native/rigid_modes.c``)
sets from its mode logic:

- linear rows ``T (v + ω × r)`` on the velocity of the contact point ``r``
  (a rim point on an edge, the sole's centre when flat): ``T = I`` holds it,
  ``T = [n; 0; 0]`` keeps it on the surface while it slides;
- angular rows ``A ω`` about the axes ``A``: ``A = I`` holds a flat foot's
  orientation; a sole on one edge (a line through two rim points, ``l``
  along it) holds ``a = l × n`` and ``n`` and turns freely about ``l``;
- one row per joint held at an end stop, ``ż_j`` (the gimbal's roll hinge has its own stops).

Rows switched off by ``active`` get a unit diagonal and a zero right-hand
side, so their multiplier is exactly zero and the system keeps its size
(free flight is the same function with no row on).  The multipliers push
along ``forces``: ``D = T`` except a sliding normal, ``n − μ s``, which
makes the system unsymmetric; it is solved by an LU factorization without
pivoting (a pivot vanishes only where Coulomb friction has no solution, the
Painlevé paradox).  Every constraint is drift-stabilized (Baumgarte,
:data:`BAUMGARTE`).  With the paper's six rows the solve is that of
``constrained_dynamics`` (``derive/codegen.py``), which the tests compare.
"""

from __future__ import annotations

import casadi as ca

from derive.end_stops import joint_stops
from derive.layouts import N_RIM, SURFACE_LAYOUT, rigid_mode_layout, size, state_layout
from derive.linear_algebra import cholesky_solve, lu_solve
from derive.to_casadi import named_function, unpack

BAUMGARTE = 50.0  # rad/s: constraint drift decays in ~20 ms, ω_b h = 0.05 at 1 kHz


def n_rows(axes: int = 1) -> int:
    """The rows of a mode of the variant with ``axes`` compliance hinges: linear (3), angular (3), its stops."""
    return 6 + len(joint_stops(axes))


def _split(x, axes: int):
    """``q`` and ``z`` of the driver's state ``x`` (``state_layout(axes)``)."""
    nq, nz = (n for _, n in state_layout(axes)[:2])
    return x[:nq], x[nq : nq + nz]


def _matrix3(v: ca.SX) -> ca.SX:
    """A 3×3 matrix from 9 entries, row-major (the C driver's order)."""
    return ca.vertcat(*[ca.horzcat(v[3 * i], v[3 * i + 1], v[3 * i + 2]) for i in range(3)])


def _rotation_error(E: ca.SX) -> ca.SX:
    """The small-angle rotation vector of ``E`` (its skew part), the flat foot's orientation error."""
    return 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])


def constraint_rows(x, mode, p, fns: dict[str, ca.Function], stops: bool = True, axes: int = 1) -> dict[str, ca.SX]:
    """The mode's rows on ``ż`` (``C``, ``D``: ``n_rows(axes)`` × nz, or 6 × nz without the stops' rows), their
    velocities, biases, errors.

    Also the kinematics the wrench needs: the contact point's offset ``r``
    (inertial) and the rows' mask.
    """
    q, z = _split(x, axes)
    nz = z.numel()
    m = unpack(rigid_mode_layout(axes), mode)
    pos, R3 = fns["ee_pose"](q, p)
    J = fns["ee_jacobian"](q, p)
    Jb = fns["ee_bias_acceleration"](q, z, p)
    twist = J @ z
    omega = twist[3:]
    r = R3 @ m["point"]
    T, D, A = _matrix3(m["rows"]), _matrix3(m["forces"]), _matrix3(m["angular"])
    # The point's velocity v + ω × r as rows on ż: J_v − [r]× J_ω.
    J_point = J[:3, :] - ca.skew(r) @ J[3:, :]
    held = joint_stops(axes) if stops else ()
    E = ca.SX.zeros(len(held), nz)
    stop_velocity, stop_error = [], []
    for j, (_, _, _, iq, iz) in enumerate(held):
        E[j, iz] = 1
        stop_velocity.append(z[iz])
        stop_error.append(q[iq] - m["stop_target"][j])
    point_velocity = twist[:3] + ca.cross(omega, r)
    point_bias = Jb[:3] + ca.cross(Jb[3:], r) + ca.cross(omega, ca.cross(omega, r))
    return {
        "C": ca.vertcat(T @ J_point, A @ J[3:, :], E),
        "D": ca.vertcat(D @ J_point, A @ J[3:, :], E),
        "velocity": ca.vertcat(T @ point_velocity, A @ omega, *stop_velocity),
        "bias": ca.vertcat(T @ point_bias, A @ Jb[3:], ca.SX.zeros(len(held))),
        "error": ca.vertcat(
            T @ (pos + r - m["anchor"]), A @ _rotation_error(R3 @ _matrix3(m["anchor_rotation"]).T), *stop_error
        ),
        "active": m["active"][: 6 + len(held)],
        "forces": D,
        "angular": A,
        "r": r,
    }


def _masked(A: ca.SX, active: ca.SX) -> ca.SX:
    """``A`` on the active rows and columns, the identity on the others (their unknowns exactly zero)."""
    n = A.shape[0]
    out = ca.SX(n, n)
    for i in range(n):
        for j in range(n):
            out[i, j] = active[i] * active[j] * A[i, j]
        out[i, i] += 1 - active[i]
    return out


def rigid_derivative(
    x, u, mode, p, fns: dict[str, ca.Function], stops: bool = True, axes: int = 1
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """ẋ under the mode's constraints, the contact's wrench (inertial, at the contact point) and the stops' forces.

    ``M ż = Q − h + Dᵀ λ`` with ``C ż = −2 ω_b C z − ω_b² e − b`` (``e`` the
    rows' position errors, ``b = Ċ z`` their acceleration bias): one solve of
    ``M`` for the rows and the free acceleration, then the rows' system
    ``C M⁻¹ Dᵀ λ = rhs − C M⁻¹ (Q − h)``.  Without ``stops`` the
    stops' rows are left out (their forces zero): 22 % fewer operations for
    the usual case, no joint at a stop.
    """
    q, z = _split(x, axes)
    rows = constraint_rows(x, mode, p, fns, stops, axes)
    n = rows["C"].shape[0]
    active = rows["active"]
    C = ca.diag(active) @ rows["C"]
    D = ca.diag(active) @ rows["D"]
    M = fns["mass_matrix"](q, p)
    free = fns["generalized_force"](q, z, u, ca.SX.zeros(6), p) - fns["bias"](q, z, p)
    Y = cholesky_solve(M, ca.horzcat(D.T, free))
    rhs = -2.0 * BAUMGARTE * rows["velocity"] - BAUMGARTE**2 * rows["error"] - rows["bias"]
    lam = lu_solve(_masked(C @ Y[:, :n], active), active * (rhs - C @ Y[:, n]))
    zdot = Y[:, n] + Y[:, :n] @ lam
    force = rows["forces"].T @ lam[:3]
    wrench = ca.vertcat(force, ca.cross(rows["r"], force) + rows["angular"].T @ lam[3:6])
    stop_force = lam[6:] if stops else ca.SX.zeros(len(joint_stops(axes)))
    return ca.vertcat(fns["qdot"](q, z), zdot, force), wrench, stop_force


def rigid_impact(x, mode, target, keep, p, fns: dict[str, ca.Function], axes: int = 1) -> tuple[ca.SX, ca.SX, ca.SX]:
    """The impulse that brings the mode's rows to ``target`` velocities: ``C M⁻¹ Cᵀ Λ = target − C z``.

    A row with ``keep`` = 1 keeps its velocity instead (right-hand side 0): a
    contact that carries on through a joint's stop impact.

    Returns ``Λ`` (the rows' impulses), ``M⁻¹ Cᵀ`` (so that the driver can
    apply a ``Λ`` it has limited to the friction cone: ``Δz = M⁻¹ Cᵀ Λ``) and
    the rows' velocities before the impact.
    """
    q, z = _split(x, axes)
    rows = constraint_rows(x, mode, p, fns, axes=axes)
    active = rows["active"]
    C = ca.diag(active) @ rows["C"]
    response = cholesky_solve(fns["mass_matrix"](q, p), C.T)
    velocity = C @ z
    impulse = lu_solve(_masked(C @ response, active), active * (1 - keep) * (target - velocity))
    return impulse, response, velocity


def build_rigid(fns: dict[str, ca.Function], geometry, suffix: str, rk4, axes: int = 1) -> list[ca.Function]:
    """``rigid_derivative``, ``rigid_step`` (an RK4 step), ``rigid_impact``, ``rigid_kinematics``, ``rigid_rim``.

    The derivative and the step come twice: with the stops' rows, and
    without (``rigid_no_stops_*``, which the driver calls while no stop
    holds a joint).  ``geometry`` maps the parameter vector (the aligned
    geometry's fixed entries, or none), ``rk4`` is the closed loop's integrator; ``fns`` are the model
    functions of the variant with ``axes`` compliance hinges, ``suffix`` ends every name.
    """
    nx, n_mode = size(state_layout(axes)), size(rigid_mode_layout(axes))
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", 5)
    mode, target = ca.SX.sym("mode", n_mode), ca.SX.sym("target", n_rows(axes))
    keep = ca.SX.sym("keep", n_rows(axes))
    p_in = ca.SX.sym("p", fns["ee_pose"].size1_in(1))
    surface = ca.SX.sym("surface", size(SURFACE_LAYOUT))
    p = geometry(p_in)
    Ix, Iu, Im, Ip = ("x", x), ("u", u), ("mode", mode), ("p", p_in)
    derivatives, steps = [], []
    xm, um, mm = ca.MX.sym("x", nx), ca.MX.sym("u", 5), ca.MX.sym("mode", n_mode)
    pm, hm = ca.MX.sym("p", p_in.numel()), ca.MX.sym("h")
    for stops, name in ((True, "rigid"), (False, "rigid_no_stops")):
        xdot, wrench, stop_force = rigid_derivative(x, u, mode, p, fns, stops, axes)
        derivative = named_function(
            f"{name}_derivative{suffix}",
            [Ix, Iu, Im, Ip],
            [("xdot", xdot), ("wrench", wrench), ("stop_force", stop_force)],
        )
        x_next = rk4(lambda xs, f=derivative: f(xs, um, mm, pm)[0], xm, hm)
        names = ["x", "u", "mode", "p", "h"]
        steps.append(ca.Function(f"{name}_step{suffix}", [xm, um, mm, pm, hm], [x_next], names, ["x_next"]))
        derivatives.append(derivative)
    impulse, response, velocity = rigid_impact(x, mode, target, keep, p, fns, axes)
    impact = named_function(
        "rigid_impact" + suffix,
        [Ix, Im, ("target", target), ("keep", keep), Ip],
        [("impulse", impulse), ("response", response), ("velocity", velocity)],
    )
    # The geometry the mode logic reads: each rim point's gap, the contact point, the foot's rotation, its twist.
    s = unpack(SURFACE_LAYOUT, surface)
    q, z = _split(x, axes)
    pos, R3 = fns["ee_pose"](q, p)
    rim = ca.SX.sym("rim", 3, N_RIM)
    gaps = ca.vertcat(*[ca.dot(s["normal"], pos + R3 @ rim[:, i]) - s["offset"] for i in range(rim.shape[1])])
    R_rows = ca.vertcat(*[R3[i, j] for i in range(3) for j in range(3)])
    kinematics = named_function(
        "rigid_kinematics" + suffix,
        [Ix, ("rim", rim), Ip, ("surface", surface)],
        [("gaps", gaps), ("position", pos), ("rotation", R_rows), ("twist", fns["ee_jacobian"](q, p) @ z)],
    )
    # Every rim point's velocity rows J_i (v + ω × r_i on ż, inertial) and M⁻¹ J_iᵀ: the Delassus blocks
    # J_i M⁻¹ J_jᵀ of the driver's impulse solve over the rim (a multi-point impact, a time step at the paradox).
    J = fns["ee_jacobian"](q, p)
    J_rim = ca.vertcat(*[J[:3, :] - ca.skew(R3 @ rim[:, i]) @ J[3:, :] for i in range(rim.shape[1])])
    rim_rows = named_function(
        "rigid_rim" + suffix,
        [Ix, ("rim", rim), Ip],
        [("rows", J_rim), ("response", cholesky_solve(fns["mass_matrix"](q, p), J_rim.T))],
    )
    return [*derivatives, *steps, impact, kinematics, rim_rows]
