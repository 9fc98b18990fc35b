"""The closed loop's layouts, as ``make derive`` wrote them to ``generated/MANIFEST.json``.

One author (``derive/layouts.py``), read here: the order of every vector the
generated functions and the C drivers exchange, the phase names, the event and
status codes.  Nothing here is typed by hand.  The drivers' own struct and
records are the run time's (:mod:`spacemanip.native`), not the derivation's.
"""

from __future__ import annotations

from spacemanip.backend import manifest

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
    "JOINT_STOPS",
    "LOOP_LAYOUT",
    "NFRIC",
    "NX",
    "N_RIM",
    "PHASES",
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
    "offsets",
    "size",
]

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
