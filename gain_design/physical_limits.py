"""What no gains can change: the physical bounds a requirement meets before any controller acts.

Three of them decide whether a verdict entry can hold at all:

- **the touchdown impact** (``no_shock``): the first contact lasts about
  ``π √(m / k)`` (the contact's half period, ``m`` the robot's inertia at the
  touching rim point along the approach, every joint free: no actuator acts
  within a millisecond), and its elastic peak is ``v √(k m)`` for an approach
  at ``v`` on ground of stiffness ``k`` in series with the sole's pad.  When
  that half period is shorter than a few control periods the force loop never
  sees the impact: only the pad, the hinge and the approach speed change the
  peak (the paper: "the passive compliance mechanism can absorb an impulsive
  force").  Hunt–Crossley's damping changes the peak by a share of the
  restitution's loss, so the elastic peak is an estimate, given beside the
  measured peaks;
- **friction across the arm's plane** (``no_slip``): with the attitude held the
  ground must give ``N tan β`` along itself (β the slope across the arm's
  plane): a draw with ``μ < tan β`` slides whatever the law;
- **the stroke against the recoil** (``push_completed``): the push drives the
  base back at ``F_d / m_b``; the linear joint must follow it for the whole
  push and release (:attr:`spacemanip.Scenario.longest_push`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from spacemanip.config.robot import Robot
from spacemanip.config.scenario import Scenario
from spacemanip.outcome.verdict import SHOCK_LIMIT

__all__ = ["impact", "impact_stiffness_limit", "nonlinear_reasons", "stroke", "touchdown_mass"]

#: Control periods the force loop needs to act on a force it measures (its sample, its command, the drive's
#: response over the next): an impact shorter than this is over before the loop can change it.
LOOP_PERIODS = 3


def touchdown_mass(scenario: Scenario) -> float:
    """The robot's inertia at the sole's first touching point along the approach, every joint free, kg.

    The smallest over the sole's centre and four rim points (a foot that lands on its rim turns about the
    hinge, so less of the robot takes the impact): ``1 / (n J M⁻¹ Jᵀ n)`` with ``J`` the point's velocity
    Jacobian and ``n`` the linear joint's axis, at the rest configuration.

    Parameters
    ----------
    scenario
        The case (its robot).
    """
    robot = Robot(scenario.params)
    q = robot.rest_configuration
    M = robot.mass_matrix(q)
    J = robot.ee_jacobian(q)
    _, rotation = robot.ee_pose(q)
    Jv, Jw = J[:3], J[3:]
    axis = Jv[:, robot.variant.z_index("d_dot")]
    n = axis / np.linalg.norm(axis)
    r = scenario.params.end_effector.foot_half_length
    masses = []
    for offset in ((0, 0, 0), (r, 0, 0), (-r, 0, 0), (0, r, 0), (0, -r, 0)):
        rim = np.asarray(rotation) @ np.asarray(offset, float)
        skew = np.array([[0, -rim[2], rim[1]], [rim[2], 0, -rim[0]], [-rim[1], rim[0], 0]])
        Jp = Jv - skew @ Jw
        masses.append(1.0 / float(n @ Jp @ np.linalg.solve(M, Jp.T @ n)))
    return min(masses)


def _series(k: float, sole_compliance: float) -> float:
    return 1.0 / (1.0 / k + sole_compliance)


def impact(scenario: Scenario, stiffness: float, speed: float | None = None) -> dict[str, Any]:
    """The touchdown impact's estimate on ground of ``stiffness``: its elastic peak, half period and whether the
    force loop can act within it.

    Parameters
    ----------
    scenario
        The case (robot, sole pad, push, rates).
    stiffness
        The ground's stiffness, N/m.
    speed
        The approach speed, m/s (the scenario's when None).
    """
    v = scenario.approach_speed if speed is None else speed
    m = touchdown_mass(scenario)
    k = _series(stiffness, scenario.params.end_effector.sole_compliance)
    half_period = math.pi * math.sqrt(m / k)
    loop = LOOP_PERIODS / scenario.rates.manipulator
    return {
        "stiffness": stiffness,
        "speed": v,
        "mass": m,
        "contact_stiffness": k,
        "peak": v * math.sqrt(k * m),
        "limit": SHOCK_LIMIT * scenario.desired_force,
        "half_period": half_period,
        "loop_time": loop,
        "faster_than_loop": half_period < loop,
    }


def impact_stiffness_limit(scenario: Scenario, speed: float | None = None) -> float:
    """The ground stiffness above which the impact's elastic peak passes ``no_shock``'s limit (inf: none), N/m.

    ``v √(k_c m) = 1.3 F_d`` with ``k_c`` the ground in series with the pad: ``k_c = (1.3 F_d / v)² / m``.

    Parameters
    ----------
    scenario
        The case.
    speed
        The approach speed (the scenario's when None).
    """
    v = scenario.approach_speed if speed is None else speed
    m = touchdown_mass(scenario)
    kc = (SHOCK_LIMIT * scenario.desired_force / v) ** 2 / m
    c = scenario.params.end_effector.sole_compliance
    if c > 0 and kc >= 1.0 / c:
        return math.inf  # the pad alone keeps the contact softer than that
    return 1.0 / (1.0 / kc - c)


def stroke(scenario: Scenario) -> dict[str, Any]:
    """The push's length against the longest the linear joint's stroke allows under the base's recoil.

    Parameters
    ----------
    scenario
        The case.
    """
    longest = scenario.longest_push
    return {
        "push_duration": scenario.push_duration,
        "longest_push": longest,
        "possible": scenario.push_duration <= longest,
    }


def nonlinear_reasons(scenario: Scenario, points: list[Any]) -> list[str]:
    """For each grid surface whose nonlinear verdict fails: whether a physical bound says no gains can pass it.

    ``no_shock`` where the touchdown impact's elastic peak (:func:`impact`) passes the limit: no gains can, the
    pad, the hinge or a slower approach can.  ``push_completed`` where the push outlasts the stroke
    (:func:`stroke`).  Any other failure is not bounded by physics: the gains and the mechanism may win it
    (``spacemanip design`` searches both with the nonlinear loop).

    Parameters
    ----------
    scenario
        The case tune checked.
    points
        Its grid points (:class:`spacemanip.gain_design.synthesis.GridPoint`), each with its ``nonlinear`` check.
    """
    lines = []
    for p in points:
        check = p.nonlinear
        if check is None or check["passed"]:
            continue
        where = f"k = {p.stiffness:.3g} N/m, e = {p.restitution:g}"
        for entry in check["failed"]:
            if entry == "no_shock":
                im = impact(scenario, p.stiffness)
                periods = im["half_period"] * scenario.rates.manipulator
                if im["peak"] > im["limit"]:
                    lines.append(
                        f"{where}: no_shock: no gains can meet it: the touchdown at {100 * im['speed']:.2g} cm/s "
                        f"peaks near v√(k m) = {im['peak']:.3g} N (m = {im['mass']:.3g} kg at the rim) against "
                        f"{im['limit']:.3g} N within π√(m/k) = {1e3 * im['half_period']:.3g} ms ({periods:.1f} "
                        "control periods): the sole's pad, the hinge or a slower approach can (spacemanip design)"
                    )
                    continue
            if entry == "push_completed" and not stroke(scenario)["possible"]:
                s = stroke(scenario)
                lines.append(
                    f"{where}: push_completed: no gains can meet it: the stroke allows {s['longest_push']:.3g} s "
                    f"under the base's recoil, the push lasts {s['push_duration']:g} s"
                )
                continue
            lines.append(
                f"{where}: {entry}: no physical bound rules it out; the gains and the passive mechanism may "
                "(spacemanip design searches both with the nonlinear loop)"
            )
    return lines
