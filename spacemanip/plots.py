"""The paper's figures for a run: Fig. 3 (push normal to the surface) and Fig. 4 (positions)."""

from __future__ import annotations

import numpy as np

__all__ = ["plot_result", "plot_timing"]


def plot_result(result, show: bool = False):
    """Return the figures ``(force, positions)`` of ``result``.

    Parameters
    ----------
    result
        A run.
    show
        Show the figures (else draw off screen).
    """
    import matplotlib

    if not show:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    s = result.scenario
    t = result.t
    fd = s.desired_force

    fig3, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True, height_ratios=[3, 1.2])
    ax[0].plot(t, result.force[:, 0], label="normal force")
    ax[0].axhline(fd, color="k", lw=0.8, ls="--", label=f"$F_d$ = {fd:g} N")
    ax[0].axhspan(0.95 * fd, 1.05 * fd, color="g", alpha=0.12, label="±5 %")
    ax[0].axhline(1.3 * fd, color="r", lw=0.8, ls=":", label="shock limit 1.3 $F_d$")
    ax[0].plot(t, result.force[:, 1], lw=0.9, label="tangential force")
    ax[0].set_ylabel("force on the surface [N]")
    ax[0].set_title(
        f"Fig. 3: reaction force normal to the surface ({np.degrees(s.surface.inclination):.0f}° slope, "
        f"k = {s.surface.stiffness:.0e} N/m, {s.contact_model})"
    )
    ax[0].legend(loc="lower right", fontsize=8)
    ax[0].grid(alpha=0.3)
    ax[1].plot(t, np.degrees(result.ee_tilt), color="C2")
    ax[1].set_ylabel("foot tilt from\nsurface [deg]")
    ax[1].set_xlabel("time [s]")
    ax[1].grid(alpha=0.3)
    fig3.tight_layout()

    fig4, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    fall, normal = s.surface.fall_line, s.surface.normal
    for panel, (name, p) in zip(ax, (("main body", result.base_position), ("end effector", result.ee_position))):
        panel.plot(t, (p - p[0]) @ normal * 1e3, label=f"{name}, normal to surface")
        panel.plot(t, (p - p[0]) @ fall * 1e3, label=f"{name}, along the slope")
        panel.set_ylabel("displacement [mm]")
        panel.legend(fontsize=8)
        panel.grid(alpha=0.3)
    ax[0].set_title("Fig. 4: positions of the main body and the end effector")
    ax[1].set_xlabel("time [s]")
    fig4.tight_layout()
    if show:
        plt.show()
    return fig3, fig4


def plot_timing(result):
    """The real-time loop's timing (``result.timing``): histograms of each sample's lateness and compute time.

    Parameters
    ----------
    result
        A run of :func:`spacemanip.hil.run_realtime`.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    period = 1.0 / result.scenario.rates.force_sensor
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for panel, key, title in zip(ax, ("late", "compute"), ("start after its deadline", "compute time per period")):
        us = result.timing[key][np.isfinite(result.timing[key])] * 1e6
        panel.hist(us, bins=100, log=True, color="C0" if key == "late" else "C1")
        panel.axvline(np.percentile(us, 99), color="k", ls=":", lw=0.8, label="99th percentile")
        if key == "compute":
            panel.axvline(period * 1e6, color="r", ls="--", lw=0.8, label=f"period {period * 1e3:g} ms")
        panel.set_xlabel(f"{title} [µs]")
        panel.set_ylabel("samples")
        panel.legend(fontsize=8)
        panel.grid(alpha=0.3)
    fig.suptitle(f"real-time loop: {len(result.t)} samples at {1 / period:g} Hz")
    fig.tight_layout()
    return fig
