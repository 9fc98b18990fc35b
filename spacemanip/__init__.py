"""spacemanip: force control of a free-floating space manipulator (asteroid sampling).

The paper is "Force Control of a Space Manipulator"; equation numbers in the
docstrings refer to it.
"""

from spacemanip.config.params import Params, load_params
from spacemanip.config.robot import Robot
from spacemanip.config.scenario import Scenario
from spacemanip.errors import SimulationDiverged
from spacemanip.outcome.verdict import Verdict
from spacemanip.run.case import Case, prepare
from spacemanip.run.control import Command, Controller, Measurement, load_gains, paper_controller
from spacemanip.run.simulation import Result, simulate, simulate_batch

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
