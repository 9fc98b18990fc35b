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
# Wilson interval, the failures per verdict entry, the worst runs with their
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
