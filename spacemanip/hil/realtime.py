"""``spacemanip hil``: the closed loop paced by the wall clock, as the paper's Section 5 runs it, with its timing.

Each sensor sample starts at its absolute deadline ``t0 + k h`` (``clock_nanosleep`` on ``CLOCK_MONOTONIC``,
in the C driver); the plant and the compiled controller then compute, and the driver records how late the
sample started and how long it computed.  The numbers are the offline run's: pacing changes when a sample is
computed, not what.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spacemanip.config.gains import Gains
from spacemanip.config.scenario import Scenario
from spacemanip.outcome.results import Result
from spacemanip.run.case import Case
from spacemanip.run.simulation import simulate

__all__ = ["Timing", "plot_against_offline", "run_realtime", "timing_of"]


@dataclass(frozen=True)
class Timing:
    """A real-time run's timing, s: lateness of each sample's start, period jitter, compute time, overruns.

    Parameters
    ----------
    period
        The nominal period.
    samples
        Samples run.
    late, jitter, compute
        (median, 99th percentile, max) of how late each sample started after its deadline, of how far each
        period between two starts is from the nominal one, and of each sample's compute time.
    overruns
        Samples that computed longer than a period (their successor started late because of it).
    """

    period: float
    samples: int
    late: tuple[float, float, float]  # median, 99th percentile, max
    jitter: tuple[float, float, float]
    compute: tuple[float, float, float]
    overruns: int

    def summary(self) -> str:
        """Lines for a terminal, in µs."""

        def three(v):
            return f"median {v[0] * 1e6:.1f}, 99th percentile {v[1] * 1e6:.1f}, max {v[2] * 1e6:.1f} µs"

        return "\n".join(
            [
                f"real time: {self.samples} samples at {1 / self.period:g} Hz",
                f"  start after deadline  {three(self.late)}",
                f"  period jitter         {three(self.jitter)}",
                f"  compute per period    {three(self.compute)}",
                f"  overruns              {self.overruns} (compute longer than the {self.period * 1e3:g} ms period)",
            ]
        )


def timing_of(result: Result) -> Timing:
    """The statistics of ``result.timing`` (a run of :func:`run_realtime`).

    Parameters
    ----------
    result
        The real-time run.
    """
    if result.timing is None:
        raise ValueError("result: not a real-time run (no timing record)")
    period = 1.0 / result.scenario.rates.force_sensor
    late, compute = result.timing["late"], result.timing["compute"]
    jitter = np.abs(np.diff(late))  # start k+1 − start k − period

    def three(v):
        v = v[np.isfinite(v)]
        return (float(np.median(v)), float(np.percentile(v, 99)), float(v.max()))

    return Timing(period, len(late), three(late), three(jitter), three(compute), int(np.sum(compute > period)))


def run_realtime(
    scenario: Scenario | Case | None = None,
    gains: Gains | None = None,
    duration: float | None = None,
    progress: bool = False,
) -> Result:
    """Run ``scenario`` with the paper's compiled controller, one sensor sample per period of wall-clock time.

    Returns :func:`spacemanip.simulate`'s result with ``timing`` set (see :func:`timing_of`).

    Parameters
    ----------
    scenario, gains, duration
        As :func:`spacemanip.simulate` takes them (the paper's case, the default gains, its duration), or a
        prepared :class:`~spacemanip.run.case.Case` alone.
    progress
        Show a progress bar.
    """
    return simulate(scenario, gains, duration=duration, progress=progress, realtime=True)


def plot_against_offline(realtime: Result, offline: Result):
    """The paper's Fig. 6 and Fig. 7 counterparts: the main body's and the end effector's positions, real time
    beside offline.  Returns the figure.

    Parameters
    ----------
    realtime, offline
        The same case run by :func:`run_realtime` and by :func:`spacemanip.simulate`.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    s = realtime.scenario
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for panel, name, fig_no, key in zip(ax, ("main body", "end effector"), (6, 7), ("base_position", "ee_position")):
        for run, label, style in ((offline, "offline", "-"), (realtime, "real time", "--")):
            p = getattr(run, key)
            panel.plot(run.t, (p - p[0]) @ s.surface.normal * 1e3, style, label=f"{label}, normal to surface")
            panel.plot(run.t, (p - p[0]) @ s.surface.fall_line * 1e3, style, label=f"{label}, along the slope")
        panel.set_title(f"Fig. {fig_no} counterpart: {name}")
        panel.set_ylabel("displacement [mm]")
        panel.legend(fontsize=7, ncol=2)
        panel.grid(alpha=0.3)
    ax[1].set_xlabel("time [s]")
    fig.tight_layout()
    return fig
