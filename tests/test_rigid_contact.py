"""The rigid contact model: the paper's constraint multipliers, impacts, and the verdict it can reach."""

from __future__ import annotations

import numpy as np
import pytest

from spacemanip import Robot
from spacemanip.contact import rim_offsets
from spacemanip.rigid_contact import RigidPlant, RigidState
from spacemanip.scenario import Scenario
from spacemanip.simulation import simulate


@pytest.fixture(scope="module")
def rigid_run():
    return simulate(Scenario.paper(contact_model="rigid"))


def test_rigid_case_settles_without_slip_and_holds_attitude(rigid_run):
    m = rigid_run.metrics
    v = m["verdict"]
    assert v["push_completed"] and v["settles_within_2s"] and v["no_slip"] and v["attitude_within_0.5deg"], m
    assert m["steady_error"] < 0.01
    assert m["flat_time"] is not None and abs(m["ee_tilt_final_deg"]) < 1e-6  # held flat by λθ


def test_rigid_touchdown_is_an_impulse_so_no_shock_is_out_of_reach(rigid_run):
    """At 1 cm/s a rigid surface stops the foot in an instant: the impulse, not a force, is the shock.

    Its mean over one 1 ms sensor sample is ~10 F_d; no gain can change it
    because it happens before the first sample that sees the contact.
    """
    m = rigid_run.metrics
    assert not m["verdict"]["no_shock"]
    touch = next(e for e in rigid_run.events if e.kind == "touchdown")
    impulse = float(touch.detail.split("impulse ")[1].split(" ")[0])
    assert 0.01 < impulse < 0.1  # N s: (1 + e) m_eff v with m_eff of a few kg at 1 cm/s
    assert m["peak_force"] == pytest.approx(impulse * 1000.0, rel=0.05)


def test_rigid_impulses_are_the_change_of_momentum(rigid_run):
    """Impacts included: P(t) − P(0) = the surface's impulse."""
    robot = Robot(rigid_run.scenario.params)
    P0, _ = robot.system_momentum(rigid_run.q[0], rigid_run.z[0])
    for i in range(0, len(rigid_run.t), 400):
        P, _ = robot.system_momentum(rigid_run.q[i], rigid_run.z[i])
        assert np.linalg.norm(P - P0 - rigid_run.contact_impulse[i]) < 1e-6 * np.linalg.norm(
            rigid_run.contact_impulse[-1]
        )


def test_flat_contact_uses_the_generated_constrained_dynamics():
    """The paper's 6-row constraint solved by the generated function equals the general KKT solve."""
    s = Scenario.paper(contact_model="rigid")
    robot = Robot(s.params)
    plant = RigidPlant(robot, s.surface, rim_offsets(s.params), s.surface.restitution)
    q, z = s.initial_state(robot)
    rng = np.random.default_rng(3)
    z = z + 0.01 * rng.normal(size=9)
    x = np.concatenate([q, z, np.zeros(3)])
    u = np.array([0.1, -0.2, 0.05, 0.3, 2.0])
    st = RigidState(len(plant.rim), mode="flat")
    pos, _ = robot.ee_pose(q)
    st.anchor = pos
    zdot, wrench = plant.solve(x, u, st)
    J = robot.ee_jacobian(q)
    twist = J @ z
    _, _, _, err = plant._rows(st, *robot.ee_pose(q), twist)
    a = -2 * 50.0 * twist - 50.0**2 * err
    zdot2, wrench2 = plant.kkt(q, z, u, J, J, a - robot.ee_bias_acceleration(q, z))
    assert np.allclose(zdot, zdot2, rtol=1e-8, atol=1e-10)
    assert np.allclose(wrench, wrench2, rtol=1e-8, atol=1e-10)
