"""The symbols of the model: coordinates, velocities, inputs and parameters.

The order of every vector is defined here once; ``derive.codegen`` writes it to
``generated/MANIFEST.json`` and the run-time package reads it from there.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

#: Physical parameters, in the order of the parameter vector ``p`` of every
#: generated function: (dotted name, number of entries).  Inertias are principal
#: moments about the centre of mass in the body frame; vectors are expressed in
#: the frame of the body that carries them.
PARAMETER_LAYOUT: tuple[tuple[str, int], ...] = (
    ("main_body.mass", 1),
    ("main_body.inertia", 3),
    ("main_body.joint_position", 3),
    ("link1.mass", 1),
    ("link1.inertia", 3),
    ("link1.com", 3),
    ("link1.joint_axis", 3),
    ("link2.mass", 1),
    ("link2.inertia", 3),
    ("link2.com", 3),
    ("link2.joint_axis", 3),
    ("link2.hinge_position", 3),
    ("end_effector.mass", 1),
    ("end_effector.inertia", 3),
    ("end_effector.com", 3),
    ("end_effector.contact_point", 3),
    ("compliance.axis", 3),
    ("compliance.stiffness", 1),
    ("compliance.damping", 1),
    ("compliance.rest_angle", 1),
    # The end stops (derive.end_stops): each joint's travel, stiffness and Hunt–Crossley damping.
    ("link1.angle_limits", 2),
    ("link1.stop_stiffness", 1),
    ("link1.stop_damping", 1),
    ("link2.stroke", 2),
    ("link2.stop_stiffness", 1),
    ("link2.stop_damping", 1),
    ("compliance.angle_limits", 2),
    ("compliance.stop_stiffness", 1),
    ("compliance.stop_damping", 1),
)

#: The roll hinge of a two-axis compliance (``compliance.axes`` = 2), appended to the layout above so that the
#: paper's one-axis vector keeps its order and its bytes.
ROLL_PARAMETER_LAYOUT: tuple[tuple[str, int], ...] = (
    ("roll.stiffness", 1),
    ("roll.damping", 1),
    ("roll.rest_angle", 1),
    ("roll.angle_limits", 2),
    ("roll.stop_stiffness", 1),
    ("roll.stop_damping", 1),
)

COORDINATES = ("x", "y", "z", "qw", "qx", "qy", "qz", "theta1", "d", "phi")
VELOCITIES = ("vx", "vy", "vz", "d_dot", "wx", "wy", "wz", "theta1_dot", "phi_dot")
INPUTS = ("tau0_x", "tau0_y", "tau0_z", "tau1", "f2")
AXES = (1, 2)  # the compliance's variants: the paper's hinge, and a gimbal (pitch, then roll ψ about the foot's x)


def variant_layouts(axes: int) -> tuple[tuple[str, ...], tuple[str, ...], tuple[tuple[str, int], ...]]:
    """Coordinates, velocities and parameter layout of the model with ``axes`` compliance hinges."""
    if axes == 1:
        return COORDINATES, VELOCITIES, PARAMETER_LAYOUT
    if axes == 2:
        return (*COORDINATES, "psi"), (*VELOCITIES, "psi_dot"), (*PARAMETER_LAYOUT, *ROLL_PARAMETER_LAYOUT)
    raise ValueError(f"axes: 1 or 2, got {axes!r}")


@dataclass(frozen=True)
class Symbols:
    """Symbolic vectors of the model (sympy column matrices).

    ``q`` = [r (3), base quaternion (w, x, y, z), θ1, d, φ (, ψ)] and
    ``z`` = [ṙ (3, inertial), ḋ, ω0 (3, base frame), θ̇1, φ̇ (, ψ̇)], Eq. (1); ``axes`` compliance hinges.
    """

    q: sp.Matrix
    z: sp.Matrix
    u: sp.Matrix
    p: sp.Matrix
    params: dict[str, sp.Matrix]
    axes: int = 1


def make_symbols(axes: int = 1) -> Symbols:
    """Create the model's symbols with the layouts defined in this module, for ``axes`` compliance hinges."""
    coordinates, velocities, layout = variant_layouts(axes)
    q = sp.Matrix(sp.symbols(coordinates, real=True))
    z = sp.Matrix(sp.symbols(velocities, real=True))
    u = sp.Matrix(sp.symbols(INPUTS, real=True))
    params: dict[str, sp.Matrix] = {}
    flat: list[sp.Symbol] = []
    for name, size in layout:
        stem = name.replace(".", "_")
        entries = [sp.Symbol(f"{stem}_{i}" if size > 1 else stem, real=True) for i in range(size)]
        params[name] = sp.Matrix(entries)
        flat.extend(entries)
    return Symbols(q=q, z=z, u=u, p=sp.Matrix(flat), params=params, axes=axes)
