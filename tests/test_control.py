"""The designed default gains: stable over the surface's unknown stiffness, and validated; the attitude error."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spacemanip import load_params
from spacemanip.model.backend import load_function
from spacemanip.run.control import load_gains


def test_default_force_loop_is_stable_from_1e2_to_1e6():
    """Routh–Hurwitz of m s³ + b s² + k(1+Kp) s + Ki k (surface damping left out: the worst case)."""
    g = load_gains()
    p = load_params()
    m = p.link2.mass + p.end_effector.mass
    for kp, ki, b in (
        (g.normal_kp, g.normal_ki, g.normal_damping),
        (g.tangential_kp, g.tangential_ki, g.tangential_damping),
    ):
        for k in np.logspace(2, 6, 41):
            poles = np.roots([m, b, k * (1 + kp), ki * k])
            assert poles.real.max() < 0, (k, poles)
        assert ki < b * (1 + kp) / m


def test_default_attitude_loop_is_stable_and_slower_than_the_force_loop():
    g = load_gains()
    p = load_params()
    for inertia in p.main_body.inertia:
        poles = np.roots([inertia, g.attitude_kd, g.attitude_kp])
        assert poles.real.max() < 0
        assert np.sqrt(g.attitude_kp / inertia) < g.normal_ki / (1 + g.normal_kp)  # the hierarchy of Section 3


def test_gain_refusals(tmp_path):
    with pytest.raises(ValueError, match=r"force\.normal_kp: must be >= 0"):
        load_gains(**{"force.normal_kp": -1.0})
    with pytest.raises(ValueError, match=r"force\.gain: unknown key"):
        load_gains(**{"force.gain": 1.0})
    with pytest.raises(ValueError, match=r"attitude\.push_feedforward: expected true or false"):
        load_gains(**{"attitude.push_feedforward": 1})
    f = tmp_path / "g.toml"
    f.write_text("[force]\nnormal_ki = 4.0\n")
    assert load_gains(f).normal_ki == 4.0


def test_attitude_error_is_the_rotation_vector():
    """The generated attitude error (Eq. 12's θ) is the rotation vector, by scipy's independent formula."""
    attitude_error = load_function("attitude_error")
    rng = np.random.default_rng(5)
    for rotvec in [np.array([0.0, 0.3, 0.0]), *rng.uniform(-1.5, 1.5, (20, 3))]:
        x, y, z, w = Rotation.from_rotvec(rotvec).as_quat()
        quat = np.array([w, x, y, z])
        assert np.allclose(attitude_error(quat)[0], rotvec, atol=1e-12)
        assert np.allclose(attitude_error(-quat)[0], rotvec, atol=1e-12)  # q and −q are the same attitude
