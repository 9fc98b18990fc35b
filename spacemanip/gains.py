"""Gains of the paper's controller: the values ``spacemanip tune`` designs, read from TOML and checked.

Gains are data: :mod:`gain_design` writes ``data/gains.toml``, the run time
reads it here.  Every key is refused with its name when unknown, not a
number, or negative; the travel margins also against the joints' travel.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from spacemanip.params import check_bound, finite_number, nonnegative, read_default, read_toml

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
        d = asdict(self)
        return {
            "force": {
                k: d[k]
                for k in (
                    "normal_kp",
                    "normal_ki",
                    "tangential_kp",
                    "tangential_ki",
                    "normal_damping",
                    "tangential_damping",
                )
            },
            "hold": {k.removeprefix("hold_"): d[k] for k in d if k.startswith("hold_")},
            "attitude": {
                "kp": d["attitude_kp"],
                "kd": d["attitude_kd"],
                "push_feedforward": d["attitude_push_feedforward"],
            },
            "travel": {
                "rotary_margin_deg": math.degrees(d["travel_rotary_margin"]),
                "linear_margin": d["travel_linear_margin"],
            },
        }


_GAIN_KEYS = {
    "force": ("normal_kp", "normal_ki", "tangential_kp", "tangential_ki", "normal_damping", "tangential_damping"),
    "hold": ("linear_kp", "linear_kd", "rotary_kp", "rotary_kd"),
    "attitude": ("kp", "kd", "push_feedforward"),
    "travel": ("rotary_margin_deg", "linear_margin"),
}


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
    updates = _dotted(read_toml(path)) if path is not None else {}
    updates.update(overrides)
    return _gains(updates)


def gains_from_toml_dict(tables: dict[str, dict[str, Any]]) -> Gains:
    """Gains from the sections :meth:`Gains.to_toml_dict` writes (what ``run.json`` keeps with a result).

    Parameters
    ----------
    tables
        Sections as :meth:`Gains.to_toml_dict` writes them.
    """
    return _gains(_dotted(tables))


def _dotted(tables: dict[str, Any]) -> dict[str, Any]:
    tables = dict(tables)
    tables.pop("report", None)  # a tuning report may sit beside the gains
    out: dict[str, Any] = {}
    for section, table in tables.items():
        if not isinstance(table, dict):
            raise ValueError(f"{section}: unknown key (known: {', '.join(_GAIN_KEYS)})")
        out.update({f"{section}.{k}": v for k, v in table.items()})
    return out


def _gains(updates: dict[str, Any]) -> Gains:
    raw = read_default("gains.toml")
    for dotted, value in updates.items():
        section, _, key = dotted.partition(".")
        if section not in _GAIN_KEYS or key not in _GAIN_KEYS[section]:
            known = ", ".join(f"{s}.{k}" for s, ks in _GAIN_KEYS.items() for k in ks)
            raise ValueError(f"{dotted}: unknown gain (known: {known})")
        raw[section][key] = value
    values: dict[str, Any] = {}
    for section, keys in _GAIN_KEYS.items():
        for key in keys:
            name = f"{section}.{key}"
            v = raw[section][key]
            if key == "push_feedforward":
                if not isinstance(v, bool):
                    raise ValueError(f"{name}: expected true or false, got {v!r}")
                values["attitude_push_feedforward"] = v
                continue
            field_name = key if section == "force" else f"{section}_{key}"
            value = nonnegative(name, finite_number(name, v))
            check_bound("gains", name, v)
            if key.endswith("_deg"):  # degrees in the file, radians inside
                field_name, value = field_name.removesuffix("_deg"), math.radians(value)
            values[field_name] = value
    return Gains(**values)


def check_travel_margins(gains: Gains, params: Any) -> None:
    """Refuse travel margins that leave no room to push: each must be under half its joint's travel.

    Parameters
    ----------
    gains
        The gains' travel margins.
    params
        The robot's travel.
    """
    rotary = ("rotary_margin_deg", gains.travel_rotary_margin, "link1.angle_limits_deg", params.link1.angle_limits)
    linear = ("linear_margin", gains.travel_linear_margin, "link2.stroke", params.link2.stroke)
    for (key, margin, travel, (lo, hi)), scale in ((rotary, math.degrees(1.0)), (linear, 1.0)):  # shown in file units
        if not 2 * margin < hi - lo:
            raise ValueError(
                f"travel.{key}: must be < half the joint's travel ({travel} spans {(hi - lo) * scale:g}), "
                f"got {margin * scale:g}"
            )
