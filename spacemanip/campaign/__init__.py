"""Robustness campaigns: seeded Monte Carlo over the unknown surface and the robot (issue: campaigns).

:func:`load_campaign` reads a campaign file (:mod:`spacemanip.campaign.design`),
:func:`run_campaign` runs it on local processes or a Dask cluster into a
results folder (:mod:`spacemanip.campaign.store`), :func:`write_report` says
what drives failure, :func:`rerun` reproduces one run with its time series.
"""

from spacemanip.campaign.design import Campaign, Dispersion, load_campaign
from spacemanip.campaign.report import write_report
from spacemanip.campaign.runner import run_campaign
from spacemanip.campaign.store import Store, saved_campaign

__all__ = ["Campaign", "Dispersion", "Store", "load_campaign", "rerun", "run_campaign", "write_report"]


def rerun(results, run: int, out=None):
    """Run ``run`` of the campaign in ``results`` again: the same inputs, the same numbers, its full time series.

    Parameters
    ----------
    results
        A campaign's results folder.
    run
        The run's index (its ``run`` column).
    out
        A folder to save the run in (time series, record, Fig. 3 and 4), or None.

    Examples
    --------
    >>> import tempfile
    >>> from spacemanip.campaign import load_campaign, rerun, run_campaign
    >>> folder = tempfile.mkdtemp()
    >>> store = run_campaign(load_campaign("paper_envelope", runs=2), folder, workers=1, progress=False)
    >>> again = rerun(folder, 1)
    >>> bool(again.metrics["passed"]) == bool(store.runs().set_index("run").loc[1, "passed"])
    True
    """
    result = saved_campaign(results).simulate(run)
    if out is not None:
        result.save(out)
    return result
