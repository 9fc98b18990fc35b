"""
Gain design: the force loop's Bode and Nyquist plots
=====================================================

``gain_design`` linearizes the closed loop at a pushing state of the
nonlinear run (CasADi's AD) and gives each loop as a python-control system.
The margins below are those ``spacemanip tune`` reports; the plots are drawn
by python-control over each loop's valid band (below it the push is over).
"""

import math
import os

import control as ct
import matplotlib.pyplot as plt
import numpy as np

from spacemanip import Scenario
from spacemanip.gain_design.loops import linear_loops, loop_frd, margins, valid_band

SHORT = os.environ.get("SPACEMANIP_EXAMPLES_SHORT") == "1"
stiffnesses = (1e4,) if SHORT else (1e2, 1e4, 1e6)

# %%
# The margins on three surfaces, from soft regolith to rock (the default gains).
print(f"{'k [N/m]':>9} | {'loop':>8} | {'GM [dB]':>8} | {'PM [deg]':>8} | {'crossover [rad/s]':>17}")
responses, systems = {}, {}
for k in stiffnesses:
    s = Scenario.from_settings(**{"surface.stiffness": k})
    loops = linear_loops(s)
    for name in ("force", "attitude"):
        band = valid_band(s, name)
        m = margins(loops[name], band[0])
        print(f"{k:>9.0e} | {name:>8} | {m.gm_db:>8.1f} | {m.pm_deg:>8.1f} | {m.w_gain_crossover:>17.3g}")
        if name == "force":
            frd = loop_frd(loops[name], band, 800)
            frd.sysname = f"k = {k:.0e} N/m"
            responses[k] = frd
            systems[k] = (loops[name], band)

# %%
# Bode plot of the force loop, its margins marked.
plt.figure(figsize=(8, 6))
ct.bode_plot(list(responses.values()), display_margins=True)

# %%
# Nyquist plot of the same loops over the same band, up to the Nyquist frequency
# (dashed: the negative frequencies), zoomed on −1: no encirclement.
plt.figure(figsize=(6, 6))
for k, (L, band) in systems.items():
    omega = np.logspace(np.log10(band[0]), np.log10(0.999 * math.pi / L.dt), 800)
    ct.nyquist_plot(L, omega=omega, warn_encirclements=False, warn_nyquist=False, label=f"k = {k:.0e} N/m")
ax = plt.gca()
ax.set_xlim(-2, 2)
ax.set_ylim(-2, 2)
ax.set_aspect("equal")
