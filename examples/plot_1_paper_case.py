"""
The paper's case (Section 4): Fig. 3 and Fig. 4
================================================

The default scenario is the paper's Section 4: Table 1's robot approaches a
surface inclined 10° at 1 cm/s, touches down, pushes with 3 N for 5 s,
releases and retracts.  ``simulate`` runs the compiled closed loop and judges
the run: the verdict comes first, then the metrics that matter.
"""

import os

from spacemanip import Scenario, simulate
from spacemanip.outcome.metrics import format_metrics

# A short horizon for the test suite (SPACEMANIP_EXAMPLES_SHORT=1); the full run otherwise.
SHORT = os.environ.get("SPACEMANIP_EXAMPLES_SHORT") == "1"

scenario = Scenario.paper()
result = simulate(scenario, duration=1.0 if SHORT else None)
print(result)
print(format_metrics(result.metrics, result.verdict))

# %%
# Fig. 3 (the push normal to the surface, beside its desired value) and Fig. 4
# (the main body's and the end effector's positions).
force_figure, positions_figure = result.plot()

# %%
# Changing the surface and the push
# ---------------------------------
# Any scenario key (``spacemanip keys`` lists them with their bounds) is an
# argument of ``Scenario.from_settings``: here a stiffer, steeper surface and a 5 N push.
stiff = Scenario.from_settings(
    **{"surface.stiffness": 1e5, "surface.inclination_deg": 20.0, "desired_force": 5.0, "push_duration": 4.0}
)
other = simulate(stiff, duration=1.0 if SHORT else None)
print(format_metrics(other.metrics, other.verdict))

import matplotlib.pyplot as plt  # noqa: E402

fig, ax = plt.subplots(figsize=(8, 3.5))
for run, label in ((result, "paper: 1e4 N/m, 10°, 3 N"), (other, "1e5 N/m, 20°, 5 N")):
    ax.plot(run.t, run.force[:, 0], label=label)
ax.set_xlabel("time [s]")
ax.set_ylabel("push normal to the surface [N]")
ax.legend()
ax.grid(alpha=0.3)
