"""
The force loop across a socket, with injected latency
=====================================================

The plant is served over UDP on the loopback address once per latency
(``spacemanip.hil.udp``), the Python controller closes the loop, and each run
is set beside the linear prediction from the force loop's phase margin and
crossover (``gain_design``, as ``spacemanip tune`` computes them):
PM(τ) = PM − ω_c τ, and the overshoot of a second-order loop with ζ ≈ PM/100°.

Run it with other latencies: ``.venv/bin/python examples/plot_4_latency_study.py 0 20 150``
(milliseconds, whole samples of the 1 ms sensor period).
"""

import math
import os
import sys

from spacemanip import Scenario
from spacemanip.config.gains import load_gains
from spacemanip.gain_design.loops import linear_loops, margins
from spacemanip.hil.latency import latency_study, plot_latency_study

SHORT = os.environ.get("SPACEMANIP_EXAMPLES_SHORT") == "1"
asked = [float(a) for a in sys.argv[1:] if a.replace(".", "", 1).isdigit()]
latencies_ms = asked or ([0, 200] if SHORT else [0, 1, 2, 5, 10, 50, 100, 150, 200])

scenario = Scenario.paper()
gains = load_gains()
loop = linear_loops(scenario, gains)["force"]
m = margins(loop, 2 * math.pi / scenario.push_duration, 1.0 / (10.0 * scenario.push_duration))
print(
    f"force loop at k = {scenario.surface.stiffness:g} N/m: PM {m.pm_deg:.1f}°, crossover "
    f"{m.w_gain_crossover:.2f} rad/s, delay margin {m.delay_margin_s * 1e3:.0f} ms"
)
rows = latency_study([ms / 1e3 for ms in latencies_ms], m.pm_deg, m.w_gain_crossover, scenario, gains)

# %%
# Measured beside predicted.
print("| latency | predicted PM | predicted overshoot | peak of the push | overshoot of the push | verdict |")
print("|---|---|---|---|---|---|")
for r in rows:
    pm = f"{r['predicted_pm_deg']:.0f}°" if r["predicted_stable"] else "< 0: unstable"
    over = f"{100 * r['predicted_overshoot']:.1f} %" if r["predicted_stable"] else "—"
    verdict = "PASS" if r["passed"] else "FAIL: " + ", ".join(r["failed"])
    print(
        f"| {r['latency'] * 1e3:g} ms | {pm} | {over} | {r['peak']:.3g} N | {100 * r['overshoot']:.1f} % "
        f"| {verdict} |"
    )

# %%
# The push at each latency, and the overshoot measured against predicted.
fig = plot_latency_study(rows)
