"""The run-time loading of generated/: back ends, batches, shapes, freshness."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from spacemanip import Robot
from tests.conftest import random_state

ROOT = Path(__file__).resolve().parent.parent

FUNCTIONS = [
    ("mass_matrix", ()),
    ("bias", ("z",)),
    ("generalized_momentum", ("z",)),
    ("forward_dynamics", ("z", "u")),
    ("constrained_dynamics", ("z", "u")),
    ("system_momentum", ("z",)),
    ("total_energy", ("z",)),
    ("ee_pose", ()),
    ("ee_jacobian", ()),
]


def _args(rng, extra):
    q, z = random_state(rng)
    values = {"z": z, "u": rng.normal(size=5)}
    return (q, *[values[k] for k in extra])


@pytest.mark.parametrize(("name", "extra"), FUNCTIONS)
def test_compiled_and_serialized_agree(robot, serialized_robot, name, extra):
    """Same formulas; the compiled build may contract multiply-adds, so they differ by round-off.

    Solves amplify round-off by the mass matrix's condition number (~1e5: a
    328 kg base beside a 0.5 kg end effector), hence 50 ε κ(M), at least 1e-12.
    """
    rng = np.random.default_rng(1)
    for _ in range(5):
        args = _args(rng, extra)
        tol = max(1e-12, 50 * np.finfo(float).eps * np.linalg.cond(robot.mass_matrix(args[0])))
        a = getattr(robot, name)(*args)
        b = getattr(serialized_robot, name)(*args)
        for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
            assert np.max(np.abs(x - y)) <= tol * max(np.max(np.abs(y)), 1.0)


@pytest.mark.parametrize("which", ["compiled", "serialized"])
def test_batch_equals_one_by_one(robot, serialized_robot, which):
    r = robot if which == "compiled" else serialized_robot
    rng = np.random.default_rng(2)
    states = [random_state(rng) for _ in range(7)]
    Q = np.array([s[0] for s in states])
    Z = np.array([s[1] for s in states])
    U = rng.normal(size=(7, 5))
    zd = r.forward_dynamics(Q, Z, U)
    M = r.mass_matrix(Q)
    J = r.ee_jacobian(Q)
    zc, lam = r.constrained_dynamics(Q, Z, U)
    for k in range(7):
        assert np.array_equal(zd[k], r.forward_dynamics(Q[k], Z[k], U[k]))
        assert np.array_equal(M[k], r.mass_matrix(Q[k]))
        assert np.array_equal(J[k], r.ee_jacobian(Q[k]))
        zk, lk = r.constrained_dynamics(Q[k], Z[k], U[k])
        assert np.array_equal(zc[k], zk) and np.array_equal(lam[k], lk)


def test_shapes_are_checked(robot):
    q = robot.rest_configuration
    with pytest.raises(ValueError, match=r"forward_dynamics: z must have shape \(9,\), got \(8,\)"):
        robot.forward_dynamics(q, np.zeros(8), np.zeros(5))
    with pytest.raises(ValueError, match=r"mass_matrix: q must have shape \(10,\) or \(n, 10\), got \(3, 9\)"):
        robot.mass_matrix(np.zeros((3, 9)))
    with pytest.raises(ValueError, match="different numbers of states"):
        robot.forward_dynamics(np.tile(q, (3, 1)), np.zeros((4, 9)), np.zeros(5))
    with pytest.raises(TypeError, match=r"takes 1 arguments, got 2"):
        robot.function("mass_matrix")(q, q)


def test_shared_inputs_broadcast_in_a_batch(robot):
    rng = np.random.default_rng(3)
    Q = np.array([random_state(rng)[0] for _ in range(4)])
    u = np.array([0.1, 0.0, 0.0, 0.2, 1.0])
    out = robot.forward_dynamics(Q, np.zeros((4, 9)), u)
    assert np.array_equal(out[2], robot.forward_dynamics(Q[2], np.zeros(9), u))


def test_generated_matches_derive_sources():
    """generated/ records the hash of derive/ it came from, and its files are unchanged since."""
    from derive.codegen import derive_sha256

    manifest = json.loads((ROOT / "generated" / "MANIFEST.json").read_text())
    assert manifest["derive_sha256"] == derive_sha256(), "generated/ is stale: run 'make derive'"
    for name, digest in manifest["files"].items():
        assert hashlib.sha256((ROOT / "generated" / name).read_bytes()).hexdigest() == digest, name
    from spacemanip.model.backend import parameter_layout

    assert [n for n, _ in parameter_layout()] == [e["name"] for e in manifest["parameters"]]
    assert set(manifest["functions"]) >= {"mass_matrix", "forward_dynamics", "constrained_dynamics"}


def test_parameters_are_inputs_not_constants(robot):
    """A new mass needs no re-derivation: the heavier base's mass matrix changes by exactly the mass change."""
    from spacemanip import load_params

    heavy = Robot(load_params(**{"main_body.mass": 428.0}))
    q = robot.rest_configuration
    dM = heavy.mass_matrix(q) - robot.mass_matrix(q)
    assert np.allclose(dM[0:3, 0:3], 100.0 * np.eye(3), atol=1e-12)
    assert np.allclose(np.delete(np.delete(dM, [0, 1, 2], 0), [0, 1, 2], 1), 0.0, atol=1e-12)
