"""The exact linearization, by CasADi's AD, of the closed loop while pushing (gain design, Eqs. 10–14).

The operating point is a state of the nonlinear run with the foot flat on the
compliant surface, pushing at F_d.  Around it the model is the whole
9-DOF plant, the linearized contact (Hunt–Crossley stiffness and damping on
every rim point, the stuck friction springs), the compliance hinge and the
controller's inner laws; what is left open is one loop at a time:

- ``force``: input the normal command w_n of Eq. (8)–(9), output the normal
  force the sensor reads; the attitude law, the tangential PI and the
  contact-velocity damping are closed inside;
- ``attitude``: input the base torque about the lateral (pitch) axis, outputs
  the attitude error and rate about it (what Eq. 12 feeds back); the force
  loops are closed inside.  Above ~1 rad/s it is Eq. (14)'s ``1/(K33 s²)``
  to within 10 %; below ~0.3 rad/s the contact couples the base to slow,
  lightly damped modes (0.05–0.26 rad/s) whose periods exceed the push.

Both are discrete-time, with the sample-and-hold of each rate.  The base keeps
drifting while it pushes, so this is a linearization
along the trajectory at one instant, not about an equilibrium.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from spacemanip.config.gains import Gains
from spacemanip.config.robot import Robot
from spacemanip.config.scenario import Scenario
from spacemanip.model.backend import casadi_function
from spacemanip.model.contact import surface_vector
from spacemanip.model.layout import CSTATE, CSTATE_LAYOUT, FRIC, LOOP_LAYOUT, LOOP_VARIANT, NFRIC, Variant, size
from spacemanip.run.control import control_vector
from spacemanip.run.simulation import simulate

__all__ = ["LinearLoop", "OperatingPoint", "linearize", "operating_point"]



def state_names(v: Variant = LOOP_VARIANT) -> tuple[str, ...]:
    """The local state of the linearization for model variant ``v``: base position, attitude as a rotation
    vector from the operating point's, the joints (a gimbal's roll too), the generalized velocities (Eq. 1),
    then the force PI's two integrators."""
    return (*("x", "y", "z", "rot_x", "rot_y", "rot_z"), *v.coordinates[v.joints], *v.velocities, "int_Ft", "int_Fn")


STATE_NAMES = state_names()  # the paper's one-axis model's


@dataclass(frozen=True)
class OperatingPoint:
    """A pushing state: robot state, contact anchors, the integrators' values and the surface it rests on.

    Parameters
    ----------
    scenario, gains
        The case and the controller's gains.
    q, z
        The robot's state there (Eq. 1).
    anchors
        Where each rim point is stuck, inertial.
    t
        The time of the state, s.
    """

    scenario: Scenario
    gains: Gains
    q: np.ndarray
    z: np.ndarray
    anchors: np.ndarray  # (n_rim, 3) stuck contact anchors, inertial
    t: float


@dataclass(frozen=True)
class LinearLoop:
    """A discrete-time plant ``x₊ = A x + B u, y = C x + D u`` (period ``dt``) with one loop left open.

    Parameters
    ----------
    A, B, C, D
        The discrete-time matrices.
    inputs, outputs, states
        The names of u, y and x.
    dt
        The period, s.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    dt: float
    states: tuple[str, ...] = STATE_NAMES


def operating_point(scenario: Scenario, gains: Gains, after_touchdown: float = 3.0) -> OperatingPoint:
    """Run the nonlinear loop to ``after_touchdown`` s into the push and take its state there.

    Parameters
    ----------
    scenario, gains
        The case and the gains to run it with.
    after_touchdown
        S into the push, after its reference has risen.
    """
    # A push whose reference rises takes that much longer to reach its operating point.
    duration = scenario.approach_time + after_touchdown + scenario.push_rise
    probe = simulate(scenario, gains=gains, duration=duration)
    st = probe.final_contact_state
    if not np.all(st.touching):
        raise ValueError("the foot is not flat on the surface at the operating point; push longer before linearizing")
    return OperatingPoint(scenario, gains, probe.q[-1].copy(), probe.z[-1].copy(), st.anchor.copy(), float(probe.t[-1]))


def _rotation_from_vector(v):
    """Quaternion (w, x, y, z) of the rotation vector v, as SX (first-order accurate is enough near 0)."""
    half = 0.5 * v
    w = ca.sqrt(1 - ca.sumsqr(half))
    return ca.vertcat(w, half)


def _quat_mul(a, b):
    aw, ax, ay, az = a[0], a[1], a[2], a[3]
    bw, bx, by, bz = b[0], b[1], b[2], b[3]
    return ca.vertcat(
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def linearize(op: OperatingPoint) -> dict[str, LinearLoop]:
    """The ``force`` and ``attitude`` plants at ``op``, in discrete time (see the module's docstring).

    Every law is a generated function: the contact (``contact_update``, the
    rim points stuck at their anchors of ``op``), the dynamics and the
    controller (``paper_control``, pushing, with one loop opened by its
    ``loop`` argument: the command injected, the law left out).  The physical
    plant is linearized in continuous time and held over each manipulator
    period (ZOH); every control law acts on the sampled state at that rate,
    and the attitude loop is then seen at the attitude rate (its torque held
    for a whole attitude period; roll and yaw PD at the manipulator rate
    inside the force loop).
    """
    period = 1.0 / op.scenario.rates.manipulator
    period_attitude = 1.0 / op.scenario.rates.attitude
    s = op.scenario
    robot = Robot(s.params)
    p, v = robot.p, robot.variant
    n_joints = v.joints.stop - v.joints.start

    def model(name: str) -> ca.Function:  # the variant's generated function (a gimbal's *_axes2)
        return casadi_function(v.function(name))

    x = ca.SX.sym("x", 6 + n_joints + v.nz)
    xi = ca.SX.sym("xi", 2)  # ∫ tangential force, ∫ normal force error
    w_in = ca.SX.sym("w_n")
    tau_in = ca.SX.sym("tau0_y")
    quat = _quat_mul(ca.DM(op.q[v.quaternion]), _rotation_from_vector(x[3:6]))
    q = ca.vertcat(x[0:3], quat, x[6 : 6 + n_joints])
    z = x[6 + n_joints :]

    # The simulation's contact law, every rim point stuck at its anchor of op.
    surf = s.surface
    fric = np.zeros(NFRIC)
    n_rim = len(op.anchors)
    fric[FRIC["anchor"] : FRIC["anchor"] + 2 * n_rim] = (
        op.anchors @ np.stack([surf.fall_line, surf.lateral]).T
    ).ravel()
    fric[FRIC["touching"] : FRIC["touching"] + n_rim] = 1.0
    _, wrench, reading, *_ = model("contact_update")(
        ca.vertcat(q, z, 0, 0, 0), fric, p, surface_vector(surf, s.params)
    )
    _, R3 = model("ee_pose")(q, p)
    fn_meas = ca.dot(wrench[:3], R3[:, 2])  # what the sensor reads along the sole's normal

    # The controller while pushing, its attitude law sampled at every call (the loop is lifted after).
    control = control_vector(replace(s, rates=replace(s.rates, attitude=s.rates.manipulator)), robot, op.gains)
    cstate = np.zeros(size(CSTATE_LAYOUT))
    cstate[CSTATE["phase"]] = 1  # pushing
    cstate[CSTATE["touchdown_time"]] = op.t - 1.0  # well inside the push (its length is push_duration)
    cstate[CSTATE["push_length"]] = s.push_duration
    cstate = ca.vertcat(cstate[: CSTATE["integral"]], xi, cstate[CSTATE["integral"] + 2 :])
    paper_control = model("paper_control")
    assert size(LOOP_LAYOUT) == 4  # inject (w_n, τ0_y), open (normal PI, pitch PD)

    def law(loop):
        cs_next, u = paper_control(cstate, op.t, q, z, reading, control, p, loop)
        return u, cs_next[CSTATE["integral"] : CSTATE["integral"] + 2]

    u_force, xi_next = law(ca.vertcat(w_in, 0, 1, 0))
    u_att, _ = law(ca.vertcat(0, tau_in, 0, 1))

    u = ca.SX.sym("u", 5)
    zdot = model("forward_dynamics")(q, z, u, wrench, p)
    qd = model("qdot")(q, z)
    # Rotation-vector kinematics, first order: δθ̇ = ω + ½ δθ × ω.
    w0, joints = v.base_rate, v.joints
    xdot = ca.vertcat(qd[0:3], z[w0] + 0.5 * ca.cross(x[3:6], z[w0]), qd[joints], zdot)
    x0 = np.concatenate([op.q[0:3], np.zeros(3), op.q[joints], op.z])
    u0 = np.asarray(ca.Function("u0", [x, xi, w_in, tau_in], [u_force])(x0, np.zeros(2), 0.0, 0.0)).ravel()

    def num(expr, wrt):
        f = ca.Function("j", [x, xi, w_in, tau_in, u], [ca.jacobian(expr, wrt)])
        return np.asarray(f(x0, np.zeros(2), 0.0, 0.0, u0))

    Ac, Bc = num(xdot, x), num(xdot, u)
    Ad, Bd = _zoh(Ac, Bc, period)
    Xi_x, Xi_xi = num(xi_next, x), num(xi_next, xi)
    C_fn = num(fn_meas, x)
    theta = casadi_function("attitude_error")(quat)
    C_att = num(ca.vertcat(theta[1], z[v.z_index("wy")]), x)
    loops = {}
    for name, law_u, w_sym, y_C in (("force", u_force, w_in, C_fn), ("attitude", u_att, tau_in, C_att)):
        Kx, Kxi, Kw = num(law_u, x), num(law_u, xi), num(law_u, w_sym)
        # x₊ = Ad x + Bd (Kx x + Kξ ξ + Kw w),  ξ₊ = ξ + T error(x): the laws act on the sampled state.
        A = np.block([[Ad + Bd @ Kx, Bd @ Kxi], [Xi_x, Xi_xi]])
        if name == "force":
            A[-1, :] = 0.0  # the normal integrator belongs to the open loop's controller, not the plant
            A[-1, -1] = 1.0
        B = np.vstack([Bd @ Kw, np.zeros((2, 1))])
        C = np.hstack([y_C, np.zeros((y_C.shape[0], 2))])
        D = np.zeros((y_C.shape[0], 1))
        if name == "attitude":
            A, B = _lift(A, B, round(period_attitude / period))
        loops[name] = LinearLoop(
            A,
            B,
            C,
            D,
            (str(w_sym.name()),),
            ("F_n",) if name == "force" else ("theta_y", "omega_y"),
            period if name == "force" else period_attitude,
            state_names(v),
        )
    return loops


def _zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization (matrix exponential of the augmented matrix)."""
    from scipy.linalg import expm

    n, m = B.shape
    E = expm(np.block([[A, B], [np.zeros((m, n + m))]]) * T)
    return E[:n, :n], E[:n, n:]


def _lift(A: np.ndarray, B: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The same discrete system seen every ``steps`` samples, its input held that long (multi-rate)."""
    Ak = np.eye(A.shape[0])
    Bk = np.zeros_like(B)
    for _ in range(steps):
        Bk = A @ Bk + B
        Ak = A @ Ak
    return Ak, Bk
