"""One schema for every setting: each key of the packaged files with its unit, default, bound, reason and conversion.

The packaged TOML files are the schema's data, read here and nowhere else:

- ``data/paper.toml`` (the robot), ``data/scenario.toml`` (the case) and ``data/gains.toml`` (the controller):
  every key and its default;
- ``data/bounds.toml``: per key its ``unit``, the ``reason`` for its default, its physical bound ``[min, max]``
  with the bound's reason ``why``, and
  what the default's type does not say: its ``check`` where it is more than a number, a vector or an
  interval (``unit_vector``, ``principal_inertia``, ``restitution``), its ``choices``, and the relations
  that tie it to another key (``below``, ``at_most``, ``within``, ``contains``, ``within_travel``,
  ``multiple_of``, ``under_half_of``, ``norm_max``).

Keys ending in ``_deg`` are degrees in the files and radians in the code (the suffix dropped), converted
here, once each way.  A key added to a data file with its line in ``bounds.toml`` is read, checked,
bounded, listed by ``spacemanip keys`` and written back with no further code than the field that reads it.

A value passes three checks in turn, each with its own one-line message naming the key: its own check
(a finite number, > 0, a unit vector, ...), then its relations to other keys, then its bound.
"""

from __future__ import annotations

import functools
import math
import numbers
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from spacemanip.config.toml_reader import read_default_once

__all__ = [
    "FILES",
    "Setting",
    "bound_of",
    "check_bound",
    "dotted",
    "file_of",
    "flat",
    "is_checked",
    "mark_checked",
    "read",
    "sections",
    "setting",
    "setting_of",
    "settings",
    "unknown",
    "write",
]

#: The settings' files by name: the robot ("paper"), the case and the controller's gains.
FILES = {"paper": "paper.toml", "scenario": "scenario.toml", "gains": "gains.toml"}
SCHEMA_DATA = "bounds.toml"
#: Tables of a file that record rather than set: the last tuning's report beside the gains.
RECORDS = {"gains": ("report",)}


_CHECKED = "_through_schema"  # set on an object this module's read built (frozen: a replace makes a new one)


def mark_checked(obj: Any) -> Any:
    """Mark the frozen ``obj`` (a scenario, gains) as built from values :func:`read` checked; ``obj`` itself.

    :func:`spacemanip.case.prepare` checks an object without the mark again (one made by
    ``dataclasses.replace`` or by hand), whatever built it.

    Parameters
    ----------
    obj
        A frozen dataclass instance just built from :func:`read`'s values.
    """
    object.__setattr__(obj, _CHECKED, True)
    return obj


def is_checked(obj: Any) -> bool:
    """Whether :func:`mark_checked` marked ``obj`` (a frozen object cannot be changed after it).

    Parameters
    ----------
    obj
        Any object.
    """
    return getattr(obj, "__dict__", {}).get(_CHECKED, False) is True


# ------------------------------------------------------------------ a value's own check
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


def restitution(name: str, value: Any) -> float:
    """A coefficient of restitution in (0, 1]."""
    x = finite_number(name, value)
    if not 0.0 < x <= 1.0:
        raise ValueError(f"{name}: must be in (0, 1], got {x}")
    return x


def vector(name: str, value: Any) -> tuple[float, float, float]:
    """Three finite numbers."""
    return _numbers(name, value, 3)  # type: ignore[return-value]


def positive_vector(name: str, value: Any) -> tuple[float, float, float]:
    """Three finite numbers > 0."""
    v = vector(name, value)
    for i, x in enumerate(v):
        if x <= 0.0:
            raise ValueError(f"{name}[{i}]: must be > 0, got {x}")
    return v


def unit_vector(name: str, value: Any) -> tuple[float, float, float]:
    """Three finite numbers of norm 1 (to 1e-6), normalized."""
    v = vector(name, value)
    n = math.sqrt(sum(x * x for x in v))
    if abs(n - 1.0) > 1e-6:
        raise ValueError(f"{name}: must be a unit vector, got norm {n:.6g}")
    return tuple(x / n for x in v)  # type: ignore[return-value]


def principal_inertia(name: str, value: Any) -> tuple[float, float, float]:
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


def interval(name: str, value: Any) -> tuple[float, float]:
    """Two finite numbers, lower < upper."""
    lo, hi = _numbers(name, value, 2)
    if not lo < hi:
        raise ValueError(f"{name}: lower bound {lo} must be < upper bound {hi}")
    return (lo, hi)


def flag(name: str, value: Any) -> bool:
    """True or false."""
    if not isinstance(value, bool):
        raise ValueError(f"{name}: expected true or false, got {value!r}")
    return value


#: A check by its name in ``bounds.toml``: the function and how a listing says what it accepts.
CHECKS: dict[str, tuple[Callable[[str, Any], Any], str]] = {
    "number": (finite_number, "must be a finite number"),
    "positive": (positive, "must be > 0"),
    "nonnegative": (nonnegative, "must be >= 0"),
    "restitution": (restitution, "must be in (0, 1]"),
    "vector": (vector, "must be 3 finite numbers"),
    "positive_vector": (positive_vector, "must be 3 numbers > 0"),
    "unit_vector": (unit_vector, "must be a unit vector"),
    "principal_inertia": (principal_inertia, "must be principal moments > 0, each at most the sum of the other two"),
    "interval": (interval, "must be [lower, upper] with lower < upper"),
    "flag": (flag, "expected true or false"),
}


def _power_of_two(n: int) -> str:
    """``n + 1`` as ``2^k)`` when it is a large power of two (a seed's range), else ``n]``."""
    k = (n + 1).bit_length() - 1
    return f"2^{k})" if n > 2**32 and n + 1 == 2**k else f"{n}]"


# ------------------------------------------------------------------ the relations between keys
def _relation_text(kind: str, other: Any, unit: str) -> str:
    """How a listing says what a relation asks (the words of its refusal)."""
    if kind == "contains":
        return f"must contain {other:g} (the joint's rest position, where a run starts)"
    if kind == "norm_max":
        return f"must be at most {other:g} {unit} in norm"
    return {
        "below": f"must be < {other}",
        "at_most": f"must be <= {other}",
        "within": f"must be within {other}",
        "within_travel": f"must be within ± the travel of {other}",
        "multiple_of": f"must be a whole multiple of {other}",
        "under_half_of": f"must be < half the joint's travel ({other})",
    }[kind]


def _relation(s: Setting, kind: str, target: Any, v: Any, values: Mapping[str, Any]) -> None:
    """Refuse ``v`` (``s``'s value, file units) that breaks its relation ``kind`` to ``target``."""
    if kind == "contains":
        lo, hi = v
        if not lo <= target <= hi:
            raise ValueError(f"{s.key}: {_relation_text(kind, target, s.unit)}, got [{lo:g}, {hi:g}]")
        return
    if kind == "norm_max":
        if math.sqrt(sum(x * x for x in v)) > target:
            raise ValueError(f"{s.key}: {_relation_text(kind, target, s.unit)} ({s.why}), got {list(v)}")
        return
    if target not in values:
        return  # a key of a file not read with this one: its reader checks it with both (gains.check_travel_margins)
    o = values[target]
    unit = setting_of(target).unit
    if kind == "below" and not v < o:
        raise ValueError(f"{s.key}: must be < {target} ({o} {unit}), got {v}")
    if kind == "at_most" and not v <= o:
        raise ValueError(f"{s.key}: must be <= {target} ({o} {unit}), got {v}")
    if kind == "within" and not o[0] <= v <= o[1]:
        raise ValueError(f"{s.key}: must be within {target} [{o[0]}, {o[1]}] {unit}, got {v}")
    if kind == "within_travel":
        reach = max(abs(x) for x in o)
        if not abs(v) < reach:
            shown = f"{reach:.0f}°" if s.unit == "deg" else f"{reach:g} {s.unit}"
            raise ValueError(f"{s.key}: must be within ±{shown} (the travel of {target}), got {v}")
    if kind == "multiple_of":
        ratio = v / o
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"{s.key}: must be a whole multiple of {target} (got a ratio of {ratio:.4g})")
    if kind == "under_half_of" and not 2 * v < o[1] - o[0]:
        raise ValueError(f"{s.key}: must be < half the joint's travel ({target} spans {o[1] - o[0]:g}), got {v:g}")


RELATIONS = ("below", "at_most", "within", "contains", "within_travel", "multiple_of", "under_half_of", "norm_max")


# ------------------------------------------------------------------ one setting
@dataclass(frozen=True)
class Setting:
    """One key of a settings file, as the schema knows it.

    Attributes
    ----------
    file
        ``"paper"``, ``"scenario"`` or ``"gains"`` (:data:`FILES`).
    key
        The dotted key as the file and ``--set`` write it (``surface.inclination_deg``).
    default
        The packaged value, in the file's units.
    unit
        Its unit in the file ("" for a ratio, a name or a switch).
    low, high
        Its physical bound in the file's units (None: none, for a name or a switch).
    why
        The bound's reason.
    reason
        The default's reason (``bounds.toml``'s ``reason``).
    check
        Its own check, a name of :data:`CHECKS`, ``"whole"`` or ``"choice"``.
    choices
        The names a ``"choice"`` takes.
    relations
        ``(kind, other key or number)`` pairs, checked after the key's own check.
    """

    file: str
    key: str
    default: Any
    unit: str
    low: Any
    high: Any
    why: str
    reason: str
    check: str
    choices: tuple[str, ...] = ()
    relations: tuple[tuple[str, Any], ...] = ()

    @property
    def section(self) -> str:
        """The table the key sits in ("" at the file's top)."""
        return self.key.rpartition(".")[0]

    @property
    def field(self) -> str:
        """The name the code reads: the key's last part without ``_deg``."""
        return self.key.rpartition(".")[2].removesuffix("_deg")

    @property
    def degrees(self) -> bool:
        """Whether the file gives it in degrees (the code holds radians)."""
        return self.key.endswith("_deg")

    def checked(self, value: Any) -> Any:
        """``value`` through the key's own check, still in the file's units (vectors as tuples)."""
        if self.check == "whole":  # numpy's integers are whole numbers too (a campaign's draws are)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
                raise ValueError(f"{self.key}: {self._whole_text()}, got {value!r}")
            if not self.low <= int(value) <= self.high:
                raise ValueError(f"{self.key}: {self._whole_text()}, got {value!r}")
            return int(value)
        if self.check == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise ValueError(f"{self.key}: {self._choice_text()}, got {value!r}")
            return value
        return CHECKS[self.check][0](self.key, value)

    def to_code(self, value: Any) -> Any:
        """A checked value in the code's units: radians for a key in degrees."""
        if not self.degrees:
            return value
        return tuple(math.radians(x) for x in value) if isinstance(value, tuple) else math.radians(value)

    def to_file(self, value: Any) -> Any:
        """A value of the code in the file's units (degrees for ``_deg``; a vector as a list)."""
        if self.degrees:
            value = [math.degrees(x) for x in value] if isinstance(value, (tuple, list)) else math.degrees(value)
        return list(value) if isinstance(value, tuple) else value

    def check_bound(self, value: Any) -> None:
        """Refuse ``value`` (file units, a number or each number of a vector) outside ``[low, high]``."""
        if self.low is None or self.check == "whole":
            return
        items = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value]
        for i, x in enumerate(items):
            if isinstance(x, (bool, np.bool_)) or not isinstance(x, numbers.Real):
                continue  # a type error is its own check's to name
            if not self.low <= x <= self.high:
                where = f"{self.key}[{i}]" if isinstance(value, (list, tuple, np.ndarray)) else self.key
                raise ValueError(f"{where}: {self._bound_text()}, got {x:g}")

    def check_relations(self, value: Any, values: Mapping[str, Any]) -> None:
        """Refuse ``value`` (file units, checked) that breaks a relation to another key's value in ``values``."""
        for kind, target in self.relations:
            _relation(self, kind, target, value, values)

    def describe(self) -> str:
        """What the key accepts, in the words of its refusals (what ``spacemanip keys`` prints as its bound)."""
        if self.check == "whole":
            parts = [self._whole_text()]
        elif self.check == "choice":
            parts = [self._choice_text()]
        else:
            parts = [CHECKS[self.check][1]]
        parts += [_relation_text(kind, target, self.unit) for kind, target in self.relations]
        if self.low is not None and self.check != "whole":
            parts.append(self._bound_text())
        return "; ".join(p for p in parts if p)

    def _bound_text(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return f"must be within [{self.low:g}, {self.high:g}]{unit} ({self.why})"

    def _whole_text(self) -> str:
        return f"expected a whole number in [{self.low}, {_power_of_two(self.high)}"

    def _choice_text(self) -> str:
        return f"must be one of {', '.join(repr(c) for c in self.choices)}"


def _inferred_check(default: Any, low: Any) -> str:
    """The check a key's default and bound imply, where ``bounds.toml`` names none."""
    if isinstance(default, bool):
        return "flag"
    if isinstance(default, str):
        return "choice"
    if isinstance(default, int):
        return "whole"
    if isinstance(default, list):
        if len(default) == 2:
            return "interval"
        return "positive_vector" if low is not None and low > 0 else "vector"
    if low is None:
        return "number"
    return "positive" if low > 0 else "nonnegative" if low == 0 else "number"


@functools.cache
def _schema() -> dict[str, dict[str, Setting]]:
    """Every file's settings by dotted key, in the file's order."""
    data = read_default_once(SCHEMA_DATA)
    out: dict[str, dict[str, Setting]] = {}
    for file in FILES:
        defaults = read_default_once(FILES[file])
        entries = data.get(file, {})
        table: dict[str, Setting] = {}
        for head, value in defaults.items():
            if head in RECORDS.get(file, ()):
                continue
            items = value.items() if isinstance(value, dict) else [(None, value)]
            for name, default in items:
                key = head if name is None else f"{head}.{name}"
                entry = entries.get(head, {}) if name is None else entries.get(head, {}).get(name, {})
                low, high = entry.get("min"), entry.get("max")
                relations = tuple((k, entry[k]) for k in RELATIONS if k in entry)
                table[key] = Setting(
                    file=file,
                    key=key,
                    default=default,
                    unit=entry.get("unit", ""),
                    low=low,
                    high=high,
                    why=entry.get("why", ""),
                    reason=entry.get("reason", ""),
                    check=entry.get("check", _inferred_check(default, low)),
                    choices=tuple(entry.get("choices", ())),
                    relations=relations,
                )
        out[file] = table
    _check_data(data, out)
    return out


# What a key's line in bounds.toml may say.
FIELDS = {"min", "max", "unit", "why", "reason", "check", "choices", *RELATIONS}


def _check_data(data: dict[str, Any], schema: dict[str, dict[str, Setting]]) -> None:
    """The schema's data consistent, once: each line of ``bounds.toml`` a key, its fields and check known, each
    relation naming a key that exists (a typo there would be a check that silently never runs)."""
    every = {k for table in schema.values() for k in table}
    for file, tables in data.items():
        for head, entry in tables.items():
            lines = {head: entry} if "why" in entry or "unit" in entry else {f"{head}.{k}": e for k, e in entry.items()}
            for key, line in lines.items():
                if key not in schema.get(file, {}):
                    raise RuntimeError(f"bounds.toml: [{file}] {key} is not a key of {FILES.get(file, file)}")
                if set(line) - FIELDS:
                    raise RuntimeError(f"bounds.toml: {key}: unknown field {sorted(set(line) - FIELDS)[0]}")
    for table in schema.values():
        for s in table.values():
            if s.check not in CHECKS and s.check not in ("whole", "choice"):
                raise RuntimeError(f"bounds.toml: {s.key}: unknown check {s.check!r} (known: {', '.join(CHECKS)})")
            if s.check == "choice" and not s.choices:
                raise RuntimeError(f"bounds.toml: {s.key}: a name needs its choices")
            for kind, target in s.relations:
                if isinstance(target, str) and target not in every:
                    raise RuntimeError(f"bounds.toml: {s.key}'s {kind} names {target}, not a key of any file")


def settings(file: str) -> tuple[Setting, ...]:
    """Every setting of one file, in the file's order.

    Parameters
    ----------
    file
        ``"paper"``, ``"scenario"`` or ``"gains"``.

    Examples
    --------
    >>> from spacemanip.config.schema import settings
    >>> s = next(s for s in settings("scenario") if s.key == "surface.inclination_deg")
    >>> s.default, s.unit, s.field, s.to_code(180.0) == math.pi
    (10.0, 'deg', 'inclination', True)
    """
    return tuple(_schema()[file].values())


def setting(file: str, key: str) -> Setting | None:
    """One file's setting by its dotted key, or None.

    Parameters
    ----------
    file, key
        The file's name (:data:`FILES`) and the dotted key.

    Examples
    --------
    >>> setting("paper", "main_body.mass").unit
    'kg'
    """
    return _schema()[file].get(key)


def setting_of(key: str) -> Setting:
    """The setting of a dotted ``key``, whichever file has it (the files share no key); ``KeyError`` if none."""
    for table in _schema().values():
        if key in table:
            return table[key]
    raise KeyError(key)


@functools.cache
def sections(file: str) -> tuple[str, ...]:
    """The tables of ``file`` (a name of :data:`FILES`), in its order."""
    return tuple(dict.fromkeys(s.section for s in settings(file) if s.section))


def bound_of(file: str, name: str) -> dict[str, Any] | None:
    """The physical bound of ``name`` (a dotted key of ``file``) as ``bounds.toml`` writes it, or None.

    Parameters
    ----------
    file, name
        Which data file and which of its keys, e.g. ``("scenario", "surface.height")``.

    Examples
    --------
    >>> bound_of("scenario", "surface.height")["max"]
    1000.0
    """
    s = setting(file, name)
    if s is None or s.low is None:
        return None
    return {"min": s.low, "max": s.high, "unit": s.unit, "why": s.why}


def check_bound(file: str, name: str, value: Any) -> None:
    """Refuse ``value`` (a number, or each number of a vector, in the file's units) outside its key's bound.

    Parameters
    ----------
    file, name
        Which data file and which of its keys.
    value
        The value as the file gives it.

    Examples
    --------
    >>> check_bound("paper", "main_body.mass", 1e9)
    Traceback (most recent call last):
    ...
    ValueError: main_body.mass: must be within [10, 1e+06] kg (from a microsatellite to a space station; \
1e6 kg already stands still under a 20 N push), got 1e+09
    """
    s = setting(file, name)
    if s is not None:
        s.check_bound(value)


# ------------------------------------------------------------------ reading a file's settings
def dotted(tables: Mapping[str, Any], files: Iterable[str]) -> dict[str, Any]:
    """``tables`` as a file or ``**kwargs`` give them, flattened: a section of ``files`` to ``section.key``.

    A section given as something other than a table is refused, naming it; a record (the tuning report) is left out.
    """
    known = {sec for f in files for sec in sections(f)}
    records = {r for f in files for r in RECORDS.get(f, ())}
    out: dict[str, Any] = {}
    for key, value in tables.items():
        if key in records:
            continue
        if key in known:
            if not isinstance(value, Mapping):
                raise ValueError(f"{key}: expected a table of values, got {value!r}")
            out.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            out[key] = value
    return out


def file_of(key: str, files: Iterable[str]) -> str | None:
    """Which of ``files`` a dotted ``key`` belongs to: the one that has its section or the key itself (else None)."""
    head = key.partition(".")[0] if "." in key else key
    for f in files:
        if head in sections(f) or setting(f, key) is not None:
            return f
    return None


def unknown(file: str, key: str) -> ValueError:
    """The refusal of a ``key`` that ``file`` lacks, naming those it has: its section's, or its tables and keys."""
    head = key.partition(".")[0]
    if "." in key and head in sections(file):
        known = [s.key.rpartition(".")[2] for s in settings(file) if s.section == head]
        return ValueError(f"{key}: unknown key (known: {', '.join(known)})")
    known = list(dict.fromkeys(s.section or s.key for s in settings(file)))
    return ValueError(f"{head}: unknown key (known: {', '.join(known)})")


def read(
    file: str, updates: Mapping[str, Any], *, complete: bool = False, others: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """A file's settings checked: every key, in the code's units, by dotted key.

    Parameters
    ----------
    file
        ``"paper"``, ``"scenario"`` or ``"gains"``.
    updates
        Dotted keys and their values in the file's units (the packaged defaults for the rest).
    complete
        Every key must be given (a whole file, as ``run.json`` keeps it): a missing one is refused.
    others
        Other files' values by dotted key, file units, for the relations that reach across files.

    Raises
    ------
    ValueError
        An unknown or missing key, or a value its check, a relation or its bound refuses, naming the key.
    """
    table = _schema()[file]
    for key in updates:
        if key not in table:
            raise unknown(file, key)
    checked, code = _defaults(file)
    given = [(key, s) for key, s in table.items() if key in updates]  # in the file's order, as each is checked
    if complete and len(given) < len(table):
        raise ValueError(f"{next(k for k in table if k not in updates)}: missing")
    values = {**checked, **{key: s.checked(updates[key]) for key, s in given}}
    scope = {**(others or {}), **values}
    for key, s in table.items():
        s.check_relations(values[key], scope)
    for key, s in given:  # a default lies inside its bound (tests/test_contract_api.py holds the data to it)
        s.check_bound(updates[key])
    return {**code, **{key: s.to_code(values[key]) for key, s in given}}


@functools.cache
def _defaults(file: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """A file's defaults checked (file units) and in the code's units, once: shared, never changed."""
    checked = {key: s.checked(s.default) for key, s in _schema()[file].items()}
    return checked, {key: _schema()[file][key].to_code(v) for key, v in checked.items()}


def write(file: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """The code's ``values`` (by dotted key) as ``file`` lays them out: tables, file units, lists."""
    out: dict[str, Any] = {}
    for s in settings(file):
        v = s.to_file(values[s.key])
        if s.section:
            out.setdefault(s.section, {})[s.key.rpartition(".")[2]] = v
        else:
            out[s.key] = v
    return out


def flat(tables: Mapping[str, Any]) -> dict[str, Any]:
    """``tables`` as :func:`write` wrote them, by dotted key again (file units)."""
    out: dict[str, Any] = {}
    for key, value in tables.items():
        if isinstance(value, Mapping):
            out.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            out[key] = value
    return out
