"""A scenario or gains checked through the schema whatever built them: the same refusals as a file's.

An object built by a schema read (:meth:`Scenario.from_settings`, :func:`load_gains`, ...) is marked so
(:func:`spacemanip.config.schema.mark_checked`); one that was not (``dataclasses.replace``'s, or made by hand)
is written back to its settings and read through the schema again, and every one of its fields must be what
those settings give.  :func:`spacemanip.run.case.prepare` calls these for every run.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import fields, is_dataclass
from typing import Any

import numpy as np

import spacemanip.config.schema as schema
from spacemanip.config.gains import Gains, gains_from_toml_dict
from spacemanip.config.scenario import Scenario

__all__ = ["checked_gains", "checked_scenario", "recheck"]


def checked_scenario(scenario: Scenario) -> Scenario:
    """``scenario`` itself, once the schema accepts it (:func:`recheck` unless a schema read built it).

    Parameters
    ----------
    scenario
        The scenario handed to a run.

    Examples
    --------
    >>> import dataclasses
    >>> checked_scenario(dataclasses.replace(Scenario.paper(), desired_force=-5.0))
    Traceback (most recent call last):
    ...
    ValueError: desired_force: must be > 0, got -5.0
    """
    if not schema.is_checked(scenario):
        gains = checked_gains(scenario.gains) if isinstance(scenario.gains, Gains) else scenario.gains
        recheck(scenario, lambda: Scenario.from_dict(scenario.to_dict(), gains=gains), "scenario")
    return scenario


def checked_gains(gains: Gains) -> Gains:
    """``gains`` itself, once the schema accepts them (:func:`recheck` unless a schema read built them).

    Parameters
    ----------
    gains
        The gains handed to a run.
    """
    if not schema.is_checked(gains):
        recheck(gains, lambda: gains_from_toml_dict(gains.to_toml_dict()), "gains")
    return gains


def recheck(obj: Any, rebuilt, name: str) -> None:
    """Check ``obj`` (a scenario or gains that no schema read built: ``dataclasses.replace``'s, or made by hand)
    through the schema again: ``rebuilt()`` reads its settings back as a file's would be, and every field of
    ``obj`` must be what those settings give.

    Parameters
    ----------
    obj
        The object.
    rebuilt
        Makes the same kind of object from ``obj``'s settings, through the schema (refusing by key and bound).
    name
        How a refusal names it.

    Raises
    ------
    ValueError
        The key and its bound, in one line; or the field that does not follow from the settings.
    """
    try:
        again = rebuilt()
    except (ValueError, TypeError):
        raise
    except (ArithmeticError, AttributeError, KeyError, IndexError, RecursionError) as exc:
        raise ValueError(f"{name}: its values are not settings ({type(exc).__name__}: {exc})") from None
    where = _differs(obj, again, name)
    if where is not None:
        raise ValueError(f"{where}: does not follow from the settings (changed by hand?): build it from settings")


def _differs(a: Any, b: Any, name: str) -> str | None:
    """The first field (dotted, from ``name``) where ``a`` and ``b`` differ beyond the settings' round-off."""
    if is_dataclass(a) and not isinstance(a, type):
        if type(a) is not type(b):
            return name
        for f in fields(a):
            if not f.compare:  # not part of the value (e.g. the file gains were read from)
                continue
            where = _differs(getattr(a, f.name), getattr(b, f.name), f"{name}.{f.name}")
            if where is not None:
                return where
        return None
    if isinstance(a, (tuple, list, np.ndarray)):
        if not isinstance(b, (tuple, list, np.ndarray)) or len(a) != len(b):
            return name
        return next((w for i, (x, y) in enumerate(zip(a, b)) if (w := _differs(x, y, f"{name}[{i}]"))), None)
    if isinstance(a, (bool, np.bool_, str)) or isinstance(b, (bool, np.bool_, str)):
        return None if type(a) is type(b) and a == b else name
    if isinstance(a, numbers.Real) and isinstance(b, numbers.Real):
        return None if math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=1e-300) else name
    return None if a == b else name
