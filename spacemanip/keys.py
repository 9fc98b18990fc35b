"""Every key a user can set: the scenario's, the robot's parameters and the gains, with unit, default, bound, reason.

One function, :func:`key_reference`, assembles the listing from what the code
already holds: the defaults and the reasons are the packaged TOML files
(``scenario.toml``, ``paper.toml``, ``gains.toml``) and their comments; a
robot parameter's bound is the docstring of its check in
:data:`spacemanip.params.SCHEMA`; a scenario key's or a gain's bound is what
its validation says when handed a value far outside it (the same message a
user gets).  A schema that later holds all of these in one place replaces
this module's sources, not its callers (``spacemanip keys``, the docs).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from importlib import resources
from typing import Any

from spacemanip.gains import check_travel_margins, load_gains
from spacemanip.params import SCHEMA, load_params
from spacemanip.scenario import Scenario

__all__ = ["GROUPS", "Key", "format_keys", "key_reference"]

#: Each group's packaged file and how its values are checked.
GROUPS = {"scenario": "scenario.toml", "robot": "paper.toml", "gains": "gains.toml"}

# The units a comment may open with (``# N/m: loose regolith ...``), as symbols; a product is space-separated.
_UNIT_SYMBOLS = {"N", "m", "s", "rad", "kg", "Hz", "deg", "%"}
# Where a comment cites its source instead of its unit (``mass = 328.0  # Table 1``): the unit the field's name implies.
_UNIT_BY_NAME = {
    "approach_speed": "m/s",
    "mass": "kg",
    "inertia": "kg m²",
    "size": "m",
    "joint_position": "m",
    "com": "m",
    "hinge_position": "m",
    "contact_point": "m",
    "foot_half_length": "m",
    "stroke": "m",
    "force_limit": "N",
    "torque_limit": "N m",
}


@dataclass(frozen=True)
class Key:
    """One settable key.

    Attributes
    ----------
    key
        The dotted key, as ``--set`` and the TOML files take it (``surface.stiffness``).
    group
        ``scenario``, ``robot`` or ``gains``.
    unit
        Its unit ("" for a ratio, a name or a switch).
    default
        The packaged default.
    bound
        What the validation accepts.
    reason
        The file's comment: the reason for the default.
    """

    key: str
    group: str
    unit: str
    default: Any
    bound: str
    reason: str


def _is_unit(token: str) -> bool:
    parts = [p for p in re.split(r"[/()·]", token.rstrip(":,").replace("²", "")) if p]
    return bool(parts) and all(p.rstrip("0123456789^-") in _UNIT_SYMBOLS for p in parts)


def _unit_and_reason(name: str, comment: str) -> tuple[str, str]:
    """A comment's leading unit (``N m/rad: ...``) and the rest; else the unit of ``_deg`` or of the field's name."""
    tokens = comment.split(" ")
    n = 0
    while n < len(tokens) and _is_unit(tokens[n]):
        n += 1
        if tokens[n - 1].endswith((":", ",")):
            break
    unit = " ".join(tokens[:n]).rstrip(":,")
    reason = " ".join(tokens[n:]).strip() if n else comment
    if not unit:
        unit = "deg" if name.endswith("_deg") else _UNIT_BY_NAME.get(name, "")
    return unit, reason


def _commented_keys(group: str) -> list[tuple[str, Any, str]]:
    """``(dotted key, default, comment)`` of every key line of the group's packaged file, in the file's order."""
    import tomllib

    section = ""
    out = []
    for line in resources.files("spacemanip.data").joinpath(GROUPS[group]).read_text(encoding="utf-8").splitlines():
        stripped = line.strip()
        if stripped.startswith("[") and stripped.endswith("]"):
            section = stripped.strip("[]").strip()
            continue
        if not stripped or stripped.startswith("#") or "=" not in stripped:
            continue
        assignment, _, comment = stripped.partition("#")
        if group == "gains" and section == "report":
            continue  # what the last design measured, not a setting
        name = assignment.partition("=")[0].strip()
        value = tomllib.loads(assignment)[name]
        out.append((f"{section}.{name}" if section else name, value, comment.strip()))
    return out


def _probes(default: Any) -> list[Any]:
    """Values far outside any sensible bound, of the default's shape."""
    if isinstance(default, bool) or isinstance(default, str):
        return ["?"]
    if isinstance(default, int):
        return [-1, 2**64]
    if isinstance(default, list):
        return [[-1e30] * len(default), [1e30] * len(default)]
    return [-1e30, 1e30]


def _refusals(key: str, group: str, default: Any) -> str:
    """What the validation says of the probes, each message once, its ``got ...`` left out."""
    seen: list[str] = []
    for probe in _probes(default):
        try:
            if group == "gains":
                check_travel_margins(load_gains(**{key: probe}), load_params())
            else:
                Scenario.paper(**{key: probe})
        except ValueError as exc:
            text = re.sub(r"\s*[,(]?\s*got .*$", "", str(exc))
            text = re.sub(rf"^{re.escape(key)}(\[\d+\])?: ", "", text)
            if text not in seen:
                seen.append(text)
    return "; ".join(seen) if seen else "any finite value"


def _schema_bound(dotted: str) -> str:
    section, _, name = dotted.partition(".")
    check = SCHEMA[section][1][name]
    first = (check.__doc__ or check.__name__).strip().splitlines()[0].rstrip(".")
    return first[0].lower() + first[1:].partition(", returned in")[0]


def key_reference(section: str | None = None) -> list[Key]:
    """Every settable key (or those of one group or section), in the packaged files' order.

    Parameters
    ----------
    section
        A group (``scenario``, ``robot``, ``gains``) or a section of one (``surface``, ``link2``, ``force``);
        None for all.

    Returns
    -------
    list of Key
        Key, unit, default, bound and reason of each.

    Examples
    --------
    >>> k = next(k for k in key_reference("surface") if k.key == "surface.stiffness")
    >>> k.unit, k.default
    ('N/m', 10000.0)
    >>> k.bound.split(" (")[0]
    'must be > 0; must be <= 1e+09 N/m'
    """
    sections = {k.partition(".")[0] for g in GROUPS for k, _, _ in _commented_keys(g) if "." in k}
    if section is not None and section not in GROUPS and section not in sections:
        known = ", ".join([*GROUPS, *sorted(sections)])
        raise ValueError(f"keys: unknown section {section!r} (known: {known})")
    out = []
    for group in GROUPS:
        for dotted, default, comment in _commented_keys(group):
            head = dotted.partition(".")[0] if "." in dotted else None
            if section is not None and section != group and section != head:
                continue
            unit, reason = _unit_and_reason(dotted.rpartition(".")[2], comment)
            bound = _schema_bound(dotted) if group == "robot" else _refusals(dotted, group, default)
            out.append(Key(dotted, group, unit, default, bound, reason))
    return out


def _shown(value: Any) -> str:
    if isinstance(value, float) and math.isfinite(value):
        return f"{value:g}"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return f'"{value}"'
    return str(value)


def format_keys(keys: list[Key]) -> str:
    """The listing ``spacemanip keys`` prints: one block per key, grouped under its file.

    Parameters
    ----------
    keys
        From :func:`key_reference`.

    Examples
    --------
    >>> print(format_keys(key_reference("rates")[:1]))
    scenario (spacemanip/data/scenario.toml; set with --set KEY=VALUE or --config FILE)
      rates.force_sensor = 1000 Hz
          bound:  must be > 0...
          reason: Section 3: the fastest of the three time scales
    """
    lines: list[str] = []
    group = None
    for k in keys:
        if k.group != group:
            group = k.group
            how = "--gains FILE" if group == "gains" else "--set KEY=VALUE or --config FILE"
            lines += [""] if lines else []
            lines.append(f"{group} (spacemanip/data/{GROUPS[group]}; set with {how})")
        unit = f" {k.unit}" if k.unit else ""
        lines.append(f"  {k.key} = {_shown(k.default)}{unit}")
        lines.append(f"      bound:  {k.bound}")
        if k.reason:
            lines.append(f"      reason: {k.reason}")
    return "\n".join(lines)
