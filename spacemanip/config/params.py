"""Physical parameters: a frozen, validated tree read through the schema from ``data/paper.toml``.

The defaults are the paper's Table 1 plus every assumption it leaves out, each
with its reason; each key's unit, bound and check live in the schema
(:mod:`spacemanip.config.schema`).  Keys ending in ``_deg`` are degrees in the file and
radians in :class:`Params` (the suffix is dropped).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import spacemanip.config.schema as schema
from spacemanip.config.toml_reader import read_toml
from spacemanip.model.contact import hunt_crossley_lambda

__all__ = ["Params", "load_params", "params_from_dict"]

Vector = tuple[float, float, float]
Range = tuple[float, float]


@dataclass(frozen=True)
class MainBody:
    """Body 0: the spacecraft, free in space."""

    mass: float
    inertia: Vector
    size: Vector
    joint_position: Vector
    torque_limit: float


@dataclass(frozen=True)
class EndStops:
    """A joint's two end stops (``derive/end_stops.py``): Hunt–Crossley spring-dampers past its travel.

    Parameters
    ----------
    stop_stiffness
        N/m or N m/rad.
    stop_restitution
        Of an impact at ``stop_speed``.
    stop_speed
        m/s or rad/s.
    stop_give
        How far past its travel the joint may go before the verdict fails (m or rad).
    """

    stop_stiffness: float
    stop_restitution: float
    stop_speed: float
    stop_give: float

    @property
    def stop_damping(self) -> float:
        """Hunt–Crossley λ of the end stops, from their restitution at ``stop_speed``."""
        return hunt_crossley_lambda(self.stop_stiffness, self.stop_restitution, self.stop_speed)


@dataclass(frozen=True)
class Link1(EndStops):
    """Body 1: the upper link, on the rotary joint."""

    mass: float
    inertia: Vector
    com: Vector
    joint_axis: Vector
    angle_limits: Range
    torque_limit: float


@dataclass(frozen=True)
class Link2(EndStops):
    """Body 2: the lower link, on the linear joint."""

    mass: float
    inertia: Vector
    com: Vector
    joint_axis: Vector
    hinge_position: Vector
    stroke: Range
    force_limit: float


@dataclass(frozen=True)
class EndEffector:
    """Body 3: the end effector, on the passive compliance hinge.

    ``sole_compliance`` (m/N) is a pad under the sole, in series with the
    ground (0: the paper's rigid sole); ``sole_restitution`` is the pad's own.
    """

    mass: float
    inertia: Vector
    com: Vector
    contact_point: Vector
    foot_half_length: float
    sole_compliance: float
    sole_restitution: float


@dataclass(frozen=True)
class Compliance(EndStops):
    """The passive compliance mechanism: a torsional spring-damper hinge (the pitch hinge of a gimbal if ``axes`` = 2).

    ``axes``: 1 is the paper's one hinge about ``axis``; 2 adds the :class:`Roll` hinge after it, about the
    foot's own x axis (a gimbal that lays the sole flat on a slope in any direction).
    """

    axis: Vector
    stiffness: float
    damping: float
    rest_angle: float
    angle_limits: Range
    axes: int


@dataclass(frozen=True)
class Roll(EndStops):
    """The second hinge of a two-axis compliance (``compliance.axes`` = 2), about the foot's own x axis."""

    stiffness: float
    damping: float
    rest_angle: float
    angle_limits: Range


@dataclass(frozen=True)
class Params:
    """All physical parameters of the robot (SI units, radians).

    Parameters
    ----------
    main_body, link1, link2, end_effector, compliance, roll
        The sections of ``paper.toml`` (``roll`` acts only when ``compliance.axes`` = 2).
    """

    main_body: MainBody
    link1: Link1
    link2: Link2
    end_effector: EndEffector
    compliance: Compliance
    roll: Roll

    def get(self, dotted: str) -> Any:
        """The value of a field by its internal dotted name, e.g. ``"link2.mass"``."""
        section, name = dotted.split(".")
        return getattr(getattr(self, section), name)

    def vector(self, layout: list[tuple[str, int]]) -> np.ndarray:
        """The flat parameter vector in ``layout``'s order (from ``generated/MANIFEST.json``)."""
        out = [np.atleast_1d(np.asarray(self.get(name), dtype=float)) for name, _ in layout]
        vec = np.concatenate(out)
        if vec.size != sum(n for _, n in layout):
            raise ValueError("parameter layout does not match the parameters' sizes")
        return vec

    def to_toml_dict(self) -> dict[str, dict[str, Any]]:
        """The parameters in the file's units and keys (degrees for ``_deg`` keys)."""
        values = {s.key: getattr(getattr(self, s.section), s.field) for s in schema.settings("paper")}
        return schema.write("paper", values)


#: Each section of ``paper.toml`` and the dataclass that holds it.
SECTIONS = {
    "main_body": MainBody,
    "link1": Link1,
    "link2": Link2,
    "end_effector": EndEffector,
    "compliance": Compliance,
    "roll": Roll,
}


def _params(values: Mapping[str, Any]) -> Params:
    fields: dict[str, dict[str, Any]] = {section: {} for section in SECTIONS}
    for s in schema.settings("paper"):
        fields[s.section][s.field] = values[s.key]
    return Params(**{section: cls(**fields[section]) for section, cls in SECTIONS.items()})


def params_from_dict(raw: Mapping[str, Any]) -> Params:
    """Validate a complete parameter table (TOML keys and units) into :class:`Params`.

    Parameters
    ----------
    raw
        Every section and key of ``paper.toml``, in its units.
    """
    params = _params(schema.read("paper", schema.dotted(raw, ["paper"]), complete=True))
    _check_gimbal(params.compliance)
    return params


def _check_gimbal(compliance: Compliance) -> None:
    """A gimbal rolls about the foot's x axis: its pitch axis must stand apart from x (a rule of the model's
    geometry, which the schema's per-key data cannot say)."""
    if compliance.axes == 2 and abs(compliance.axis[0]) > math.cos(math.radians(30.0)):
        raise ValueError(
            f"compliance.axis: a two-axis compliance rolls about the foot's x axis, so its pitch axis must be at least "
            f"30° from x, got {list(compliance.axis)}"
        )


def load_params(path: str | Path | None = None, **overrides: Any) -> Params:
    """Load and validate the robot's parameters.

    Parameters
    ----------
    path
        A TOML file with some or all of the default file's keys; what it omits
        keeps the default (paper Table 1 and the documented assumptions).
    **overrides
        Dotted TOML keys, e.g. ``load_params(**{"main_body.mass": 300.0})``, or a section as a table.

    Raises
    ------
    ValueError
        Naming the field and the bound, before anything is computed.

    Examples
    --------
    >>> from spacemanip import load_params
    >>> load_params(**{"main_body.mass": 300.0}).main_body.mass
    300.0
    >>> load_params(**{"main_body.mass": -1.0})
    Traceback (most recent call last):
    ...
    ValueError: main_body.mass: must be > 0, got -1.0
    """
    updates = schema.dotted(read_toml(path), ["paper"]) if path is not None else {}
    updates.update(schema.dotted(overrides, ["paper"]))
    return _params(schema.read("paper", updates))
