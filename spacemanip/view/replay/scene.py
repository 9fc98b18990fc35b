"""What the replay draws, computed from a run: the bodies' shapes and their poses, the surface, the forces.

The shapes come from the parameters: each body is the uniform solid whose
principal inertias are Table 1's (the main body a box, the links and the end
effector cylinders), so a changed mass property changes the picture.  The
poses follow the chain of Section 2 (``A_{-1,0}`` from the base quaternion,
``A_{0,1}`` about the rotary joint's axis, link 2 sliding along its axis,
``A_{2,3}`` about the compliance hinge, then a gimbal's roll hinge about the foot's x), evaluated in numpy on the saved
coordinates ``q`` (tests/test_replay.py checks the contact point against the
generated ``ee_pose``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from spacemanip.config.scenario import describe_configuration
from spacemanip.model.contact import rim_offsets
from spacemanip.model.layout import variant
from spacemanip.outcome.metrics import metric_unit

__all__ = [
    "BODIES",
    "PANEL_METRICS",
    "body_poses",
    "body_shapes",
    "contact_force_on_robot",
    "scene_data",
    "solid_from_inertia",
]

BODIES = ("main_body", "link1", "link2", "end_effector")
FRAME_RATE = 30.0  # replay frames per simulated second at most: the eye sees no more, the file stays small
#: The metrics the page's side panel lists, each with its unit (:func:`spacemanip.outcome.metrics.metric_unit`).
PANEL_METRICS = (
    "peak_force", "overshoot", "settling_time", "steady_error", "max_attitude_error_deg", "base_drift",
    "base_velocity_change", "slip_distance", "linear_travel_left", "rotary_travel_left_deg", "hinge_travel_left_deg",
)


def solid_from_inertia(mass: float, inertia: tuple[float, float, float]) -> dict[str, Any]:
    """The uniform solid of ``mass`` (kg) with principal moments ``inertia`` (kg m², about x, y, z).

    Three different moments: a box with ``a² = 6 (I_y + I_z − I_x) / m`` (and
    its permutations), sides in m.  Two equal ones: a cylinder about the third
    axis, ``r² = 2 I_axis / m`` and ``h² = 12 I_transverse / m − 3 r²``.  A
    moment set that no such solid has (a negative square) gets a side of zero
    length, drawn as a thin plate.

    Parameters
    ----------
    mass
        The body's mass, kg.
    inertia
        Principal moments about the body's x, y, z axes, kg m².
    """
    moments = np.asarray(inertia, dtype=float)
    spread = np.abs(moments[:, None] - moments[None, :])
    pairs = [(i, j) for i in range(3) for j in range(i + 1, 3)]
    close = min(pairs, key=lambda ij: spread[ij])
    if spread[close] <= 0.02 * moments.max():  # two equal moments: a cylinder about the other axis
        axis = ({0, 1, 2} - set(close)).pop()
        transverse = moments[list(close)].mean()
        r2 = 2.0 * moments[axis] / mass
        h2 = 12.0 * transverse / mass - 3.0 * r2
        return {"kind": "cylinder", "axis": axis, "radius": math.sqrt(max(r2, 0.0)), "length": math.sqrt(max(h2, 0.0))}
    total = moments.sum()
    sides = [math.sqrt(max(6.0 * (total - 2.0 * moments[i]) / mass, 0.0)) for i in range(3)]
    return {"kind": "box", "size": sides}


def body_shapes(params: Any) -> dict[str, dict[str, Any]]:
    """Each body's solid (see :func:`solid_from_inertia`) and its centre in its own frame, m.

    Parameters
    ----------
    params
        The robot's parameters.
    """
    out = {}
    for name in BODIES:
        body = getattr(params, name)
        shape = solid_from_inertia(body.mass, tuple(body.inertia))
        shape["centre"] = [0.0, 0.0, 0.0] if name == "main_body" else [float(v) for v in body.com]
        out[name] = shape
    return out


def _rotation_of_quaternion(quat: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations of (n, 4) quaternions (w, x, y, z), normalized first."""
    w, x, y, z = (quat / np.linalg.norm(quat, axis=1, keepdims=True)).T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=1,
    )


def _axis_rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(n, 3, 3) Rodrigues rotations by ``angle`` (n,) about the unit ``axis``."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def body_poses(params: Any, q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Origin (n, 3) and rotation (n, 3, 3; body frame to inertial) of each body, and the joints and foot.

    Keys: the four :data:`BODIES`, ``"rotary_joint"``, ``"hinge"`` (the pitch hinge, turned by it alone: a
    gimbal's ring) and ``"foot"`` (the contact point, with the end effector's rotation).

    Parameters
    ----------
    params
        The robot's parameters.
    q
        Coordinates (n, nq): ``[r, base quaternion (w, x, y, z), θ1, d, φ]``, then a gimbal's roll ``ψ``.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    v = variant(params.compliance.axes, part="the 3D replay")
    R0 = _rotation_of_quaternion(q[:, v.quaternion])
    r0 = q[:, v.q_index("x") : v.q_index("x") + 3]
    joint = r0 + R0 @ np.asarray(params.main_body.joint_position)
    R1 = R0 @ _axis_rotation(np.asarray(params.link1.joint_axis, dtype=float), q[:, v.q_index("theta1")])
    link2 = joint + q[:, [v.q_index("d")]] * (R1 @ np.asarray(params.link2.joint_axis, dtype=float))
    hinge = link2 + R1 @ np.asarray(params.link2.hinge_position)
    ring = R1 @ _axis_rotation(np.asarray(params.compliance.axis, dtype=float), q[:, v.q_index("phi")])
    # A gimbal's roll hinge turns the foot about its own x after the pitch hinge; both axes meet at the hinge point.
    R3 = ring @ _axis_rotation(np.array([1.0, 0.0, 0.0]), q[:, v.q_index("psi")]) if v.axes == 2 else ring
    foot = hinge + R3 @ np.asarray(params.end_effector.contact_point)
    return {
        "main_body": (r0, R0),
        "link1": (joint, R1),
        "link2": (link2, R1),
        "end_effector": (hinge, R3),
        "rotary_joint": (joint, R1),
        "hinge": (hinge, ring),
        "foot": (foot, R3),
    }


def _quaternion_of_rotation(R: np.ndarray) -> np.ndarray:
    """(n, 4) quaternions (x, y, z, w: three.js's order) of (n, 3, 3) rotations (Shepperd's method)."""
    out = np.empty((len(R), 4))
    for k, m in enumerate(R):
        tr = np.trace(m)
        if tr > 0:
            s = 2.0 * math.sqrt(tr + 1.0)
            out[k] = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
        else:
            i = int(np.argmax(np.diag(m)))
            j, l = (i + 1) % 3, (i + 2) % 3
            s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[l, l])
            v = np.empty(4)
            v[i] = 0.25 * s
            v[j] = (m[j, i] + m[i, j]) / s
            v[l] = (m[l, i] + m[i, l]) / s
            v[3] = (m[l, j] - m[j, l]) / s
            out[k] = v
    return out


def contact_force_on_robot(result: Any) -> np.ndarray:
    """(n, 3) the surface's force on the foot, inertial, N, from the saved push (normal, along the fall line, lateral).

    Parameters
    ----------
    result
        A run.
    """
    s = result.scenario.surface
    normal, along, lateral = result.force[:, 0], result.force[:, 1], result.force_lateral
    # The push on the surface is the reaction's opposite along the slope and its equal along the normal.
    return normal[:, None] * s.normal - along[:, None] * s.fall_line - lateral[:, None] * s.lateral


def _frames(t: np.ndarray) -> np.ndarray:
    """Indices of the samples the replay keeps: at most FRAME_RATE per simulated second, the last one included."""
    if len(t) < 2:
        return np.arange(len(t))
    step = max(1, math.ceil((1.0 / FRAME_RATE) / max(float(np.median(np.diff(t))), 1e-12) - 1e-9))
    keep = np.arange(0, len(t), step)
    return keep if keep[-1] == len(t) - 1 else np.append(keep, len(t) - 1)


def _rounded(a: np.ndarray, digits: int = 6) -> list:
    return np.round(np.asarray(a, dtype=float), digits).tolist()


def scene_data(result: Any, title: str = "") -> dict[str, Any]:
    """Everything the page needs, as plain JSON-able data: shapes, per-frame poses and forces, events, verdict.

    Parameters
    ----------
    result
        A run (:class:`spacemanip.Result`).
    title
        Shown at the top of the page (default: the scenario in a line).
    """
    s = result.scenario
    p = s.params
    keep = _frames(result.t)
    poses = body_poses(p, result.q[keep])
    force = contact_force_on_robot(result)[keep]
    metrics = result.metrics or {}
    phases = sorted(set(map(str, result.phase)))
    slope = math.degrees(s.surface.inclination)
    title = title or (
        f"{describe_configuration(s)}: {slope:.0f}° slope, k = {s.surface.stiffness:.3g} N/m, "
        f"F_d = {s.desired_force:g} N"
    )
    frames: dict[str, Any] = {"t": _rounded(result.t[keep], 6)}
    for name in (*BODIES, "hinge", "foot"):
        origin, rotation = poses[name]
        frames[name] = {"p": _rounded(origin), "q": _rounded(_quaternion_of_rotation(rotation))}
    frames.update(
        force=_rounded(force, 4),
        normal=_rounded(result.force[keep, 0], 4),
        tangential=_rounded(np.hypot(result.force[keep, 1], result.force_lateral[keep]), 4),
        contacts=[int(c) for c in result.contacts[keep]],
        slipping=[bool(v) for v in result.slipping[keep]],
        phase=[phases.index(str(v)) for v in result.phase[keep]],
        saturated=[bool(v) for v in result.saturated[keep]],
    )
    numbers = {
        k: float(v)
        for k, v in metrics.items()
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))
    }
    return {
        "title": title,
        "duration": float(result.t[-1]),
        "shapes": body_shapes(p),
        "joint_axes": {
            "rotary": [float(v) for v in p.link1.joint_axis],
            "linear": [float(v) for v in p.link2.joint_axis],
            "hinge": [float(v) for v in p.compliance.axis],
            **({"roll": [1.0, 0.0, 0.0]} if p.compliance.axes == 2 else {}),  # about the foot's own x
        },
        "foot": {"radius": float(p.end_effector.foot_half_length), "rim": _rounded(rim_offsets(p))},
        "surface": {
            "normal": [float(v) for v in s.surface.normal],
            "fall_line": [float(v) for v in s.surface.fall_line],
            "point": [0.0, 0.0, float(s.surface.height)],
            "friction": float(s.surface.friction),
        },
        "desired_force": float(s.desired_force),
        "phases": phases,
        "frames": frames,
        "events": [{"t": float(e.t), "kind": e.kind, "detail": e.detail} for e in result.events],
        "verdict": {
            "passed": result.verdict.passed,
            "checks": result.verdict.as_dict(),
            "metrics": numbers,
        },
        # The side panel's rows: a name and a value with its unit, as printed (the page shows them as they are).
        "panel": [
            [k.removesuffix("_deg").replace("_", " "), f"{numbers[k]:.4g} {metric_unit(k)}".rstrip()]
            for k in PANEL_METRICS
            if k in numbers
        ],
    }
