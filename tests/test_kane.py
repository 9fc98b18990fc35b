"""The generated model against an independent Kane's-method model (sympy.physics.mechanics).

Both are exact formulas in double precision; 1e-10 relative leaves four
orders of magnitude for the different operation orders (measured: a few
1e-15).  The two-axis gimbal (``compliance.axes`` = 2) is held to 1e-12.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spacemanip import Robot, load_params
from tests.conftest import tilted_params
from tests.kane_reference import build_kane_model

GIMBAL = {"compliance.axes": 2, "roll.rest_angle_deg": -4.0, "roll.stiffness": 0.7, "roll.damping": 0.3}
CASES = {
    "default": lambda: load_params(),
    "tilted": lambda: tilted_params(),
    "gimbal tilted": lambda: tilted_params(**GIMBAL),
}
TOLERANCE = {1: 1e-10, 2: 1e-12}


@pytest.fixture(scope="module", params=list(CASES))
def pair(request):
    params = CASES[request.param]()
    return Robot(params), build_kane_model(params)


def _random_state(rng: np.random.Generator, kane, robot) -> tuple[np.ndarray, np.ndarray]:
    """A state away from the Euler angles' singularity: q (with a quaternion) and z."""
    x, y, z, w = Rotation.from_matrix(kane.dcm(rng.uniform(-1.2, 1.2, 3))).as_quat()
    joints = [rng.uniform(-0.7, 0.7), rng.uniform(0, 0.25)] + [rng.uniform(-0.5, 0.5) for _ in range(robot.nq - 9)]
    return np.concatenate([rng.normal(size=3), [w, x, y, z], joints]), rng.normal(size=robot.nz)


def test_mass_matrix_and_forward_dynamics_agree(pair):
    robot, kane = pair
    tol = TOLERANCE[robot.variant.axes]
    rng = np.random.default_rng(7)
    for _ in range(20):
        q, zz = _random_state(rng, kane, robot)
        qk = kane.state_from_quaternion_model(q)
        u = rng.normal(size=5)
        f = rng.normal(size=6)
        Mk = kane.mass(qk, zz)
        M = robot.mass_matrix(q)
        assert np.max(np.abs(M - Mk)) <= tol * np.max(np.abs(Mk))
        zdot_k = np.linalg.solve(Mk, kane.forcing(qk, zz, u, f))
        zdot = robot.forward_dynamics(q, zz, u, f)
        assert np.max(np.abs(zdot - zdot_k)) <= tol * np.max(np.abs(zdot_k))


def test_end_effector_kinematics_agree(pair):
    """Contact point, foot rotation and twist (what the contact laws see) against Kane's frames and points."""
    robot, kane = pair
    rng = np.random.default_rng(11)
    for _ in range(10):
        q, zz = _random_state(rng, kane, robot)
        pos_k, R_k, v_k, w_k = kane.end_effector(kane.state_from_quaternion_model(q), zz)
        pos, R3 = robot.ee_pose(q)
        twist = robot.ee_jacobian(q) @ zz
        assert np.allclose(pos, pos_k, rtol=0, atol=1e-12) and np.allclose(R3, R_k, rtol=0, atol=1e-12)
        assert np.allclose(twist, np.concatenate([v_k, w_k]), rtol=0, atol=1e-11 * np.abs(zz).max())
