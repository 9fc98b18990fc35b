"""
An envelope campaign and its report
===================================

``campaigns/paper_envelope.toml`` (shipped with the package, found by its
name) draws the unknown surface: stiffness 1e2–1e6 N/m, restitution,
friction, a slope up to 20° in any direction and approach speeds of
0.5–2 cm/s.  The campaign file asks for 2,000 runs; this page runs a small
number of them so the documentation builds in a minute, so its pass rate has
a wide interval.  ``spacemanip campaign run paper_envelope`` runs them all
(about a minute on 2 cores).
"""

import os
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from spacemanip.campaign import load_campaign, run_campaign, write_report

SHORT = os.environ.get("SPACEMANIP_EXAMPLES_SHORT") == "1"
RUNS = 6 if SHORT else 120

campaign = load_campaign("paper_envelope", runs=RUNS)
folder = Path(tempfile.mkdtemp(prefix="spacemanip-envelope-"))
store = run_campaign(campaign, folder / "paper", progress=False)
runs = store.runs()
print(f"{len(runs)} runs, {int(runs['passed'].sum())} passed")

# %%
# The report (``spacemanip campaign report``): the pass rate with its 95 %
# Clopper–Pearson interval, the failures per verdict entry, the worst runs with their
# ids, the rank correlations of the inputs with the metrics.
report = write_report(folder / "paper")
print(report.read_text(encoding="utf-8"))

# %%
# The report's plots, as it wrote them.
for png in sorted(report.parent.glob("*.png")):
    fig, ax = plt.subplots(figsize=(8, 6))
    ax.imshow(plt.imread(png))
    ax.set_axis_off()
    ax.set_title(png.name)

# %%
# The same draws flown with what the envelope's study found to help
# (``campaigns/envelope_improved.toml``: a sole pad, the approach along the
# arm, no tangential force integral, a rising reference), side by side with
# the paper's configuration (``spacemanip campaign report RESULTS --against
# BASELINE``): pass rates with their intervals, failures per entry, and the
# runs that changed.
improved = load_campaign("envelope_improved", runs=RUNS)
run_campaign(improved, folder / "improved", progress=False)
side_by_side = write_report(folder / "improved", against=folder / "paper")
text = side_by_side.read_text(encoding="utf-8")
section = text[text.index("## Side by side") :]
print(section[: section.find("\n## ", 4)] if "\n## " in section[4:] else section)

# %%
# And with the flight configuration (``campaigns/envelope_flight.toml``:
# ``Scenario.flight()``, ``spacemanip simulate --preset flight``).  The three
# side by side on the same draws: the pass rate by the ground's stiffness
# (per decade) and by the slope across the arm's plane, where the arm cannot
# move the foot and the surface must hold ``N tan β`` along itself.  A draw
# whose friction is short of that (μ < 1.1 tan β) is infeasible whatever the
# controller: it is left out of these rates, as the report counts it apart.
#
# Measured on all 2,000 draws of the envelope (seed 20261214, ``spacemanip
# campaign run``, issue 25's verdict: ``no_slip`` judges the sole's sliding,
# the ground's give is a metric; the friction holding μ times the whole normal force): the paper's
# configuration passes 66.75 % of the 1,988 feasible draws [64.65, 68.79] %, the improved one 94.06 %
# [92.94, 95.02] %, and the flight configuration (the two-axis gimbal, its hinges 1 cm above the sole, soft
# and lightly damped, a 7e-4 m/N pad, the push from a 0.03 N reading) 99.30 % [98.82, 99.58] %.  Its 14
# remaining failures all slide 1.0-4.6 mm on slopes 13.6-19° across the arm's plane, at 1.11-1.42 times the
# friction the push needs there (the report lists each one).
flight = load_campaign("envelope_flight", runs=RUNS)
run_campaign(flight, folder / "flight", progress=False)
frames = {name: pd.read_parquet(folder / name / "runs.parquet") for name in ("paper", "improved", "flight")}
fig, (by_k, by_slope) = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
k_edges = np.array([1e2, 1e3, 1e4, 1e5, 1e6])
slope_edges = np.array([0.0, 5.0, 10.0, 15.0, 20.0])
width = 0.27
for j, (name, df) in enumerate(frames.items()):
    df = df[~df["infeasible"].astype(bool)]
    for ax, column, edges in (
        (by_k, "in.surface.stiffness", k_edges),
        (by_slope, "slope_across_arm_deg", slope_edges),
    ):
        bins = np.clip(np.searchsorted(edges, df[column].to_numpy(), side="right") - 1, 0, len(edges) - 2)
        rates = [100 * df["passed"][bins == b].mean() if (bins == b).any() else np.nan for b in range(len(edges) - 1)]
        ax.bar(np.arange(len(edges) - 1) + (j - 1) * width, rates, width, label=name)
by_k.set_xticks(range(4), ["1e2–1e3", "1e3–1e4", "1e4–1e5", "1e5–1e6"])
by_k.set_xlabel("ground stiffness [N/m]")
by_slope.set_xticks(range(4), ["0–5", "5–10", "10–15", "15–20"])
by_slope.set_xlabel("slope across the arm's plane [deg]")
for ax in (by_k, by_slope):
    ax.set_ylabel("feasible draws passing [%]")
    ax.set_ylim(0, 105)
by_slope.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
fig.suptitle(f"paper / improved / flight on the same {RUNS} draws")
