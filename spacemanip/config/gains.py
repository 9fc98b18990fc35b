"""Gains of the paper's controller: the values ``spacemanip tune`` designs, read from TOML and checked.

Gains are data: :mod:`gain_design` writes ``data/gains.toml``, the run time
reads it here, through the schema (:mod:`spacemanip.config.schema`): every key is
refused with its name when unknown, not a number, negative or past its
bound; the travel margins also against the joints' travel.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any

import spacemanip.config.schema as schema
from spacemanip.config.toml_reader import read_toml

__all__ = ["Gains", "check_travel_margins", "default_gains", "gains_from_toml_dict", "load_gains"]

DEFAULT_FILE = "gains.toml"  # the packaged defaults, spacemanip/data/gains.toml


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
    source
        The name of the file they were read from (None: given in code, or recorded without one).  Not part of
        their identity: two sets with the same values are equal, and share :attr:`digest`, wherever they came from.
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
    source: str | None = field(default=None, compare=False)

    def to_toml_dict(self) -> dict[str, dict[str, Any]]:
        """The gains in the file's sections, keys and units (degrees for ``_deg`` keys)."""
        return schema.write("gains", {s.key: getattr(self, _field(s)) for s in schema.settings("gains")})

    @cached_property
    def digest(self) -> str:
        """``sha256:`` and the hex digest of every gain's value (:meth:`to_toml_dict`, keys sorted, as JSON).

        The content's hash, not the file's: a file that sets some keys and the defaults for the rest, and the same
        values given in code, hash alike; any value changed by one bit hashes otherwise (JSON keeps a float's
        shortest repr, which reads back to the same double).

        Examples
        --------
        >>> load_gains().digest == load_gains(**{"force.normal_kp": load_gains().normal_kp}).digest
        True
        """
        text = json.dumps(self.to_toml_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)
        return "sha256:" + hashlib.sha256(text.encode()).hexdigest()

    def provenance(self) -> dict[str, str | None]:
        """What a record keeps of these gains besides their values: their :attr:`digest` and file name."""
        return {"sha256": self.digest, "file": self.source}

    def from_file(self, name: str | None) -> Gains:
        """These gains, named as read from the file ``name`` (its name only, not its folder: a record is portable).

        Parameters
        ----------
        name
            A path or a file name (None: no file).
        """
        return replace(self, source=None if name is None else Path(name).name)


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
    if path is None and not overrides:
        return default_gains()
    updates = schema.dotted(read_toml(path), ["gains"]) if path is not None else {}
    updates.update(overrides)
    return _gains(updates).from_file(str(path) if path is not None else None)


@lru_cache(maxsize=1)
def default_gains() -> Gains:
    """The designed gains of ``data/gains.toml`` (what a scenario flies unless it names others), read once.

    Examples
    --------
    >>> default_gains().source, default_gains() == load_gains()
    ('gains.toml', True)
    """
    return _gains({}).from_file(DEFAULT_FILE)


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
