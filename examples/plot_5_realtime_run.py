"""
A real-time run (Section 5)
===========================

``spacemanip hil`` paces the plant and the compiled controller by the wall
clock: each sample starts at its absolute deadline (``clock_nanosleep``).  The
numbers are the offline run's bit for bit; what real time adds is its timing,
measured here on whatever machine builds this page (a shared build machine
is noisier than a lab's isolated core).  A short run: 2 s of the paper's case.
"""

import os

import numpy as np

from spacemanip import Scenario, simulate
from spacemanip.hil.realtime import plot_against_offline, run_realtime, timing_of
from spacemanip.view.plots import plot_timing

SHORT = os.environ.get("SPACEMANIP_EXAMPLES_SHORT") == "1"
duration = 0.3 if SHORT else 2.0

scenario = Scenario.paper()
realtime = run_realtime(scenario, duration=duration)
offline = simulate(scenario, duration=duration)
print(timing_of(realtime).summary())
same = all(np.array_equal(getattr(realtime, k), getattr(offline, k)) for k in ("q", "z", "force"))
print("trajectory:", "the offline run's, bit for bit" if same else "DIFFERS from the offline run")

# %%
# Lateness and compute per period.
timing_figure = plot_timing(realtime)

# %%
# The Fig. 6 and Fig. 7 counterparts: real time beside offline.
comparison_figure = plot_against_offline(realtime, offline)
