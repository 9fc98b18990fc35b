"""The C drivers' event log, decoded: what happened in a run, as :class:`~spacemanip.errors.Event` objects.

The compiled loops (``spacemanip/run/native/``) log each event as (time, kind, detail) with a small integer for
its detail; this module is the one place that reads those integers back (the phase's index, the rim point,
the joint stop and its end, the travel that ran out, the rigid driver's contact changes).
"""

from __future__ import annotations

from spacemanip.errors import Event, travel_event
from spacemanip.model.layout import EXHAUSTED, stop_detail
from spacemanip.run.rigid_contact import rigid_event

__all__ = ["events_from_log"]


def events_from_log(
    logged: list[tuple[float, str, int]], phases: list[str], rigid_values: list | None = None
) -> list[Event]:
    """The driver's event log as :class:`Event` objects (a phase event logs the new phase's index).

    Parameters
    ----------
    logged
        The driver's events: (time in s, kind, detail).
    phases
        The phase names a phase event's detail indexes.
    rigid_values
        The rigid driver's event values (its contact and stop events read with them), or None.

    Examples
    --------
    >>> events_from_log([(0.5, "touchdown", 0), (0.503, "phase", 1)], ["approach", "push"])
    [Event(t=0.5, kind='touchdown', detail=''), Event(t=0.503, kind='phase', detail='approach → push')]
    """
    out, current = [], 0
    for i, (t, kind, detail) in enumerate(logged):
        rigid = rigid_event(t, kind, detail, rigid_values[i]) if rigid_values is not None else None
        if rigid is not None:
            out.append(rigid)
        elif kind == "phase":
            out.append(Event(t, "phase", f"{phases[current]} → {phases[detail]}"))
            current = detail
        elif kind in ("slip", "stick"):
            out.append(Event(t, kind, f"rim point {detail}"))
        elif kind in ("end stop", "end stop left"):
            out.append(Event(t, kind, stop_detail(detail // 2, bool(detail % 2))))
        elif kind == "exhausted":
            out.append(Event(t, *travel_event(EXHAUSTED[detail])))
        else:
            out.append(Event(t, kind))
    return out
