"""The closed loop's layouts, as ``make derive`` wrote them to ``generated/MANIFEST.json``.

One author (``derive/layouts.py``), read here: the order of every vector the
generated functions and the C drivers exchange, the phase names, the event and
status codes.  Nothing here is typed by hand.  The drivers' own struct and
records are the run time's (:mod:`spacemanip.run.native`), not the derivation's.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from functools import cache
from pathlib import Path

__all__ = [
    "BOUNCED",
    "CONTROL_LAYOUT",
    "CSTATE",
    "CSTATE_LAYOUT",
    "DIVERGED_SPEED",
    "EVENT_KINDS",
    "EXHAUSTED",
    "FAILURES",
    "FRIC",
    "FRIC_LAYOUT",
    "GENERATED",
    "IMPULSE_BLOCK",
    "JOINT_STOPS",
    "LOOP_LAYOUT",
    "LOOP_VARIANT",
    "NFRIC",
    "NX",
    "N_RIM",
    "PHASES",
    "Q_BLOCK",
    "RETRACT_STROKE",
    "RIGID",
    "RIGID_LAYOUT",
    "RIGID_MODES",
    "RIGID_MODE_LAYOUT",
    "RIGID_THRESHOLDS",
    "RIM_ANGLES",
    "STATE_LAYOUT",
    "STATUS",
    "SURFACE_LAYOUT",
    "TOO_DEEP",
    "VARIANTS",
    "Z_BLOCK",
    "Variant",
    "block",
    "manifest",
    "offsets",
    "size",
    "stop_detail",
    "variant",
]


def _generated_dir() -> Path:
    """``generated/``: ``$SPACEMANIP_GENERATED``, the package's copy (an installed wheel), or the checkout's."""
    if os.environ.get("SPACEMANIP_GENERATED"):
        return Path(os.environ["SPACEMANIP_GENERATED"])
    package = Path(__file__).resolve().parent.parent
    installed, checkout = package / "generated", package.parent / "generated"
    return installed if (installed / "MANIFEST.json").exists() else checkout


GENERATED = _generated_dir()


@cache
def manifest() -> dict:
    """``generated/MANIFEST.json``: parameter order and function signatures."""
    path = GENERATED / "MANIFEST.json"
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: run 'make derive'")
    return json.loads(path.read_text(encoding="utf-8"))


_L = manifest()["closed_loop"]


def _pairs(name: str) -> tuple[tuple[str, int], ...]:
    return tuple((n, int(k)) for n, k in _L[name])


def offsets(layout: tuple[tuple[str, int], ...]) -> dict[str, int]:
    """Where each named block of ``layout`` starts."""
    out, i = {}, 0
    for name, n in layout:
        out[name] = i
        i += n
    return out


def size(layout: tuple[tuple[str, int], ...]) -> int:
    """The length of a vector laid out by ``layout``."""
    return sum(n for _, n in layout)


def block(layout: tuple[tuple[str, int], ...], name: str) -> slice:
    """Where block ``name`` of a vector laid out by ``layout`` lies."""
    start = offsets(layout)[name]
    return slice(start, start + dict(layout)[name])


N_RIM: int = _L["n_rim"]
RIM_ANGLES: tuple[tuple[float, float], ...] = tuple((c, s) for c, s in _L["rim_angles"])
STATE_LAYOUT = _pairs("state")
FRIC_LAYOUT = _pairs("fric")
SURFACE_LAYOUT = _pairs("surface")
CONTROL_LAYOUT = _pairs("control")
CSTATE_LAYOUT = _pairs("cstate")
LOOP_LAYOUT = _pairs("loop")
NX, NFRIC = size(STATE_LAYOUT), size(FRIC_LAYOUT)
FRIC = offsets(FRIC_LAYOUT)
CSTATE = offsets(CSTATE_LAYOUT)
PHASES: tuple[str, ...] = tuple(_L["phases"])
EXHAUSTED: tuple[str, ...] = tuple(_L["exhausted"])
#: (name, parameter section, its travel's key, index of the coordinate in q, of its rate in z), per joint.
JOINT_STOPS: tuple[tuple[str, str, str, int, int], ...] = tuple(tuple(j) for j in _L["joint_stops"])
EVENT_KINDS: tuple[str, ...] = tuple(_L["event_kinds"])
STATUS: dict[str, int] = {name: code for name, code, _ in _L["status"]}
FAILURES: dict[int, str] = {code: message for _, code, message in _L["status"] if code < 0}
DIVERGED_SPEED: float = _L["limits"]["diverged_speed"]
TOO_DEEP: float = _L["limits"]["too_deep"]
RETRACT_STROKE: float = _L["retract_stroke"]  # m the linear joint pulls back after a release
RIGID_MODE_LAYOUT = _pairs("rigid_mode")  # the constraint rows a rigid contact mode holds (derive/rigid.py)
RIGID_LAYOUT = _pairs("rigid")  # the rigid driver's constants (rim points, restitutions, travel)
RIGID = offsets(RIGID_LAYOUT)
RIGID_MODES: tuple[str, ...] = tuple(_L["rigid_modes"])  # the foot's contact modes, by the driver's code
RIGID_THRESHOLDS: dict[str, float] = dict(_L["rigid_thresholds"])
BOUNCED: int = _L["bounced"]  # added to an event's detail when its impact bounced


@dataclass(frozen=True)
class Variant:
    """One compliance variant of the model (``compliance.axes``), as ``derive`` wrote it to the manifest.

    ``coordinates`` and ``velocities`` name q's and z's entries; ``parameters`` is the layout of ``p``;
    the variant's model functions are named with ``suffix``; ``joint_stops`` as :data:`JOINT_STOPS`;
    ``closed_loop``: whether its closed loop (controller, compliant contact, drivers) is derived; ``state``: the
    layout of its drivers' state ``x`` (:data:`STATE_LAYOUT`'s blocks); ``parts``: which optional parts of the
    closed loop are derived for it (``"rigid"``: the rigid contact's model, ``"lanes"``: the SIMD lanes' forms);
    ``rigid_mode`` and ``rigid``: its rigid contact's mode vector and constants (as :data:`RIGID_MODE_LAYOUT`
    and :data:`RIGID_LAYOUT`, with a row and a travel per joint of its ``joint_stops``).
    """

    axes: int
    coordinates: tuple[str, ...]
    velocities: tuple[str, ...]
    parameters: tuple[tuple[str, int], ...]
    suffix: str
    joint_stops: tuple[tuple[str, str, str, int, int], ...]
    closed_loop: bool
    state: tuple[tuple[str, int], ...] = ()
    parts: tuple[tuple[str, bool], ...] = ()
    rigid_mode: tuple[tuple[str, int], ...] = ()
    rigid: tuple[tuple[str, int], ...] = ()

    @property
    def nx(self) -> int:
        """How many entries the drivers' state ``x`` = [q, z, impulse] has."""
        return size(self.state)

    @property
    def q_block(self) -> slice:
        """q's place in x."""
        return block(self.state, "q")

    @property
    def z_block(self) -> slice:
        """z's place in x."""
        return block(self.state, "z")

    @property
    def impulse_block(self) -> slice:
        """The contact impulse's place in x."""
        return block(self.state, "impulse")

    def derived(self, part: str) -> bool:
        """Whether the optional closed-loop part ``part`` (``"rigid"``, ``"lanes"``) is derived for this variant."""
        return dict(self.parts).get(part, False)

    @property
    def nq(self) -> int:
        """How many coordinates q has."""
        return len(self.coordinates)

    @property
    def nz(self) -> int:
        """How many velocities z has."""
        return len(self.velocities)

    def q_index(self, name: str) -> int:
        """Where coordinate ``name`` (``"theta1"``, ``"d"``, ``"phi"``, ``"psi"``, ...) sits in q."""
        return self.coordinates.index(name)

    def z_index(self, name: str) -> int:
        """Where velocity ``name`` (``"vx"``, ``"d_dot"``, ``"wx"``, ``"theta1_dot"``, ...) sits in z."""
        return self.velocities.index(name)

    @property
    def quaternion(self) -> slice:
        """The base quaternion's (w, x, y, z) place in q."""
        return slice(self.q_index("qw"), self.q_index("qz") + 1)

    @property
    def joints(self) -> slice:
        """The joints' coordinates in q: θ1, d and the compliance's hinges."""
        return slice(self.q_index("theta1"), self.nq)

    @property
    def joint_rates(self) -> list[int]:
        """The joints' rates' places in z, in the order of :attr:`joints` (θ̇1, ḋ, φ̇, ...)."""
        return [self.z_index(f"{name}_dot") for name in self.coordinates[self.joints]]

    @property
    def base_rate(self) -> slice:
        """The base's angular velocity ω0 (base frame) in z."""
        return slice(self.z_index("wx"), self.z_index("wz") + 1)

    def function(self, name: str) -> str:
        """The manifest's name of model function ``name`` for this variant (a shared one keeps its name)."""
        own = name + self.suffix
        return own if own in manifest()["functions"] else name


VARIANTS: dict[int, Variant] = {
    int(axes): Variant(
        axes=int(axes),
        coordinates=tuple(v["coordinates"]),
        velocities=tuple(v["velocities"]),
        parameters=tuple((e["name"], int(e["size"])) for e in v["parameters"]),
        suffix=v["suffix"],
        joint_stops=tuple(tuple(j) for j in v["joint_stops"]),
        closed_loop=bool(v["closed_loop"]),
        state=tuple((n, int(k)) for n, k in v["state"]),
        parts=tuple(sorted((k, bool(b)) for k, b in v["parts"].items())),
        rigid_mode=tuple((n, int(k)) for n, k in v.get("rigid_mode", _L["rigid_mode"])),
        rigid=tuple((n, int(k)) for n, k in v.get("rigid", _L["rigid"])),
    )
    for axes, v in manifest()["variants"].items()
}


#: The paper's one-axis model: the default variant, and the one every part of the closed loop supports.
LOOP_VARIANT: Variant = VARIANTS[1]
Q_BLOCK, Z_BLOCK, IMPULSE_BLOCK = (block(STATE_LAYOUT, name) for name in ("q", "z", "impulse"))  # x's blocks


def variant(axes: int, part: str | None = None, needs: str | None = None) -> Variant:
    """The model variant with ``axes`` compliance hinges; ``part`` names a consumer of its closed loop.

    Raises a one-line ``ValueError`` naming ``part`` when that variant's closed loop is not derived, or (``needs``:
    a key of :attr:`Variant.parts`, or ``"none"`` for a consumer written for the paper's one axis only) when the
    part it needs is not.

    Examples
    --------
    >>> variant(2).nq, variant(2).nz, variant(1).q_index("phi"), variant(2).nx
    (11, 10, 9, 24)
    >>> variant(2, part="run_lanes", needs="lanes").derived("lanes")  # every part is derived for the gimbal
    True
    >>> variant(3)
    Traceback (most recent call last):
    ...
    ValueError: compliance.axes: the model has variants [1, 2], got 3
    """
    v = VARIANTS.get(int(axes))
    if v is None:
        raise ValueError(f"compliance.axes: the model has variants {sorted(VARIANTS)}, got {axes!r}")
    lacking = part is not None and (
        not v.closed_loop or (needs is not None and v.axes != 1 and (needs == "none" or not v.derived(needs)))
    )
    if lacking:
        raise ValueError(
            f"compliance.axes = {axes}: {part} does not support the two-axis compliance yet (use compliance.axes = 1)"
        )
    return v


def stop_detail(joint: int, upper: bool) -> str:
    """An end-stop event's detail: which joint (a variant's ``joint_stops``) and which end.

    Parameters
    ----------
    joint
        Index in a variant's ``joint_stops`` (every variant's list starts with the one before's).
    upper
        The upper end (else the lower).
    """
    stops = max((v.joint_stops for v in VARIANTS.values()), key=len)
    return f"{stops[joint][0]} joint, {'upper' if upper else 'lower'} end"
