"""Physical parameters: a frozen, validated tree loaded from TOML.

The defaults, ``spacemanip/data/paper.toml``, are the paper's Table 1 plus every
assumption it leaves out, each with its reason.  Keys ending in ``_deg`` are
degrees in the file and radians in :class:`Params` (the suffix is dropped).

Longer than most modules because it is the schema: one dataclass and one
list of checks per section of the file, each check naming its bound.
"""

from __future__ import annotations

import copy
import functools
import math
import numbers
import os
import stat
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from spacemanip.contact import hunt_crossley_lambda

__all__ = ["Params", "bound_of", "check_bound", "field_names", "load_params", "params_from_dict", "read_toml"]

Vector = tuple[float, float, float]
Range = tuple[float, float]

DEFAULT_PARAMS = "paper.toml"


def finite_number(name: str, value: Any) -> float:
    """A finite real number (not a bool, not a string), as a float; ``name`` is what the refusal names."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name}: expected a number, got {type(value).__name__} {value!r}")
    try:
        x = float(value)
    except OverflowError:  # a whole number of hundreds of digits: no float holds it
        raise ValueError(f"{name}: must be finite, got a whole number of {len(str(value))} digits") from None
    if not math.isfinite(x):
        raise ValueError(f"{name}: must be finite, got {x}")
    return x


def _numbers(name: str, value: Any, size: int) -> tuple[float, ...]:
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != size:
        raise ValueError(f"{name}: expected a list of {size} numbers, got {value!r}")
    return tuple(finite_number(f"{name}[{i}]", v) for i, v in enumerate(value))


def positive(name: str, value: Any) -> float:
    """A finite number > 0."""
    x = finite_number(name, value)
    if x <= 0.0:
        raise ValueError(f"{name}: must be > 0, got {x}")
    return x


def nonnegative(name: str, value: Any) -> float:
    """A finite number ≥ 0."""
    x = finite_number(name, value)
    if x < 0.0:
        raise ValueError(f"{name}: must be >= 0, got {x}")
    return x


def vector(name: str, value: Any) -> Vector:
    """Three finite numbers."""
    return _numbers(name, value, 3)  # type: ignore[return-value]


def positive_vector(name: str, value: Any) -> Vector:
    """Three finite numbers > 0."""
    v = vector(name, value)
    for i, x in enumerate(v):
        if x <= 0.0:
            raise ValueError(f"{name}[{i}]: must be > 0, got {x}")
    return v


def unit_vector(name: str, value: Any) -> Vector:
    """Three finite numbers of norm 1 (to 1e-6)."""
    v = vector(name, value)
    n = math.sqrt(sum(x * x for x in v))
    if abs(n - 1.0) > 1e-6:
        raise ValueError(f"{name}: must be a unit vector, got norm {n:.6g}")
    return tuple(x / n for x in v)  # type: ignore[return-value]


def principal_inertia(name: str, value: Any) -> Vector:
    """Principal moments of a rigid body: positive, each ≤ the sum of the other two."""
    v = positive_vector(name, value)
    for i in range(3):
        others = v[(i + 1) % 3] + v[(i + 2) % 3]
        if v[i] > others * (1.0 + 1e-12):
            raise ValueError(
                f"{name}: moment [{i}] = {v[i]} exceeds the sum of the other two ({others}); "
                "no rigid body has these principal moments (triangle inequality)"
            )
    return v


def interval(name: str, value: Any) -> Range:
    """Two finite numbers, lower < upper."""
    lo, hi = _numbers(name, value, 2)
    if not lo < hi:
        raise ValueError(f"{name}: lower bound {lo} must be < upper bound {hi}")
    return (lo, hi)


def angle_deg(name: str, value: Any) -> float:
    """An angle given in degrees, returned in radians."""
    return math.radians(finite_number(name, value))


def interval_deg(name: str, value: Any) -> Range:
    """An interval of angles given in degrees, returned in radians."""
    lo, hi = interval(name, value)
    return (math.radians(lo), math.radians(hi))


Check = Callable[[str, Any], Any]

BOUNDS = "bounds.toml"


@functools.cache
def _bounds() -> dict[str, dict[str, Any]]:
    """``data/bounds.toml`` flat: ``"paper:main_body.mass"`` → its ``min``, ``max``, ``unit`` and ``why``."""
    out: dict[str, dict[str, Any]] = {}
    for file, tables in _read_default_once(BOUNDS).items():
        for key, entry in tables.items():
            if "why" in entry:  # a bound of a key at the file's top level
                out[f"{file}:{key}"] = entry
            else:
                out.update({f"{file}:{key}.{k}": b for k, b in entry.items()})
    return out


def bound_of(file: str, name: str) -> dict[str, Any] | None:
    """The physical bound of ``name`` (a dotted key of ``file``: "paper", "scenario" or "gains"), or None.

    Parameters
    ----------
    file, name
        Which data file and which of its keys, e.g. ``("scenario", "surface.height")``.
    """
    return _bounds().get(f"{file}:{name}")


def check_bound(file: str, name: str, value: Any) -> None:
    """Refuse ``value`` (a number, or each number of a vector, in the file's units) outside its key's bound.

    The bounds and their reasons live in ``data/bounds.toml``; this runs after the key's own structural
    check, so the value is known to be a finite number or a list of them.

    Parameters
    ----------
    file, name
        Which data file and which of its keys.
    value
        The value as the file gives it.
    """
    bound = bound_of(file, name)
    if bound is None:
        return
    lo, hi = bound["min"], bound["max"]
    items = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value]
    for i, x in enumerate(items):
        if isinstance(x, (bool, np.bool_)) or not isinstance(x, numbers.Real):
            continue  # a type error is its own check's to name
        if not lo <= x <= hi:
            where = f"{name}[{i}]" if len(items) > 1 or isinstance(value, (list, tuple, np.ndarray)) else name
            unit = f" {bound['unit']}" if bound["unit"] else ""
            raise ValueError(f"{where}: must be within [{lo:g}, {hi:g}]{unit} ({bound['why']}), got {x:g}")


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


def compliance_axes(name: str, value: Any) -> int:
    """The number of the compliance's hinges: 1 (the paper's) or 2 (a gimbal)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or int(value) not in (1, 2):
        raise ValueError(f"{name}: must be 1 (the paper's hinge) or 2 (a gimbal: pitch, then roll), got {value}")
    return int(value)


def restitution(name: str, value: Any) -> float:
    """A coefficient of restitution in (0, 1]."""
    x = finite_number(name, value)
    if not 0.0 < x <= 1.0:
        raise ValueError(f"{name}: must be in (0, 1], got {x}")
    return x


def positive_deg(name: str, value: Any) -> float:
    """An angle (or angular rate) > 0 given in degrees, returned in radians."""
    return math.radians(positive(name, value))


# The end stops of a joint: a stiff Hunt–Crossley spring-damper past each end of its travel.
_STOP_CHECKS: dict[str, Check] = {
    "stop_stiffness": positive,
    "stop_restitution": restitution,
    "stop_speed": positive,
    "stop_give": positive,
}
_STOP_CHECKS_DEG: dict[str, Check] = {
    "stop_stiffness": positive,
    "stop_restitution": restitution,
    "stop_speed_deg": positive_deg,
    "stop_give_deg": positive_deg,
}

#: TOML key → check, per section.  The check's return value is stored.
SCHEMA: dict[str, tuple[type, dict[str, Check]]] = {
    "main_body": (
        MainBody,
        {
            "mass": positive,
            "inertia": principal_inertia,
            "size": positive_vector,
            "joint_position": vector,
            "torque_limit": positive,
        },
    ),
    "link1": (
        Link1,
        {
            "mass": positive,
            "inertia": principal_inertia,
            "com": vector,
            "joint_axis": unit_vector,
            "angle_limits_deg": interval_deg,
            "torque_limit": positive,
            **_STOP_CHECKS_DEG,
        },
    ),
    "link2": (
        Link2,
        {
            "mass": positive,
            "inertia": principal_inertia,
            "com": vector,
            "joint_axis": unit_vector,
            "hinge_position": vector,
            "stroke": interval,
            "force_limit": positive,
            **_STOP_CHECKS,
        },
    ),
    "end_effector": (
        EndEffector,
        {
            "mass": positive,
            "inertia": principal_inertia,
            "com": vector,
            "contact_point": vector,
            "foot_half_length": positive,
            "sole_compliance": nonnegative,
            "sole_restitution": restitution,
        },
    ),
    "compliance": (
        Compliance,
        {
            "axis": unit_vector,
            "stiffness": nonnegative,
            "damping": nonnegative,
            "rest_angle_deg": angle_deg,
            "angle_limits_deg": interval_deg,
            "axes": compliance_axes,
            **_STOP_CHECKS_DEG,
        },
    ),
    "roll": (
        Roll,
        {
            "stiffness": nonnegative,
            "damping": nonnegative,
            "rest_angle_deg": angle_deg,
            "angle_limits_deg": interval_deg,
            **_STOP_CHECKS_DEG,
        },
    ),
}


def _field_name(key: str) -> str:
    return key[: -len("_deg")] if key.endswith("_deg") else key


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
        out: dict[str, dict[str, Any]] = {}
        for section, (_, checks) in SCHEMA.items():
            values = {}
            for key in checks:
                v = getattr(getattr(self, section), _field_name(key))
                if key.endswith("_deg"):
                    v = [math.degrees(x) for x in v] if isinstance(v, tuple) else math.degrees(v)
                values[key] = list(v) if isinstance(v, tuple) else v
            out[section] = values
        return out


MAX_TOML_BYTES = 1 << 20  # a parameter, gains or campaign file is a few kB; a MiB is far past any real one


def read_toml(path: str | Path) -> dict[str, Any]:
    """A user's TOML file, or a ``ValueError`` naming the file and what is wrong with it.

    The one reader of every user file (parameters, scenarios, gains, campaigns): it refuses what is not a
    regular file (a folder, a FIFO that would block, a device such as ``/dev/zero`` that never ends) and a
    file larger than ``MAX_TOML_BYTES``, before reading it; a syntax error names the line.

    Parameters
    ----------
    path
        The file.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path: expected a file name, got {type(path).__name__} {path!r}")
    path = Path(path)
    try:
        # O_NONBLOCK: opening a FIFO does not wait for a writer; fstat of what was opened, not of the name,
        # so nothing can be swapped in between the check and the read.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except OSError as exc:
        raise ValueError(f"{path}: cannot be read ({exc.strerror})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise ValueError(f"{path}: is a folder, not a TOML file")
        if not stat.S_ISREG(info.st_mode):
            raise ValueError(f"{path}: not a regular file (a FIFO, a device or a socket), not a TOML file")
        if info.st_size > MAX_TOML_BYTES:
            raise ValueError(
                f"{path}: {info.st_size} bytes, larger than a TOML file of settings can be ({MAX_TOML_BYTES} bytes)"
            )
        with os.fdopen(os.dup(fd), "rb") as f:
            data = f.read(MAX_TOML_BYTES + 1)
    except OSError as exc:
        raise ValueError(f"{path}: cannot be read ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(data) > MAX_TOML_BYTES:  # it grew after the check
        raise ValueError(f"{path}: larger than a TOML file of settings can be ({MAX_TOML_BYTES} bytes)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ValueError(f"{path}: not valid TOML (nested too deeply)") from None


def read_default(name: str) -> dict[str, Any]:
    """One of the TOML files shipped in ``spacemanip/data`` (a fresh copy: the caller may change it)."""
    return copy.deepcopy(_read_default_once(name))


@functools.cache
def _read_default_once(name: str) -> dict[str, Any]:
    return tomllib.loads(resources.files("spacemanip.data").joinpath(name).read_text(encoding="utf-8"))


def _read_default() -> dict[str, Any]:
    return read_default(DEFAULT_PARAMS)


def _merge(base: dict[str, Any], update: Mapping[str, Any], where: str) -> None:
    for key, value in update.items():
        if key not in base:
            raise ValueError(f"{where}{key}: unknown key (known: {', '.join(sorted(base))})")
        if isinstance(base[key], dict):
            if not isinstance(value, Mapping):
                raise ValueError(f"{where}{key}: expected a table of values, got {value!r}")
            _merge(base[key], value, f"{where}{key}.")
        else:
            base[key] = value


def params_from_dict(raw: Mapping[str, Any]) -> Params:
    """Validate a complete parameter table (TOML keys and units) into :class:`Params`.

    Parameters
    ----------
    raw
        Every section and key of ``paper.toml``, in its units.
    """
    sections = {}
    for section, (cls, checks) in SCHEMA.items():
        table = raw.get(section)
        if not isinstance(table, Mapping):
            raise ValueError(f"{section}: missing section")
        unknown = set(table) - set(checks)
        if unknown:
            raise ValueError(f"{section}.{sorted(unknown)[0]}: unknown key (known: {', '.join(checks)})")
        values = {}
        for key, check in checks.items():
            if key not in table:
                raise ValueError(f"{section}.{key}: missing")
            values[_field_name(key)] = check(f"{section}.{key}", table[key])
            check_bound("paper", f"{section}.{key}", table[key])
        sections[section] = cls(**values)
    unknown = set(raw) - set(SCHEMA)
    if unknown:
        raise ValueError(f"{sorted(unknown)[0]}: unknown section (known: {', '.join(SCHEMA)})")
    _check_start_inside_travel(sections["link1"], sections["compliance"])
    _check_gimbal(sections["compliance"], sections["roll"])
    return Params(**sections)


def _check_gimbal(compliance: Compliance, roll: Roll) -> None:
    """A gimbal rolls about the foot's x axis: its pitch axis stands apart from x, its roll starts inside its travel."""
    if compliance.axes != 2:
        return
    if abs(compliance.axis[0]) > math.cos(math.radians(30.0)):
        raise ValueError(
            f"compliance.axis: a two-axis compliance rolls about the foot's x axis, so its pitch axis must be at least "
            f"30° from x, got {list(compliance.axis)}"
        )
    lo, hi = roll.angle_limits
    if not lo <= roll.rest_angle <= hi:
        raise ValueError(
            f"roll.rest_angle_deg: must lie within roll.angle_limits_deg "
            f"[{math.degrees(lo):g}, {math.degrees(hi):g}], got {math.degrees(roll.rest_angle):g}"
        )


def _check_start_inside_travel(link1: Link1, compliance: Compliance) -> None:
    """A run starts at θ1 = 0 and φ at its rest angle: both must lie inside their travel."""
    lo, hi = link1.angle_limits
    if not lo <= 0.0 <= hi:
        raise ValueError(
            f"link1.angle_limits_deg: must contain 0 (the rotary joint's rest position, where a run starts), "
            f"got [{math.degrees(lo):g}, {math.degrees(hi):g}]"
        )
    lo, hi = compliance.angle_limits
    if not lo <= compliance.rest_angle <= hi:
        raise ValueError(
            f"compliance.rest_angle_deg: must lie within compliance.angle_limits_deg "
            f"[{math.degrees(lo):g}, {math.degrees(hi):g}], got {math.degrees(compliance.rest_angle):g}"
        )


def load_params(path: str | Path | None = None, **overrides: Any) -> Params:
    """Load and validate the robot's parameters.

    Parameters
    ----------
    path
        A TOML file with some or all of the default file's keys; what it omits
        keeps the default (paper Table 1 and the documented assumptions).
    **overrides
        Dotted TOML keys, e.g. ``load_params(**{"main_body.mass": 300.0})``.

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
    raw = _read_default()
    if path is not None:
        _merge(raw, read_toml(path), "")
    for dotted, value in overrides.items():
        *parents, leaf = dotted.split(".")
        _merge(raw, _nest(parents, leaf, value), "")
    return params_from_dict(raw)


def _nest(parents: list[str], leaf: str, value: Any) -> dict[str, Any]:
    out: dict[str, Any] = {leaf: value}
    for p in reversed(parents):
        out = {p: out}
    return out


def field_names() -> list[str]:
    """Every dotted TOML key that :func:`load_params` accepts."""
    return [f"{s}.{k}" for s, (_, checks) in SCHEMA.items() for k in checks]
