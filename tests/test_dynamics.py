"""Physics of the generated model (issue: foundation, item 6).

Tolerances: the generated functions are exact formulas evaluated in double
precision, so identities hold to ~1e-13 relative; integrated invariants are
limited by DOP853 at rtol = atol = 1e-12 over 20 s, a few 1e-11.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from spacemanip import Robot, load_params
from spacemanip.model.backend import load_function
from tests.conftest import random_state, tilted_params

RNG_SEED = 20261213


def rel(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-300)


@pytest.fixture(scope="module")
def tilted() -> Robot:
    return Robot(tilted_params())


@pytest.mark.parametrize("which", ["default", "tilted"])
def test_mass_matrix_is_spd(robot, tilted, which):
    r = robot if which == "default" else tilted
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(50):
        q, _ = random_state(rng)
        M = r.mass_matrix(q)
        assert np.allclose(M, M.T, rtol=0, atol=1e-14 * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0


def test_momentum_is_gradient_of_kinetic_energy(robot):
    """L = ∂T/∂z, Eq. (2).  T is quadratic in z, so central differences are exact but for round-off."""
    rng = np.random.default_rng(RNG_SEED + 1)
    for _ in range(10):
        q, z = random_state(rng)
        L = robot.generalized_momentum(q, z)
        h = 1e-3
        grad = np.array(
            [(robot.kinetic_energy(q, z + h * e) - robot.kinetic_energy(q, z - h * e)) / (2 * h) for e in np.eye(9)]
        )
        assert rel(grad, L) < 1e-9
        assert robot.kinetic_energy(q, z) == pytest.approx(0.5 * z @ robot.mass_matrix(q) @ z, rel=1e-12)


def test_linear_momentum_is_the_base_block_of_L(robot):
    """Eq. (3): the momentum conjugate to the inertial base velocity is the system's linear momentum."""
    rng = np.random.default_rng(RNG_SEED + 2)
    q, z = random_state(rng)
    P, _ = robot.system_momentum(q, z)
    assert rel(robot.generalized_momentum(q, z)[0:3], P) < 1e-12


def test_literal_equation_2_product_matches(robot):
    """Sᵀ H {(𝓛r + 𝓛R) M (𝓛r + 𝓛R)ᵀ + J} Hᵀ S, block by block as printed, equals the generated M."""
    import sympy as sp

    from derive import model as dm
    from derive.symbols import make_symbols
    from spacemanip.model.backend import parameter_layout

    s = make_symbols()
    A = dm.chain_frames(s)
    g = dm.chain_geometry(s)
    blocks = [dm.calL_r(A, g), dm.calL_R(A, g), dm.calH(A), dm.calJ(A, s), dm.calM(s), dm.joint_selection(s)]
    fns = [sp.lambdify([list(s.q), list(s.p)], b) for b in blocks]
    p = robot.params.vector(parameter_layout())
    rng = np.random.default_rng(RNG_SEED + 3)
    for _ in range(5):
        q, _ = random_state(rng)
        Lr, LR, H, J, Mb, S = (np.asarray(f(q, p), dtype=float) for f in fns)
        L = Lr + LR
        M = S.T @ H @ (L @ Mb @ L.T + J) @ H.T @ S
        assert rel(M, robot.mass_matrix(q)) < 1e-13


def _integrate(robot: Robot, q0, z0, inputs, f_ee=None, t_end=20.0):
    """DOP853 at 1e-12; also integrates the external impulse and angular impulse about the origin."""

    nq, nz = robot.nq, robot.nz

    def rhs(t, x):
        q, z = x[:nq], x[nq : nq + nz]
        u = inputs(t)
        w = np.zeros(6) if f_ee is None else f_ee
        zdot = robot.forward_dynamics(q, z, u, w)
        pos, _ = robot.ee_pose(q)
        C0 = _base_rotation(q)
        torque = C0 @ u[0:3] + np.cross(pos, w[0:3]) + w[3:6]
        return np.concatenate([robot.qdot(q, z), zdot, w[0:3], torque])

    x0 = np.concatenate([q0, z0, np.zeros(6)])
    sol = solve_ivp(rhs, (0.0, t_end), x0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=False)
    assert sol.success, sol.message
    return sol


def _base_rotation(q):
    """Base-to-inertial rotation of the quaternion (w, x, y, z), by scipy (independent of the model's formula)."""
    w, x, y, z = q[3:7]
    return Rotation.from_quat([x, y, z, w]).as_matrix()


#: A two-axis compliance (a gimbal: pitch, then roll about the foot's x) whose roll spring differs from the pitch's.
GIMBAL = {"compliance.axes": 2, "roll.stiffness": 0.7, "roll.damping": 0.3, "roll.rest_angle_deg": -4.0}


@pytest.mark.parametrize("axes", [1, 2])
def test_free_flight_conserves_momentum_with_joint_inputs(robot, axes):
    """No external force or base torque: P and H stay constant whatever τ1 and f2 do (20 s), with either compliance."""
    robot = robot if axes == 1 else Robot(load_params(**GIMBAL))
    rng = np.random.default_rng(RNG_SEED + 4)
    q0, z0 = random_state(rng, scale=0.2, axes=axes)

    def inputs(t):
        return np.array([0.0, 0.0, 0.0, 0.05 * np.sin(1.3 * t), 2.0 * np.cos(0.7 * t + 0.4)])

    sol = _integrate(robot, q0, z0, inputs)
    P0, H0 = robot.system_momentum(q0, z0)
    scale_P = np.linalg.norm(P0)
    scale_H = np.linalg.norm(H0)
    nq, nz = robot.nq, robot.nz
    for x in sol.y.T[:: max(1, sol.y.shape[1] // 50)]:
        P, H = robot.system_momentum(x[:nq], x[nq : nq + nz])
        assert np.linalg.norm(P - P0) / scale_P < 1e-9
        assert np.linalg.norm(H - H0) / scale_H < 1e-9


def test_external_wrench_changes_momentum_by_its_impulse(robot):
    """With base torque and an end-effector wrench, ΔP = ∫F dt and ΔH = ∫(τ + x × F) dt (Eqs. 3–4)."""
    rng = np.random.default_rng(RNG_SEED + 5)
    q0, z0 = random_state(rng, scale=0.1)
    wrench = np.array([0.5, -0.3, 1.0, 0.02, 0.01, -0.03])

    def inputs(t):
        return np.array([0.1, -0.05, 0.2 * np.sin(t), 0.05 * np.sin(1.3 * t), 1.0])

    sol = _integrate(robot, q0, z0, inputs, f_ee=wrench, t_end=5.0)
    P0, H0 = robot.system_momentum(q0, z0)
    x = sol.y[:, -1]
    P, H = robot.system_momentum(x[:10], x[10:19])
    assert rel(P - P0, x[19:22]) < 1e-9
    assert rel(H - H0, x[22:25]) < 1e-9


ELASTIC_STOPS = {f"{joint}.stop_restitution": 1.0 for joint in ("link1", "link2", "compliance")}


@pytest.mark.parametrize("axes", [1, 2])
def test_energy_is_conserved_without_inputs_or_damping(axes):
    """The joints hit their stops on the way; elastic stops (restitution 1, λ = 0) store and return the energy.

    The gimbal's roll hinge has its own spring (0.7 N m/rad) and elastic stops; its draw (ψ ∈ ±0.5 rad against a
    ±30° travel, 0.3 rad/s per velocity) runs it into them.
    """
    two = {**GIMBAL, "roll.damping": 0.0, "roll.stop_restitution": 1.0} if axes == 2 else {}
    r = Robot(load_params(**{"compliance.damping": 0.0, "compliance.stiffness": 2.0, **ELASTIC_STOPS, **two}))
    rng = np.random.default_rng(RNG_SEED + 6)
    q0, z0 = random_state(rng, scale=0.3, axes=axes)
    sol = _integrate(r, q0, z0, lambda t: np.zeros(5))
    E0 = r.total_energy(q0, z0)
    states = sol.y.T[:: max(1, sol.y.shape[1] // 50)]
    E = [r.total_energy(x[: r.nq], x[r.nq : r.nq + r.nz]) for x in states]
    assert np.max(np.abs(np.array(E) - E0)) / E0 < 1e-8
    if axes == 2:  # the roll hinge hit its stops on the way
        depths = np.array([r.end_stops(x[: r.nq], x[r.nq : r.nq + r.nz])[3] for x in sol.y.T])
        assert np.any(depths[:, -1] != 0.0)  # the roll hinge's stops


def test_planar_motion_stays_planar(robot):
    """With the default axes all along y, motion in the x–z plane never leaves it."""
    q0 = robot.rest_configuration.copy()
    q0[7], q0[9] = 0.2, -0.1
    z0 = np.zeros(9)
    z0[[0, 2, 3, 5, 7, 8]] = [0.01, -0.02, 0.005, 0.003, 0.02, -0.05]

    def inputs(t):
        return np.array([0.0, 0.3 * np.sin(t), 0.0, 0.05 * np.sin(2 * t), np.cos(t)])

    sol = _integrate(robot, q0, z0, inputs, t_end=10.0)
    out_of_plane = sol.y[[1, 4, 6, 11, 14, 16], :]  # y, quaternion x and z, vy, ωx, ωz
    assert np.max(np.abs(out_of_plane)) < 1e-12


def test_constrained_dynamics_meets_its_constraint_and_its_multipliers_are_the_force(robot):
    """Jee ż + J̇ee z = a_ref, and the multipliers applied as a wrench give the same ż."""
    rng = np.random.default_rng(RNG_SEED + 7)
    for _ in range(5):
        q, z = random_state(rng, scale=0.2)
        u = rng.normal(size=5)
        a_ref = 0.1 * rng.normal(size=6)
        zdot, lam = robot.constrained_dynamics(q, z, u, a_ref)
        J = robot.ee_jacobian(q)
        assert rel(J @ zdot + robot.ee_bias_acceleration(q, z), a_ref) < 1e-9
        _, R3 = robot.ee_pose(q)
        wrench = np.concatenate([R3 @ lam[:3], R3 @ lam[3:]])
        assert rel(robot.forward_dynamics(q, z, u, wrench), zdot) < 1e-9


def test_ee_jacobian_is_the_derivative_of_the_pose(robot):
    rng = np.random.default_rng(RNG_SEED + 8)
    q, z = random_state(rng)
    h = 1e-6
    qd = robot.qdot(q, z)
    pos_p, _ = robot.ee_pose(q + h * qd)
    pos_m, _ = robot.ee_pose(q - h * qd)
    assert rel((pos_p - pos_m) / (2 * h), robot.ee_jacobian(q)[:3] @ z) < 1e-7


def test_reductions_of_equations_10_and_13(robot):
    """With a pure force F on the end effector (so ṗ0 = F, Eq. 3), the rotary joint's row is
    K44 θ̈1 + h1 = τ1 + Jᵀ F (Eq. 10) and the base's rotational rows K33 ω̇0 + h2 = τ0 + push_map F (Eq. 13)."""
    rng = np.random.default_rng(RNG_SEED + 9)
    for _ in range(5):
        q, z = random_state(rng, scale=0.3)
        u = rng.normal(size=5)
        F = rng.normal(size=3)
        zdot = robot.forward_dynamics(q, z, u, F)
        K44, h1, J = robot.force_loop_reduction(q, z, zdot)
        assert K44 * zdot[7] + h1 == pytest.approx(u[3] + J @ F, rel=1e-10, abs=1e-12)
        assert K44 == pytest.approx(robot.mass_matrix(q)[7, 7], rel=1e-14)
        K33, h2, push_map = robot.attitude_loop_reduction(q, z, zdot)
        assert np.allclose(K33 @ zdot[4:7] + h2, u[0:3] + push_map @ F, rtol=1e-10, atol=1e-12)
        pos, _ = robot.ee_pose(q)
        C0 = _base_rotation(q)
        assert np.allclose(push_map @ F, C0.T @ np.cross(pos - q[0:3], F), rtol=1e-10, atol=1e-12)


def test_a_quaternion_off_the_unit_sphere_is_the_rotation_of_its_direction(robot, tilted):
    """RK4's stages leave the unit sphere; the generated model reads ``c q`` as ``q``, so M (with its base block
    m I), h, T and the momenta stay one consistent rigid motion there.  Identities: ~1e-13 relative.

    The generated functions are called directly: :class:`Robot` refuses a quaternion that is not unit.
    """
    rng = np.random.default_rng(RNG_SEED + 7)
    for r in (robot, tilted):
        fn = {n: load_function(n, pinned={"p": r.p}) for n in ("mass_matrix", "bias", "kinetic_energy")}
        fn["momentum"] = load_function("system_momentum", pinned={"p": r.p})
        total = sum(getattr(r.params, b).mass for b in ("main_body", "link1", "link2", "end_effector"))
        for scale in (0.97, 1.0 + 1e-6, 1.05):
            q, z = random_state(rng)
            off = q.copy()
            off[3:7] *= scale
            M = fn["mass_matrix"](off)[0]
            assert rel(M, fn["mass_matrix"](q)[0]) < 1e-13
            assert rel(fn["bias"](off, z)[0], fn["bias"](q, z)[0]) < 1e-12
            assert rel(fn["momentum"](off, z)[1], fn["momentum"](q, z)[1]) < 1e-12
            assert fn["kinetic_energy"](off, z)[0].item() == pytest.approx(0.5 * z @ M @ z, rel=1e-12)
            assert np.allclose(M[0:3, 0:3], total * np.eye(3), rtol=1e-14, atol=0)
