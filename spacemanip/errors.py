"""The exceptions and the event record every layer may raise or name: this module imports nothing of the project.

A run's event kinds and failure codes are the generated model's (:data:`spacemanip.model.layout.EVENT_KINDS`,
:data:`~spacemanip.model.layout.FAILURES`); what is here is the Python side every layer shares: the error a
diverged run raises and the record of one event.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Event", "SimulationDiverged", "travel_event"]


class SimulationDiverged(RuntimeError):
    """The state left the range where the model means anything (non-finite, or absurd speeds)."""


@dataclass
class Event:
    """A discrete event of the run: touchdown, lift-off, slip, stick, phase changes, end stops, an early end.

    Parameters
    ----------
    t
        Time, s.
    kind
        What happened.
    detail
        Where or which.
    """

    t: float
    kind: str
    detail: str = ""


def travel_event(joint: str) -> tuple[str, str]:
    """The (kind, detail) of the event that ends a push early because ``joint``'s travel ran out.

    Parameters
    ----------
    joint
        ``"linear"`` or ``"rotary"``.
    """
    return ("stroke exhausted", "linear joint") if joint == "linear" else ("travel exhausted", f"{joint} joint")
