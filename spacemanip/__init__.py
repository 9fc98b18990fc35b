"""spacemanip: force control of a free-floating space manipulator (asteroid sampling).

The paper is "Force Control of a Space Manipulator"; equation numbers in the
docstrings refer to it.

The names below are imported when first used (PEP 562), so that importing one layer's module
(``spacemanip.model.layout``, ``spacemanip.config.schema``) loads that layer and the ones under it, not the
compiled model and CasADi that ``simulate`` needs.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__all__ = [
    "Case",
    "Command",
    "Controller",
    "Measurement",
    "Params",
    "Result",
    "Robot",
    "Scenario",
    "SimulationDiverged",
    "Verdict",
    "load_gains",
    "load_params",
    "paper_controller",
    "prepare",
    "simulate",
    "simulate_batch",
]
__version__ = "0.2.0"

#: Each public name's home.
_HOMES = {
    "Case": "spacemanip.run.case",
    "Command": "spacemanip.run.control",
    "Controller": "spacemanip.run.control",
    "Measurement": "spacemanip.run.control",
    "Params": "spacemanip.config.params",
    "Result": "spacemanip.outcome.results",
    "Robot": "spacemanip.config.robot",
    "Scenario": "spacemanip.config.scenario",
    "SimulationDiverged": "spacemanip.errors",
    "Verdict": "spacemanip.outcome.verdict",
    "load_gains": "spacemanip.run.control",
    "load_params": "spacemanip.config.params",
    "paper_controller": "spacemanip.run.control",
    "prepare": "spacemanip.run.case",
    "simulate": "spacemanip.run.simulation",
    "simulate_batch": "spacemanip.run.simulation",
}


def __getattr__(name: str):
    """A public name, imported from its home on first use."""
    if name not in _HOMES:
        raise AttributeError(f"module 'spacemanip' has no attribute {name!r}")
    value = getattr(importlib.import_module(_HOMES[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


if TYPE_CHECKING:  # what static tools and the layer test read: the same names, from the same homes
    from spacemanip.config.params import Params, load_params
    from spacemanip.config.robot import Robot
    from spacemanip.config.scenario import Scenario
    from spacemanip.errors import SimulationDiverged
    from spacemanip.outcome.results import Result
    from spacemanip.outcome.verdict import Verdict
    from spacemanip.run.case import Case, prepare
    from spacemanip.run.control import Command, Controller, Measurement, load_gains, paper_controller
    from spacemanip.run.simulation import simulate, simulate_batch
