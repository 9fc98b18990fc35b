"""A run's figures: the paper's Fig. 3 (push normal to the surface) and Fig. 4 (positions), and a dashboard.

Every time axis is shaded by the controller's phase (approach, push,
release, retract) and marked at the events (touchdown, phase changes,
lift-off, end stops; slips and sticks as ticks along the top).  Legends sit
outside the axes, so they never cover data.  The dashboard puts beside each
signal the bound the verdict or the hardware holds it to (``paper.toml``):
the joints against their travel, the commands against their actuators'
limits, the attitude error against 0.5°, the normal force against its ±5 %
band and the shock limit, and two checks of the physics: the linear
momentum's residual against the contact's impulse (exact: both are
integrated by the same steps) and the energy's bookkeeping.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from spacemanip.config.robot import Robot
from spacemanip.config.scenario import describe_configuration
from spacemanip.outcome.metrics import SETTLE_BAND, attitude_error_deg
from spacemanip.outcome.verdict import ATTITUDE_LIMIT_DEG, SHOCK_LIMIT

__all__ = ["dashboard_series", "mark_phases", "phase_spans", "plot_dashboard", "plot_result", "plot_timing"]

PHASE_COLOURS = {"approach": "#4c8bf5", "push": "#2ca02c", "release": "#ff9f1c", "retract": "#9467bd"}
_MINOR_EVENTS = ("slip", "stick")  # frequent: ticks along the top, not lines across


def _pyplot(show: bool):
    import matplotlib

    if not show:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def phase_spans(result: Any) -> list[tuple[float, float, str]]:
    """``(start, end, phase)`` of each stretch of one phase, s.

    Parameters
    ----------
    result
        A run.
    """
    phase = np.asarray(result.phase).astype(str)
    t = result.t
    if len(t) == 0:
        return []
    cuts = np.flatnonzero(phase[1:] != phase[:-1]) + 1
    starts, ends = np.r_[0, cuts], np.r_[cuts, len(t) - 1]
    return [(float(t[a]), float(t[b]), str(phase[a])) for a, b in zip(starts, ends)]


def mark_phases(ax: Any, result: Any, label: bool = False) -> None:
    """Shade ``ax`` by phase and mark the events: lines for the major ones, ticks at the top for slips and sticks.

    Parameters
    ----------
    ax
        A matplotlib axes whose x axis is time, s.
    result
        A run.
    label
        Name the phases at the top of the axes.
    """
    for a, b, name in phase_spans(result):
        ax.axvspan(a, b, color=PHASE_COLOURS.get(name, "0.6"), alpha=0.08, lw=0, zorder=0)
        if label and name and b > a:
            ax.text(0.5 * (a + b), 1.0, name, transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=7)
    # One legend entry for each kind of mark, naming the events it stands for (the first mark carries it).
    ticked = list(dict.fromkeys(e.kind for e in result.events if e.kind in _MINOR_EVENTS))
    lined = list(dict.fromkeys(e.kind for e in result.events if e.kind not in _MINOR_EVENTS and e.kind != "phase"))
    tick_label, line_label = f"{' / '.join(ticked)} (ticks at the top)", f"event: {', '.join(lined)}"
    for e in result.events:
        if e.kind in _MINOR_EVENTS:
            ax.plot(
                [e.t], [0.985], marker="|", ms=5, ls="none", color="C3", transform=ax.get_xaxis_transform(),
                clip_on=False, label=tick_label,
            )
            tick_label = "_"  # matplotlib leaves a label starting with "_" out of the legend
        elif e.kind != "phase":  # a phase change is the shading's edge already
            ax.axvline(e.t, color="0.35", lw=0.6, ls=":", zorder=1, label=line_label)
            line_label = "_"


def _legend_outside(ax: Any) -> None:
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0, frameon=False)


def plot_result(result: Any, show: bool = False):
    """Return the figures ``(force, positions)`` of ``result``: the paper's Fig. 3 and Fig. 4.

    Parameters
    ----------
    result
        A run.
    show
        Show the figures (else draw off screen).
    """
    plt = _pyplot(show)
    s = result.scenario
    t = result.t
    fd = s.desired_force

    fig3, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True, height_ratios=[3, 1.2], layout="constrained")
    ax[0].plot(t, result.force[:, 0], label="normal force")
    ax[0].axhline(fd, color="k", lw=0.8, ls="--", label=f"$F_d$ = {fd:g} N")
    ax[0].axhspan((1 - SETTLE_BAND) * fd, (1 + SETTLE_BAND) * fd, color="g", alpha=0.12, label="±5 %")
    ax[0].axhline(SHOCK_LIMIT * fd, color="r", lw=0.8, ls=":", label=f"shock limit {SHOCK_LIMIT:g} $F_d$")
    ax[0].plot(t, result.force[:, 1], lw=0.9, label="tangential force")
    ax[0].set_ylabel("force on the surface [N]")
    ax[0].set_title(
        f"Fig. 3: reaction force normal to the surface ({np.degrees(s.surface.inclination):.0f}° slope, "
        f"k = {s.surface.stiffness:.0e} N/m, {s.contact_model})",
        pad=14,
    )
    ax[1].plot(t, np.degrees(result.ee_tilt), color="C2", label="foot tilt")
    ax[1].set_ylabel("foot tilt from\nsurface [deg]")
    ax[1].set_xlabel("time [s]")
    for panel, label in zip(ax, (True, False)):
        mark_phases(panel, result, label=label)
        _legend_outside(panel)
        panel.grid(alpha=0.3)

    fig4, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True, layout="constrained")
    fall, normal = s.surface.fall_line, s.surface.normal
    for panel, (name, p) in zip(ax, (("main body", result.base_position), ("end effector", result.ee_position))):
        panel.plot(t, (p - p[0]) @ normal * 1e3, label=f"{name},\nnormal to surface")
        panel.plot(t, (p - p[0]) @ fall * 1e3, label=f"{name},\nalong the slope")
        panel.set_ylabel("displacement [mm]")
        mark_phases(panel, result, label=panel is ax[0])
        _legend_outside(panel)
        panel.grid(alpha=0.3)
    ax[0].set_title("Fig. 4: positions of the main body and the end effector", pad=14)
    ax[1].set_xlabel("time [s]")
    if show:
        plt.show()
    return fig3, fig4


def dashboard_series(result: Any, robot: Any = None) -> dict[str, Any]:
    """The dashboard's signals and bounds, from the run's own arrays (SI, angles in degrees).

    Keys: ``joints`` (name → (values, (low, high), unit)), ``commands``
    (name → (values, limit, unit)), ``attitude_error_deg``,
    ``momentum_residual`` (|P − P₀ − ∫F dt|, N s) and ``energy`` (name →
    values, J: the change of the total energy, the actuators' work, the
    dampers' and stops' dissipation, and the remainder: the contact's work).

    Parameters
    ----------
    result
        A run.
    robot
        A :class:`spacemanip.Robot` with the run's parameters (made when None).
    """
    from scipy.integrate import cumulative_trapezoid

    p = result.scenario.params
    robot = robot if robot is not None else Robot(p)
    q, z, u, t = result.q, result.z, result.commands, result.t
    v = robot.variant
    iq, iz = v.q_index, v.z_index
    deg = np.degrees
    joints = {
        "rotary joint θ1": (deg(q[:, iq("theta1")]), tuple(deg(p.link1.angle_limits)), "deg"),
        "linear joint d": (q[:, iq("d")] * 1e3, tuple(1e3 * np.asarray(p.link2.stroke)), "mm"),
        "compliance hinge φ": (deg(q[:, iq("phi")]), tuple(deg(p.compliance.angle_limits)), "deg"),
    }
    if "psi" in v.coordinates:  # a gimbal's roll hinge
        joints["roll hinge ψ"] = (deg(q[:, iq("psi")]), tuple(deg(p.roll.angle_limits)), "deg")
    commands = {
        **{f"τ0 {a}": (u[:, i], p.main_body.torque_limit, "N m") for i, a in enumerate("xyz")},
        "τ1": (u[:, 3], p.link1.torque_limit, "N m"),
        "f2": (u[:, 4], p.link2.force_limit, "N"),
    }
    P, _ = robot.system_momentum(q, z)
    residual = np.linalg.norm(P - P[0] - result.contact_impulse, axis=1)
    energy = robot.total_energy(q, z)
    joint_power = u[:, 3] * z[:, iz("theta1_dot")] + u[:, 4] * z[:, iz("d_dot")]
    actuators = (u[:, :3] * z[:, v.base_rate]).sum(axis=1) + joint_power
    dampers = p.compliance.damping * z[:, iz("phi_dot")] ** 2 + robot.end_stops(q, z)[2]
    if "psi_dot" in v.velocities:
        dampers = dampers + p.roll.damping * z[:, iz("psi_dot")] ** 2
    work = cumulative_trapezoid(actuators, t, initial=0.0) if len(t) > 1 else np.zeros_like(t)
    lost = cumulative_trapezoid(dampers, t, initial=0.0) if len(t) > 1 else np.zeros_like(t)
    change = energy - energy[0]
    return {
        "joints": joints,
        "commands": commands,
        "attitude_error_deg": attitude_error_deg(result.base_attitude),
        "momentum_residual": residual,
        "momentum_scale": float(np.abs(P).max(initial=0.0)),
        "energy": {
            "total energy − its start": change,
            "actuators' work": work,
            "dissipated (hinge damper, stops)": -lost,
            "remainder: the contact's work": change - work + lost,
        },
    }


def plot_dashboard(result: Any, robot: Any = None, show: bool = False):
    """One figure of a run for a design review: each signal beside its bound, the phases shaded.

    Panels: the three joints against their travel; each command over its
    actuator's limit; the attitude error against 0.5°; the normal force
    against F_d ± 5 % and the shock limit; the linear momentum's residual;
    the energy's bookkeeping.

    Parameters
    ----------
    result
        A run.
    robot
        A :class:`spacemanip.Robot` with the run's parameters (made when None).
    show
        Show the figure (else draw off screen).
    """
    plt = _pyplot(show)
    data = dashboard_series(result, robot)
    s, t = result.scenario, result.t
    fig, axes = plt.subplots(4, 2, figsize=(15, 11), sharex=True, layout="constrained")
    verdict = "PASS" if result.verdict.passed else "FAIL"
    failed = result.verdict.failed
    because = f" ({', '.join(failed)})" if failed else ""
    fig.suptitle(
        f"{describe_configuration(s)}: {np.degrees(s.surface.inclination):.0f}° slope, "
        f"k = {s.surface.stiffness:.3g} N/m, F_d = {s.desired_force:g} N: {verdict}{because}"
    )
    for panel, (name, (values, (lo, hi), unit)) in zip(axes[:3, 0], data["joints"].items()):
        panel.plot(t, values, label=name)
        panel.axhline(lo, color="r", lw=0.8, ls="--", label="travel")
        panel.axhline(hi, color="r", lw=0.8, ls="--")
        panel.set_ylabel(f"{name} [{unit}]")
    ax = axes[0, 1]
    for name, (values, limit, unit) in data["commands"].items():
        ax.plot(t, values / limit, lw=0.9, label=f"{name} / {limit:g} {unit}")
    ax.axhline(1.0, color="r", lw=0.8, ls="--", label="actuator limit")
    ax.axhline(-1.0, color="r", lw=0.8, ls="--")
    ax.set_ylabel("command / its limit [1]")
    ax = axes[1, 1]
    ax.plot(t, data["attitude_error_deg"], label="attitude error")
    ax.axhline(ATTITUDE_LIMIT_DEG, color="r", lw=0.8, ls="--", label=f"bound {ATTITUDE_LIMIT_DEG:g}°")
    ax.set_ylabel("main body attitude\nerror [deg]")
    ax = axes[2, 1]
    fd = s.desired_force
    ax.plot(t, result.force[:, 0], label="normal force")
    ax.axhspan((1 - SETTLE_BAND) * fd, (1 + SETTLE_BAND) * fd, color="g", alpha=0.15, label="F_d ± 5 %")
    ax.axhline(SHOCK_LIMIT * fd, color="r", lw=0.8, ls=":", label=f"shock {SHOCK_LIMIT:g} F_d")
    ax.set_ylabel("force on the\nsurface [N]")
    ax = axes[3, 0]
    floor = max(1e-16 * data["momentum_scale"], 1e-300)
    ax.semilogy(t, np.maximum(data["momentum_residual"], floor), label="|P − P₀ − ∫F dt|")
    ax.set_ylabel("linear momentum\nresidual [N s]")
    ax = axes[3, 1]
    for name, values in data["energy"].items():
        ax.plot(t, values, lw=0.9, label=name)
    ax.set_ylabel("energy [J]")
    for i, panel in enumerate(axes.flat):
        mark_phases(panel, result, label=i < 2)
        _legend_outside(panel)
        panel.grid(alpha=0.3)
    for panel in axes[-1]:
        panel.set_xlabel("time [s]")
    if show:
        plt.show()
    return fig


def plot_timing(result: Any):
    """The real-time loop's timing (``result.timing``): histograms of each sample's lateness and compute time.

    Parameters
    ----------
    result
        A run of :func:`spacemanip.hil.run_realtime`.
    """
    plt = _pyplot(False)
    period = 1.0 / result.scenario.rates.force_sensor
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for panel, key, title in zip(ax, ("late", "compute"), ("start after its deadline", "compute time per period")):
        us = result.timing[key][np.isfinite(result.timing[key])] * 1e6
        panel.hist(us, bins=100, log=True, color="C0" if key == "late" else "C1")
        panel.axvline(np.percentile(us, 99), color="k", ls=":", lw=0.8, label="99th percentile")
        if key == "compute":
            panel.axvline(period * 1e6, color="r", ls="--", lw=0.8, label=f"period {period * 1e3:g} ms")
        panel.set_xlabel(f"{title} [µs]")
        panel.set_ylabel("samples [count]")
        panel.legend(fontsize=8)
        panel.grid(alpha=0.3)
    fig.suptitle(f"real-time loop: {len(result.t)} samples at {1 / period:g} Hz")
    fig.tight_layout()
    return fig
