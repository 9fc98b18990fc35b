"""Robustness campaigns: seeded Monte Carlo over the unknown surface and the robot (issue: campaigns).

:func:`load_campaign` reads a campaign file (:mod:`spacemanip.campaign.design`),
:func:`run_campaign` runs it on local processes or a Dask cluster into a
results folder (:mod:`spacemanip.campaign.store`), :func:`write_report` says
what drives failure, :func:`rerun` reproduces one run with its time series
(:mod:`spacemanip.campaign.reproduce`).
"""

from spacemanip.campaign.design import MAX_RUNS, Campaign, Dispersion, load_campaign
from spacemanip.campaign.report import write_report
from spacemanip.campaign.reproduce import reproduce, rerun
from spacemanip.campaign.runner import run_campaign
from spacemanip.campaign.store import Store, saved_campaign

__all__ = [
    "MAX_RUNS",
    "Campaign",
    "Dispersion",
    "Store",
    "load_campaign",
    "reproduce",
    "rerun",
    "run_campaign",
    "saved_campaign",
    "write_report",
]
