"""Every key a user can set: the scenario's, the robot's parameters and the gains, with unit, default, bound, reason.

One function, :func:`key_reference`, lists them from the one schema of every
setting (:mod:`spacemanip.config.schema`): the defaults and the reasons are the
packaged TOML files (``scenario.toml``, ``paper.toml``, ``gains.toml``) and
their comments, the unit, the check, the relations and the bound are
``bounds.toml``'s; the bound is written in the words of the refusal a value
outside it gets.  ``spacemanip keys`` and the docs' key table print it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import spacemanip.config.schema as schema

__all__ = ["GROUPS", "Key", "format_keys", "key_reference"]

#: Each group's packaged file (the robot's is the schema's ``"paper"``).
GROUPS = {"scenario": "scenario.toml", "robot": "paper.toml", "gains": "gains.toml"}
_FILE = {"scenario": "scenario", "robot": "paper", "gains": "gains"}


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
    'must be > 0; must be within [1, 1e+09] N/m'
    """
    sections = {sec for file in _FILE.values() for sec in schema.sections(file)}
    if section is not None and section not in GROUPS and section not in sections:
        known = ", ".join([*GROUPS, *sorted(sections)])
        raise ValueError(f"keys: unknown section {section!r} (known: {known})")
    out = []
    for group, file in _FILE.items():
        for s in schema.settings(file):
            if section is not None and section not in (group, s.section):
                continue
            out.append(Key(s.key, group, s.unit, s.default, s.describe(), s.reason))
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
