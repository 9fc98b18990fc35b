"""The force loop under injected latency, across the socket, beside the tune report's prediction.

The linear force loop (``gain_design``) crosses over at ``ω_c`` with phase margin ``PM``; a delay ``τ`` takes
``ω_c τ`` of phase, so the loop holds while ``τ`` is below the delay margin ``PM / ω_c`` and, short of it, rings
as a second-order loop of damping ``ζ ≈ PM(τ) / 100°`` would: overshoot ``exp(−π ζ / √(1 − ζ²))``.
:func:`latency_study` serves the plant over UDP once per latency and puts what it measured beside that.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

import numpy as np

from spacemanip.config.gains import Gains
from spacemanip.config.scenario import Scenario
from spacemanip.hil.udp import SilRun, run_controller, serve_plant

__all__ = ["latency_study", "plot_latency_study", "predicted", "served_run"]


def served_run(
    latency: float,
    scenario: Scenario | None = None,
    gains: Gains | None = None,
    controller: Callable[[int], object] | None = None,
    **plant,
) -> SilRun:
    """One run over the loopback address: the plant served in a thread, its controller in this one.

    Parameters
    ----------
    latency
        Injected delay, s.
    scenario, gains
        The case and its gains.
    controller
        Called with the plant's port, it plays the controller to the plant's BYE (the Python
        ``PaperController``, :func:`spacemanip.hil.udp.run_controller`, when None).
    **plant
        More of :func:`spacemanip.hil.udp.serve_plant`'s options.
    """
    box: dict = {}
    bound = threading.Event()
    port: list[int] = []

    def serve():
        try:
            box["run"] = serve_plant(
                0, scenario, gains, latency=latency, ready=lambda p: (port.append(p), bound.set()), **plant
            )
        except BaseException as exc:  # handed to the caller below
            box["error"] = exc
            bound.set()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    bound.wait()
    if "error" not in box:
        (controller or (lambda p: run_controller(p, scenario, gains)))(port[0])
    thread.join()
    if "error" in box:
        raise box["error"]
    return box["run"]


def predicted(latency: float, pm_deg: float, crossover: float) -> dict:
    """The linear prediction at ``latency``: phase margin left, damping, overshoot (None once unstable).

    Parameters
    ----------
    latency
        The delay, s.
    pm_deg, crossover
        The force loop's phase margin (degrees) and crossover (rad/s), from the tune report.
    """
    pm = pm_deg - math.degrees(crossover * latency)
    if pm <= 0:
        return {"pm_deg": pm, "zeta": None, "overshoot": None, "stable": False}
    zeta = min(pm / 100.0, 0.999)
    return {"pm_deg": pm, "zeta": zeta, "overshoot": math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), "stable": True}


def latency_study(
    latencies, pm_deg: float, crossover: float, scenario: Scenario | None = None, gains: Gains | None = None
) -> list[dict]:
    """Serve the case once per latency; a row each: measured peak, overshoot, settling, verdict, and the prediction.

    Parameters
    ----------
    latencies
        Delays to inject, s.
    pm_deg, crossover
        The force loop's phase margin (°) and crossover (rad/s) at the case's surface, as ``spacemanip tune``
        reports them (``spacemanip.gain_design.loops.margins``).
    scenario, gains
        The case (the paper's) and its gains (the scenario's own).
    """
    scenario = scenario if scenario is not None else Scenario.paper()
    gains = gains if gains is not None else scenario.gains
    rows = []
    for latency in latencies:
        run = served_run(latency, scenario, gains, sample_timeout=1.0)  # lockstep: waits, never holds
        r, m = run.result, run.result.metrics
        # The push: from touchdown for push_duration (the release and retract after it are not the force loop's).
        touchdown = r.t[np.argmax(r.contacts > 0)]
        push = (r.t >= touchdown) & (r.t <= touchdown + scenario.push_duration)
        peak = float(r.force[push, 0].max())
        rows.append(
            {
                "latency": latency,
                "run": run,
                "peak": peak,
                "overshoot": peak / scenario.desired_force - 1.0,
                "settling": m["settling_time"],
                "passed": r.verdict.passed,
                "failed": r.verdict.failed,
                "delay_margin": math.radians(pm_deg) / crossover,
                **{f"predicted_{k}": v for k, v in predicted(latency, pm_deg, crossover).items()},
            }
        )
    return rows


def plot_latency_study(rows: list[dict]):
    """The push normal to the surface at each latency, and measured against predicted overshoot.  Returns the figure.

    Parameters
    ----------
    rows
        :func:`latency_study`'s.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5), width_ratios=[1.6, 1])
    fd = rows[0]["run"].result.scenario.desired_force
    for row in rows:
        r = row["run"].result
        ax[0].plot(r.t, np.clip(r.force[:, 0], -1, 3 * fd), lw=0.9, label=f"{row['latency'] * 1e3:g} ms")
    ax[0].axhline(1.3 * fd, color="r", ls=":", lw=0.8, label="shock limit")
    ax[0].set_xlabel("time [s]")
    ax[0].set_ylabel("push normal to the surface [N] (clipped)")
    ax[0].set_title(f"served over UDP, latency injected (delay margin {rows[0]['delay_margin'] * 1e3:.0f} ms)")
    ax[0].legend(fontsize=7, ncol=2)
    ax[0].grid(alpha=0.3)
    lat = [r["latency"] * 1e3 for r in rows]
    ax[1].plot(lat, [min(100 * r["overshoot"], 99) for r in rows], "o-", label="measured during the push (capped)")
    stable = [r for r in rows if r["predicted_stable"]]
    ax[1].plot(
        [r["latency"] * 1e3 for r in stable],
        [100 * r["predicted_overshoot"] for r in stable],
        "s--",
        label="predicted from PM(τ)",
    )
    ax[1].axvline(rows[0]["delay_margin"] * 1e3, color="r", ls=":", label="delay margin")
    ax[1].set_ylim(0, 100)
    ax[1].set_xlabel("latency [ms]")
    ax[1].set_ylabel("overshoot of the push [%]")
    ax[1].legend(fontsize=8)
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    return fig
