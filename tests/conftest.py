"""Shared fixtures: robots on both back ends and random states."""

from __future__ import annotations

import numpy as np
import pytest

from spacemanip import Robot, load_params


@pytest.fixture(scope="session")
def robot() -> Robot:
    return Robot()


@pytest.fixture(scope="session")
def serialized_robot() -> Robot:
    return Robot(backend="serialized")


def random_state(rng: np.random.Generator, scale: float = 1.0, axes: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A random configuration (unit quaternion, joints within their travel) and velocity; ``axes`` hinges."""
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    q = np.concatenate(
        [rng.normal(size=3), quat, [rng.uniform(-0.7, 0.7), rng.uniform(0.0, 0.25), rng.uniform(-0.5, 0.5)]]
    )
    if axes == 2:  # ψ drawn after the one-axis state's numbers, which stay the same
        q = np.append(q, rng.uniform(-0.5, 0.5))
    z = scale * rng.normal(size=8 + axes)
    return q, z


def tilted_params(**overrides):
    """Parameters with every joint axis and offset off the default's symmetry planes."""
    return load_params(
        **overrides,
        **{
            "link1.joint_axis": list(np.array([0.2, 0.95, 0.1]) / np.linalg.norm([0.2, 0.95, 0.1])),
            "link2.joint_axis": list(np.array([0.1, -0.2, -0.97]) / np.linalg.norm([0.1, -0.2, -0.97])),
            "compliance.axis": list(np.array([0.3, 0.9, -0.2]) / np.linalg.norm([0.3, 0.9, -0.2])),
            "main_body.joint_position": [0.12, -0.05, -0.56],
            "link1.com": [0.01, 0.02, -0.01],
            "link2.com": [0.005, -0.003, -0.17],
            "end_effector.com": [0.01, 0.0, -0.04],
            "compliance.rest_angle_deg": 5.0,
        },
    )
