"""``make bench``'s MuJoCo row: the paper's robot in MuJoCo, stepped with RK4 at 1 ms through ``mujoco.rollout``.

The same bodies (Table 1's masses and inertias, the parameter file's centres of mass and joint places), the same
joints (the base free, the rotary joint θ1, the linear joint d, the compliance hinge φ with its spring and
damper, each with its travel), and one contact: the foot's sole, a disc of ``foot_half_length``, on the inclined
plane, with the surface's stiffness and friction (MuJoCo's soft constraint given as a stiffness and damping,
``solref`` negative).  No gravity (a free-flying base).  The commands are the compiled run's own, applied open
loop (``mujoco.rollout`` has no controller in its loop), so that MuJoCo's foot does the paper's approach and
push; its trajectory is MuJoCo's, not checked against ours: the row measures the cost of stepping the same
mechanism, not its agreement.  Needs the ``[bench]`` extra (``pip install -e '.[bench]'``).
"""

from __future__ import annotations

import math

import numpy as np

from spacemanip.run.case import Case

__all__ = ["contact_share", "mujoco_model", "mujoco_rollout", "mujoco_xml"]


def _vec(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in v)


def mujoco_xml(case: Case) -> str:
    """The MJCF of ``case``'s robot and surface (see the module's docstring)."""
    p, s = case.scenario.params, case.scenario.surface
    main, l1, l2, ee, hinge = p.main_body, p.link1, p.link2, p.end_effector, p.compliance
    # The surface's contact as a spring-damper (MuJoCo's solref = -stiffness -damping), the damping that gives the
    # restitution on the foot's mass: ζ from e, c = 2 ζ √(k m).
    foot_mass = l2.mass + ee.mass
    ln_e = math.log(s.restitution)
    zeta = -ln_e / math.sqrt(math.pi**2 + ln_e**2)
    damping = 2 * zeta * math.sqrt(s.stiffness * foot_mass)
    sole = np.asarray(ee.contact_point) - np.array([0.0, 0.0, 0.005])  # a 1 cm thick disc, its face at the sole
    return f"""
<mujoco model="spacemanip paper case">
  <option timestep="{case.h_s:.17g}" integrator="RK4" gravity="0 0 0"/>
  <compiler angle="radian"/>
  <worldbody>
    <geom name="surface" type="plane" size="5 5 0.1" pos="{_vec(s.origin)}" zaxis="{_vec(s.normal)}"
          friction="{s.friction} 0.005 0.0001" solref="{-s.stiffness:.17g} {-damping:.17g}"/>
    <body name="main_body">
      <freejoint name="base"/>
      <inertial pos="0 0 0" mass="{main.mass}" diaginertia="{_vec(main.inertia)}"/>
      <body name="link1" pos="{_vec(main.joint_position)}">
        <joint name="theta1" type="hinge" axis="{_vec(l1.joint_axis)}" limited="true"
               range="{_vec(l1.angle_limits)}"/>
        <inertial pos="{_vec(l1.com)}" mass="{l1.mass}" diaginertia="{_vec(l1.inertia)}"/>
        <body name="link2">
          <joint name="d" type="slide" axis="{_vec(l2.joint_axis)}" limited="true" range="{_vec(l2.stroke)}"/>
          <inertial pos="{_vec(l2.com)}" mass="{l2.mass}" diaginertia="{_vec(l2.inertia)}"/>
          <body name="end_effector" pos="{_vec(l2.hinge_position)}">
            <joint name="phi" type="hinge" axis="{_vec(hinge.axis)}" stiffness="{hinge.stiffness}"
                   springref="{hinge.rest_angle}" damping="{hinge.damping}" limited="true"
                   range="{_vec(hinge.angle_limits)}"/>
            <inertial pos="{_vec(ee.com)}" mass="{ee.mass}" diaginertia="{_vec(ee.inertia)}"/>
            <geom name="sole" type="cylinder" size="{ee.foot_half_length} 0.005" pos="{_vec(sole)}"
                  mass="0" contype="1" conaffinity="1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact><exclude body1="main_body" body2="end_effector"/></contact>
  <actuator>
    <motor name="tau0_x" joint="base" gear="0 0 0 1 0 0"/>
    <motor name="tau0_y" joint="base" gear="0 0 0 0 1 0"/>
    <motor name="tau0_z" joint="base" gear="0 0 0 0 0 1"/>
    <motor name="tau1" joint="theta1"/>
    <motor name="f2" joint="d"/>
  </actuator>
</mujoco>
"""


def mujoco_model(case: Case):
    """``case``'s robot as an ``mujoco.MjModel``, its data, and the initial state (MuJoCo's full physics state)."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(mujoco_xml(case))
    data = mujoco.MjData(model)
    v = case.robot.variant
    q, z = np.asarray(case.q0, dtype=float), np.asarray(case.z0, dtype=float)
    # ours: q = [r, quaternion (w, x, y, z), θ1, d, φ], z = [ṙ, ḋ, ω0 (base frame), θ̇1, φ̇]; MuJoCo's free joint takes
    # [position, quaternion] and [linear velocity (world), angular velocity (body frame)], then the joints in order.
    data.qpos[:] = np.concatenate([q[0:7], q[[v.q_index("theta1"), v.q_index("d"), v.q_index("phi")]]])
    z_of = v.z_index
    angular = z[[z_of("wx"), z_of("wy"), z_of("wz")]]
    data.qvel[:] = np.concatenate(
        [z[[z_of("vx"), z_of("vy"), z_of("vz")]], angular, z[[z_of("theta1_dot"), z_of("d_dot"), z_of("phi_dot")]]]
    )
    mujoco.mj_forward(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    return model, data, state


def mujoco_rollout(model, data, state: np.ndarray, commands: np.ndarray) -> np.ndarray:
    """Step ``model`` from ``state`` under ``commands`` (one row a step: τ0 (3), τ1, f2) in MuJoCo's own C loop;
    its states, one row a step."""
    from mujoco import rollout

    states, _ = rollout.rollout(model, data, state[None, :], commands[None, :, :])
    return states[0]


def contact_share(model, states: np.ndarray, every: int = 50) -> float:
    """The share of ``states`` (every ``every``-th) in which MuJoCo finds the sole on the surface."""
    import mujoco

    data = mujoco.MjData(model)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    touching = []
    for row in states[::every]:
        mujoco.mj_setState(model, data, row, spec)
        mujoco.mj_forward(model, data)
        touching.append(data.ncon > 0)
    return float(np.mean(touching))
