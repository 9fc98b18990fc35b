"""Symbolic model of the free-floating space manipulator, paper Section 2.

Bodies: −1 inertial, 0 main body, 1 upper link (rotary joint), 2 lower link
(linear joint), 3 end effector (passive compliance hinge).  ``A_ij`` maps
components in frame j to components in frame i (paper notation).

The paper's cross-product matrix satisfies ``x̃ y = y × x`` (so that
``v1r = A10 (v0r + r̃0 ω̂0)`` is the velocity of the joint), i.e.
``x̃ = −skew(x)``; :func:`tilde` implements that convention and
:func:`skew` the usual one.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derive.symbols import Symbols, make_symbols


def skew(x: sp.Matrix) -> sp.Matrix:
    """Usual cross-product matrix: ``skew(x) y = x × y``."""
    return sp.Matrix([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])


def tilde(x: sp.Matrix) -> sp.Matrix:
    """The paper's cross-product matrix ``x̃`` with ``x̃ y = y × x``."""
    return -skew(x)


def quaternion_to_rotation(quat: sp.Matrix) -> sp.Matrix:
    """Rotation from base-frame to inertial components of the quaternion (w, x, y, z), unit or not.

    It is the rotation of ``q/|q|``: orthonormal off the unit sphere too, where an
    integrator's stages leave the quaternion, so that the kinetic energy, the
    momenta and the attitude-factored mass matrix (``m I`` for the base's
    translation) describe one and the same rigid motion at every state.
    """
    w, x, y, z = quat
    s = 2 / (w**2 + x**2 + y**2 + z**2)
    return sp.Matrix(
        [
            [1 - s * (y**2 + z**2), s * (x * y - w * z), s * (x * z + w * y)],
            [s * (x * y + w * z), 1 - s * (x**2 + z**2), s * (y * z - w * x)],
            [s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x**2 + y**2)],
        ]
    )


def axis_rotation(axis: sp.Matrix, angle: sp.Expr) -> sp.Matrix:
    """Rodrigues' rotation by ``angle`` about the unit vector ``axis``.

    The result maps components in the rotated (child) frame to the parent frame,
    i.e. it is ``A_parent,child``.
    """
    k = skew(axis)
    return sp.eye(3) + sp.sin(angle) * k + (1 - sp.cos(angle)) * (k * k)


def quaternion_rate(quat: sp.Matrix, omega_body: sp.Matrix) -> sp.Matrix:
    """Quaternion derivative ½ q ⊗ (0, ω) for ω in the body frame."""
    w, x, y, z = quat
    wx, wy, wz = omega_body
    return sp.Rational(1, 2) * sp.Matrix(
        [
            -x * wx - y * wy - z * wz,
            w * wx + y * wz - z * wy,
            w * wy + z * wx - x * wz,
            w * wz + x * wy - y * wx,
        ]
    )


def _blocks(rows: list[list[sp.Matrix | None]], shape: tuple[int, int] = (3, 3)) -> sp.Matrix:
    """Assemble a block matrix; ``None`` stands for a zero block."""
    zero = sp.zeros(*shape)
    return sp.Matrix(sp.BlockMatrix([[zero if b is None else b for b in row] for row in rows]))


@dataclass(frozen=True)
class Frames:
    """Rotations of the chain: ``A[(i, j)]`` maps frame-j components to frame i."""

    A: dict[tuple[int, int], sp.Matrix]

    def __call__(self, i: int, j: int) -> sp.Matrix:
        return self.A[(i, j)]


def chain_frames(s: Symbols) -> Frames:
    """All rotations ``A_ij`` between the frames −1, 0, 1, 2, 3."""
    P = s.params
    q = s.q
    C0 = quaternion_to_rotation(q[3:7, 0])  # A_{-1,0}
    R01 = axis_rotation(P["link1.joint_axis"], q[7])  # A_{0,1}
    R12 = sp.eye(3)  # the linear joint does not rotate: A_{1,2} = I
    R23 = axis_rotation(P["compliance.axis"], q[9])  # A_{2,3}: the pitch hinge
    if s.axes == 2:  # a gimbal: the roll hinge after it, about the foot's own x axis (its ring is massless)
        R23 = R23 * axis_rotation(sp.Matrix([1, 0, 0]), q[10])
    parent = {(-1, 0): C0, (0, 1): R01, (1, 2): R12, (2, 3): R23}
    A: dict[tuple[int, int], sp.Matrix] = {}
    for i in range(-1, 4):
        A[(i, i)] = sp.eye(3)
    for (i, j), R in parent.items():
        A[(i, j)] = R
        A[(j, i)] = R.T
    for i in range(-1, 4):
        for j in range(i + 2, 4):
            A[(i, j)] = A[(i, j - 1)] * A[(j - 1, j)]
            A[(j, i)] = A[(i, j)].T
    return Frames(A)


@dataclass(frozen=True)
class Geometry:
    """Vectors of Section 2, each in its own body's frame.

    ``r[i]`` goes from the origin of frame i to the origin of frame i+1
    (``r[-1]`` is the base position, inertial); ``R[i]`` from the origin of
    frame i to the centre of mass of body i; ``rdot1`` is ṙ1, the linear
    joint's rate in frame 1.
    """

    r: dict[int, sp.Matrix]
    R: dict[int, sp.Matrix]
    rdot1: sp.Matrix


def chain_geometry(s: Symbols) -> Geometry:
    """Joint offsets and centre-of-mass offsets of the chain."""
    P = s.params
    e_lin = P["link2.joint_axis"]
    r = {
        -1: s.q[0:3, 0],
        0: P["main_body.joint_position"],
        1: s.q[8] * e_lin,
        2: P["link2.hinge_position"],
    }
    R = {0: sp.zeros(3, 1), 1: P["link1.com"], 2: P["link2.com"], 3: P["end_effector.com"]}
    return Geometry(r=r, R=R, rdot1=s.z[3] * e_lin)


# ---------------------------------------------------------------- Eq. (2) blocks
def calL_r(A: Frames, g: Geometry) -> sp.Matrix:
    """𝓛r of Eq. (2): 15×12, rows (ṙ−1, ṙ1, ω̂0, ω̂1, ω̂3), columns bodies 0–3."""
    T = tilde
    return _blocks(
        [
            [A(0, -1).T, A(1, -1).T, A(2, -1).T, A(3, -1).T],
            [None, None, A(2, 1).T, A(3, 1).T],
            [None, T(g.r[0]).T * A(1, 0).T, T(g.r[0]).T * A(2, 0).T, T(g.r[0]).T * A(3, 0).T],
            [None, None, T(g.r[1]).T * A(2, 1).T, T(g.r[1]).T * A(3, 1).T + A(2, 1).T * T(g.r[2]).T * A(3, 2).T],
            [None, None, None, None],
        ]
    )


def calL_R(A: Frames, g: Geometry) -> sp.Matrix:
    """𝓛R of Eq. (2): centre-of-mass offsets, 15×12.

    The paper prints the (ω̂1, body 2) block as ``R̃2ᵀ A21ᵀ``; the velocity
    ``R̃2 ω̂2 = R̃2 A21 ω̂1`` needs ``A21ᵀ R̃2ᵀ``.  The two agree here because
    the linear joint keeps A21 = I; the correct form is used.
    """
    T = tilde
    return _blocks(
        [
            [None] * 4,
            [None] * 4,
            [None] * 4,
            [None, T(g.R[1]).T, A(2, 1).T * T(g.R[2]).T, None],
            [None, None, None, T(g.R[3]).T],
        ]
    )


def calH(A: Frames) -> sp.Matrix:
    """H of Eq. (2), 15×15: ``Hᵀ z`` gives the absolute rates ω̂."""
    I3 = sp.eye(3)
    return _blocks(
        [
            [I3, None, None, None, None],
            [None, I3, None, None, None],
            [None, None, I3, A(1, 0).T, A(3, 0).T],
            [None, None, None, I3, A(3, 1).T],
            [None, None, None, None, I3],
        ]
    )


def inertia(moments: sp.Matrix) -> sp.Matrix:
    """Inertia matrix about the centre of mass from principal moments in the body frame."""
    return sp.diag(*moments)


def calJ(A: Frames, s: Symbols) -> sp.Matrix:
    """J of Eq. (2): diag[O, O, J0, J1 + A21ᵀ J2 A21, J3], 15×15."""
    P = s.params
    J = [inertia(P[f"{b}.inertia"]) for b in ("main_body", "link1", "link2", "end_effector")]
    return sp.diag(sp.zeros(3), sp.zeros(3), J[0], J[1] + A(2, 1).T * J[2] * A(2, 1), J[3])


def calM(s: Symbols) -> sp.Matrix:
    """M of Eq. (2): diag[M0, M1, M2, M3] with Mi = mi I3, 12×12."""
    P = s.params
    return sp.diag(*[P[f"{b}.mass"][0] * sp.eye(3) for b in ("main_body", "link1", "link2", "end_effector")])


def joint_selection(s: Symbols) -> sp.Matrix:
    """S, 15×n: the paper's full rate vector (ṙ, ṙ1, ω0, ω10, ω32) = S z.

    The joints admit one axis each: ṙ1 = ḋ e_lin, ω10 = θ̇1 e_rot, ω32 = φ̇ e_hinge
    (ω32 in frame 3).  A gimbal's foot turns about the pitch axis seen from
    the rolled foot, ``Rx(ψ)ᵀ e_hinge``, and about its own x: ω32 = φ̇ Rx(ψ)ᵀ e_hinge + ψ̇ x.
    """
    P = s.params
    S = sp.zeros(15, s.z.rows)
    S[0:3, 0:3] = sp.eye(3)
    S[3:6, 3] = P["link2.joint_axis"]
    S[6:9, 4:7] = sp.eye(3)
    S[9:12, 7] = P["link1.joint_axis"]
    if s.axes == 2:
        x = sp.Matrix([1, 0, 0])
        S[12:15, 8] = axis_rotation(x, s.q[10]).T * P["compliance.axis"]
        S[12:15, 9] = x
    else:
        S[12:15, 8] = P["compliance.axis"]
    return S


@dataclass(frozen=True)
class Model:
    """The symbolic model: all expressions that ``derive.codegen`` exports."""

    s: Symbols
    A: Frames
    geometry: Geometry
    mass_matrix: sp.Matrix
    body_velocity: dict[int, sp.Matrix]  # Vi, 3×n: COM velocity in frame i = Vi z
    body_rate: dict[int, sp.Matrix]  # Wi, 3×n: angular velocity in frame i = Wi z
    body_position: dict[int, sp.Matrix]  # COM position, inertial
    body_rotation: dict[int, sp.Matrix]  # A_{-1,i}
    qdot: sp.Matrix
    contact_position: sp.Matrix
    ee_jacobian: sp.Matrix


def build_model(s: Symbols | None = None) -> Model:
    """Build the kinematics and the Eq. (2) mass matrix.

    ``mass_matrix`` is ``Sᵀ H {(𝓛r + 𝓛R) M (𝓛rᵀ + 𝓛Rᵀ) + J} Hᵀ S``, so that the
    generalized momentum of Eq. (2) is ``L = mass_matrix z``; S selects the
    joints' axes (:func:`joint_selection`).
    """
    s = s or make_symbols()
    A = chain_frames(s)
    g = chain_geometry(s)
    L = calL_r(A, g) + calL_R(A, g)
    H = calH(A)
    S = joint_selection(s)
    HS = H.T * S  # ω̂ = Hᵀ S z
    V_all = L.T * HS  # 12×9, body COM velocities in own frames
    # Eq. (2) associated as (Lᵀ Hᵀ S)ᵀ M (Lᵀ Hᵀ S) + (Hᵀ S)ᵀ J (Hᵀ S): the same
    # product, but through the 12×9 and 15×9 factors instead of 15×15 blocks.
    mass_matrix = V_all.T * calM(s) * V_all + HS.T * calJ(A, s) * HS
    body_velocity = {i: V_all[3 * i : 3 * i + 3, :] for i in range(4)}
    body_rate = {0: HS[6:9, :], 1: HS[9:12, :], 2: A(2, 1) * HS[9:12, :], 3: HS[12:15, :]}

    rot = {i: A(-1, i) for i in range(4)}
    origin = {0: g.r[-1]}
    for i in range(1, 4):
        origin[i] = origin[i - 1] + rot[i - 1] * g.r[i - 1]
    body_position = {i: origin[i] + rot[i] * g.R[i] for i in range(4)}
    contact_position = origin[3] + rot[3] * s.params["end_effector.contact_point"]

    z = s.z
    qdot = sp.Matrix.vstack(z[0:3, 0], quaternion_rate(s.q[3:7, 0], z[4:7, 0]), sp.Matrix([z[7], z[3], *z[8:, 0]]))

    # Velocity of the contact point: origin of frame 3 plus ω̂3 × c, in frame 3.
    c = s.params["end_effector.contact_point"]
    V3_origin = body_velocity[3] - tilde(g.R[3]) * body_rate[3]
    v_contact_3 = V3_origin + tilde(c) * body_rate[3]
    ee_jacobian = sp.Matrix.vstack(rot[3] * v_contact_3, rot[3] * body_rate[3])
    return Model(
        s=s,
        A=A,
        geometry=g,
        mass_matrix=mass_matrix,
        body_velocity=body_velocity,
        body_rate=body_rate,
        body_position=body_position,
        body_rotation=rot,
        qdot=qdot,
        contact_position=contact_position,
        ee_jacobian=ee_jacobian,
    )
