"""The hardware simulation of the paper's Section 5: the plant as plain C, stepped by a caller.

:func:`plant` is the Python face of ``spacemanip/native/sm_plant.h`` (full robot, or the simulator table
driven by a measured wrench); ``make plant`` builds the same C into a static and a shared library.
"""

from spacemanip.hil.plant import Plant, plant

__all__ = ["Plant", "plant"]
