"""The hardware simulation of the paper's Section 5: the plant outside Python, in real time, as an FMU, over UDP.

- :mod:`~spacemanip.hil.plant`: the Python face of ``spacemanip/run/native/sm_plant.h`` (full robot, or the
  simulator table driven by a measured wrench); :mod:`~spacemanip.hil.build` (``make plant``) builds the same C
  into a static and a shared library, and ``examples/paper_case`` runs the paper's case from C alone;
- :mod:`~spacemanip.hil.fmu` (``make fmu``): an FMI 2.0 co-simulation FMU of it;
- :mod:`~spacemanip.hil.realtime` (``spacemanip hil``): the closed loop paced by the wall clock, with its timing;
- :mod:`~spacemanip.hil.udp` (``spacemanip hil --plant-only`` / ``--connect``): the plant served over UDP, its
  packet format, faults and watchdog; :mod:`~spacemanip.hil.latency`: latency against the delay margin.
"""

from spacemanip.hil.plant import Plant, plant

__all__ = ["Plant", "plant"]
