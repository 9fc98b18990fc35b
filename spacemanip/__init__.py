"""spacemanip: force control of a free-floating space manipulator (asteroid sampling).

The paper is "Force Control of a Space Manipulator"; equation numbers in the
docstrings refer to it.
"""

from spacemanip.params import Params, load_params
from spacemanip.robot import Robot

__all__ = ["Params", "Robot", "load_params"]
__version__ = "0.1.0"
