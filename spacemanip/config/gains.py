"""Gains of the paper's controller: the values ``spacemanip tune`` designs, read from TOML and checked.

Gains are data: :mod:`gain_design` writes ``data/gains.toml``, the run time
reads it here, through the schema (:mod:`spacemanip.config.schema`): every key is
refused with its name when unknown, not a number, negative or past its
bound; the travel margins also against the joints' travel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import spacemanip.config.schema as schema
from spacemanip.config.toml_reader import read_toml

__all__ = ["Gains", "check_travel_margins", "gains_from_toml_dict", "load_gains"]


@dataclass(frozen=True)
class Gains:
    """Gains of the paper's controller (see ``data/gains.toml`` for the reasons).

    Parameters
    ----------
    normal_kp, normal_ki, tangential_kp, tangential_ki
        The force PI of Eqs. (8)–(9), normal and along the surface.
    normal_damping, tangential_damping
        Damping of the contact point's velocity, N s/m.
    hold_linear_kp, hold_linear_kd, hold_rotary_kp, hold_rotary_kd
        The joints' hold outside force control.
    attitude_kp, attitude_kd
        Eq. (12)'s PD.
    attitude_push_feedforward
        Eq. (13)'s push moment fed forward.
    travel_rotary_margin, travel_linear_margin
        How close (rad, m) a joint may come to an end before the push ends.
    """

    normal_kp: float
    normal_ki: float
    tangential_kp: float
    tangential_ki: float
    normal_damping: float
    tangential_damping: float
    hold_linear_kp: float
    hold_linear_kd: float
    hold_rotary_kp: float
    hold_rotary_kd: float
    attitude_kp: float
    attitude_kd: float
    attitude_push_feedforward: bool = True
    travel_rotary_margin: float = math.radians(2.0)  # rad
    travel_linear_margin: float = 0.01  # m

    def to_toml_dict(self) -> dict[str, dict[str, Any]]:
        """The gains in the file's sections, keys and units (degrees for ``_deg`` keys)."""
        return schema.write("gains", {s.key: getattr(self, _field(s)) for s in schema.settings("gains")})


def _field(s: schema.Setting) -> str:
    """The :class:`Gains` field of a key: its name, prefixed by its section outside ``[force]``."""
    return s.field if s.section == "force" else f"{s.section}_{s.field}"


def load_gains(path: str | Path | None = None, **overrides: Any) -> Gains:
    """Gains from ``data/gains.toml``, a user file with some of its keys, and dotted overrides.

    Raises ``ValueError`` naming the key for unknown keys, non-numbers and negative gains.

    Parameters
    ----------
    path
        A user's gains TOML (some keys).
    overrides
        Dotted keys, e.g. ``force.normal_kp``.

    Examples
    --------
    >>> from spacemanip import load_gains
    >>> load_gains(**{"force.normal_kp": 0.1}).normal_kp
    0.1
    """
    updates = schema.dotted(read_toml(path), ["gains"]) if path is not None else {}
    updates.update(overrides)
    return _gains(updates)


def gains_from_toml_dict(tables: dict[str, dict[str, Any]]) -> Gains:
    """Gains from the sections :meth:`Gains.to_toml_dict` writes (what ``run.json`` keeps with a result).

    Parameters
    ----------
    tables
        Sections as :meth:`Gains.to_toml_dict` writes them.
    """
    return _gains(schema.dotted(tables, ["gains"]))


def _gains(updates: dict[str, Any]) -> Gains:
    values = schema.read("gains", updates)
    return schema.mark_checked(Gains(**{_field(s): values[s.key] for s in schema.settings("gains")}))


def check_travel_margins(gains: Gains, params: Any) -> None:
    """Refuse travel margins that leave no room to push: each must be under half its joint's travel.

    Parameters
    ----------
    gains
        The gains' travel margins.
    params
        The robot's travel.
    """
    _checked_travel_margins(gains, params)


@lru_cache(maxsize=64)
def _checked_travel_margins(gains: Gains, params: Any) -> None:
    """:func:`check_travel_margins` once per (gains, parameters), both frozen: a campaign's runs share them and
    each run's check cost more than its metrics' reductions (a refusal raises, and is not kept)."""
    values = {**schema.flat(params.to_toml_dict()), **schema.flat(gains.to_toml_dict())}
    for s in schema.settings("gains"):  # the relations to the robot's travel (bounds.toml: under_half_of)
        s.check_relations(values[s.key], values)
