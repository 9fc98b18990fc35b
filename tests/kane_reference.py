"""An independent model of the same robot with ``sympy.physics.mechanics`` (Kane's method).

It shares nothing with ``derive/`` but the parameter names: frames, points and
loads are built from scratch, the base orientation uses Euler angles instead
of a quaternion, and the generalized speeds are chosen equal to the paper's
z (Eq. 1) so that the mass matrices can be compared entry by entry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp
from scipy.spatial.transform import Rotation
from sympy.physics import mechanics as me

from spacemanip.config.params import Params


def _vec(frame: me.ReferenceFrame, v) -> me.Vector:
    return float(v[0]) * frame.x + float(v[1]) * frame.y + float(v[2]) * frame.z


@dataclass
class KaneModel:
    """Numeric mass matrix and forcing of Kane's equations ``M u̇ = F``."""

    mass: object  # callable(q_euler, u) -> (n, n), n = 9 (one axis) or 10 (two)
    forcing: object  # callable(q_euler, u, inputs, f_ee) -> (n,)
    dcm: object  # callable(euler) -> base-to-inertial rotation
    qdot: object  # callable(q_euler, u) -> (n,): the kinematical equations solved for the coordinates' rates
    end_effector: object  # callable(q_euler, u) -> contact point, E-to-inertial rotation, its velocity, E's rate

    def state_from_quaternion_model(self, q: np.ndarray) -> np.ndarray:
        """Our q (with a quaternion) as Kane's coordinates (with body-fixed XYZ Euler angles)."""
        w, x, y, z = q[3:7]
        euler = Rotation.from_quat([x, y, z, w]).as_euler("XYZ")
        return np.concatenate([q[0:3], euler, q[7:]])


def build_kane_model(params: Params) -> KaneModel:
    """Kane's equations for ``params`` (numbers substituted before the derivation)."""
    t = me.dynamicsymbols._t
    gimbal = params.compliance.axes == 2
    x, y, zc, e1, e2, e3, th, d, phi, psi = me.dynamicsymbols("x y zc e1 e2 e3 th d phi psi")
    u = me.dynamicsymbols("u1:11" if gimbal else "u1:10")
    coords = [x, y, zc, e1, e2, e3, th, d, phi, *([psi] if gimbal else [])]
    tau = sp.symbols("tau0x tau0y tau0z tau1 f2")
    fe = sp.symbols("fx fy fz mx my mz")
    P = params

    N = me.ReferenceFrame("N")
    B = N.orientnew("B", "Body", [e1, e2, e3], "XYZ")
    Bq = N.orientnew("Bq", "Body", [e1, e2, e3], "XYZ")  # a twin whose rate is the Euler one
    L1 = me.ReferenceFrame("L1")
    L1.orient_axis(B, _vec(B, P.link1.joint_axis), th)
    G = me.ReferenceFrame("G")  # the pitch hinge's child: the foot itself, or a gimbal's massless ring
    G.orient_axis(L1, _vec(L1, P.compliance.axis), phi)
    if gimbal:
        E = me.ReferenceFrame("E")
        E.orient_axis(G, G.x, psi)
    else:
        E = G

    # Angular and linear velocities are stated in the speeds directly (the
    # kinematical equations only tie the Euler rates to u5..u7), which keeps
    # Kane's expressions small.
    B.set_ang_vel(N, u[4] * B.x + u[5] * B.y + u[6] * B.z)
    L1.set_ang_vel(B, u[7] * _vec(L1, P.link1.joint_axis))
    G.set_ang_vel(L1, u[8] * _vec(G, P.compliance.axis))
    if gimbal:
        E.set_ang_vel(G, u[9] * G.x)
    base = me.Point("base")
    base.set_vel(N, u[0] * N.x + u[1] * N.y + u[2] * N.z)
    joint = base.locatenew("joint", _vec(B, P.main_body.joint_position))
    joint.v2pt_theory(base, N, B)
    link1_com = joint.locatenew("l1", _vec(L1, P.link1.com))
    link1_com.v2pt_theory(joint, N, L1)
    o2 = joint.locatenew("o2", d * _vec(L1, P.link2.joint_axis))
    o2.set_vel(L1, u[3] * _vec(L1, P.link2.joint_axis))
    o2.v1pt_theory(joint, N, L1)
    link2_com = o2.locatenew("l2", _vec(L1, P.link2.com))
    link2_com.v2pt_theory(o2, N, L1)
    hinge = o2.locatenew("hinge", _vec(L1, P.link2.hinge_position))
    hinge.v2pt_theory(o2, N, L1)
    ee_com = hinge.locatenew("l3", _vec(E, P.end_effector.com))
    ee_com.v2pt_theory(hinge, N, E)
    contact = hinge.locatenew("c", _vec(E, P.end_effector.contact_point))
    contact.v2pt_theory(hinge, N, E)

    w_B = Bq.ang_vel_in(N).express(B)
    kd = [
        x.diff(t) - u[0],
        y.diff(t) - u[1],
        zc.diff(t) - u[2],
        d.diff(t) - u[3],
        w_B.dot(B.x) - u[4],
        w_B.dot(B.y) - u[5],
        w_B.dot(B.z) - u[6],
        th.diff(t) - u[7],
        phi.diff(t) - u[8],
        *([psi.diff(t) - u[9]] if gimbal else []),
    ]

    def body(name, frame, com, section):
        I = section.inertia
        return me.RigidBody(name, com, frame, section.mass, (me.inertia(frame, *I), com))

    bodies = [
        body("B0", B, base, P.main_body),
        body("B1", L1, link1_com, P.link1),
        body("B2", L1, link2_com, P.link2),
        body("B3", E, ee_com, P.end_effector),
    ]
    a_rot = _vec(L1, P.link1.joint_axis)
    a_lin = _vec(L1, P.link2.joint_axis)
    a_hinge = _vec(G, P.compliance.axis)
    c = P.compliance
    tau3 = -c.stiffness * (phi - c.rest_angle) - c.damping * u[8]
    loads = [
        (B, tau[0] * B.x + tau[1] * B.y + tau[2] * B.z),
        (L1, tau[3] * a_rot),
        (B, -tau[3] * a_rot),
        (o2, tau[4] * a_lin),  # the linear joint pushes link 2 ...
        (joint, -tau[4] * a_lin),  # ... and link 1 back, at a point of link 1 on the line of action
        (G, tau3 * a_hinge),
        (L1, -tau3 * a_hinge),
        (contact, fe[0] * N.x + fe[1] * N.y + fe[2] * N.z),
        (E, fe[3] * N.x + fe[4] * N.y + fe[5] * N.z),
    ]
    if gimbal:
        r = P.roll
        tau_roll = -r.stiffness * (psi - r.rest_angle) - r.damping * u[9]
        loads += [(E, tau_roll * G.x), (G, -tau_roll * G.x)]
    kane = me.KanesMethod(N, q_ind=coords, u_ind=u, kd_eqs=kd)
    kane.kanes_equations(bodies, loads)
    M = kane.mass_matrix
    F = kane.forcing.subs(kane.kindiffdict())
    mass = sp.lambdify([coords, u], M, cse=True)
    forcing = sp.lambdify([coords, u, tau, fe], F, cse=True)
    dcm = sp.lambdify([[e1, e2, e3]], N.dcm(B))
    rates = kane.kindiffdict()
    qdot = sp.lambdify([coords, u], [rates[c.diff(t)] for c in coords], cse=True)
    pos = contact.pos_from(base) + x * N.x + y * N.y + zc * N.z  # the base's centre of mass is at (x, y, zc)
    ee = sp.lambdify(
        [coords, u],
        [pos.to_matrix(N), N.dcm(E), contact.vel(N).to_matrix(N), E.ang_vel_in(N).to_matrix(N)],
        cse=True,
    )

    def end_effector(qk, uk):
        p, R, v, w = ee(qk, uk)
        return (
            np.asarray(p, dtype=float).ravel(),
            np.asarray(R, dtype=float),
            np.asarray(v, dtype=float).ravel(),
            np.asarray(w, dtype=float).ravel(),
        )

    return KaneModel(
        mass=lambda qk, uk: np.asarray(mass(qk, uk), dtype=float),
        forcing=lambda qk, uk, inp, f: np.asarray(forcing(qk, uk, inp, f), dtype=float).reshape(-1),
        dcm=lambda e: np.asarray(dcm(e), dtype=float),
        qdot=lambda qk, uk: np.asarray(qdot(qk, uk), dtype=float),
        end_effector=end_effector,
    )
