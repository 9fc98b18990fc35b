"""The run's and the campaign report's figures: the dashboard's panels are the run's own arrays and bounds, no
legend covers data, every mark is in a legend, and the report's axes carry units and go log where a quantity spans
decades."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

import spacemanip
from spacemanip.campaign import load_campaign, run_campaign
from spacemanip.campaign.report import METRICS, _pass_fail_figure, read_rows, report_figures, sensitivity
from spacemanip.outcome.verdict import ATTITUDE_LIMIT_DEG
from spacemanip.view.plots import dashboard_series, phase_spans


@pytest.fixture(scope="module")
def run():
    return spacemanip.simulate()


@pytest.fixture(scope="module")
def dashboard(run):
    fig = run.plot("dashboard")
    yield fig
    plt.close(fig)


def _line(ax, label: str):
    lines = [ln for ln in ax.lines if ln.get_label() == label]
    assert len(lines) == 1, f"{label!r} not among {[ln.get_label() for ln in ax.lines]}"
    return lines[0]


def test_the_dashboard_draws_the_run_and_its_bounds(run, dashboard):
    p = run.scenario.params
    axes = np.array(dashboard.axes).reshape(4, 2)
    np.testing.assert_array_equal(_line(axes[0, 0], "rotary joint θ1").get_ydata(), np.degrees(run.q[:, 7]))
    np.testing.assert_array_equal(_line(axes[1, 0], "linear joint d").get_ydata(), 1e3 * run.q[:, 8])
    np.testing.assert_array_equal(_line(axes[2, 0], "compliance hinge φ").get_ydata(), np.degrees(run.q[:, 9]))
    travel = [ln.get_ydata()[0] for ln in axes[1, 0].lines if ln.get_linestyle() == "--"]
    np.testing.assert_allclose(sorted(travel), 1e3 * np.asarray(p.link2.stroke))
    tau1 = _line(axes[0, 1], f"τ1 / {p.link1.torque_limit:g} N m").get_ydata()
    np.testing.assert_allclose(tau1, run.commands[:, 3] / p.link1.torque_limit)
    f2 = _line(axes[0, 1], f"f2 / {p.link2.force_limit:g} N").get_ydata()
    np.testing.assert_allclose(f2, run.commands[:, 4] / p.link2.force_limit)
    attitude = _line(axes[1, 1], "attitude error").get_ydata()
    assert attitude.max() == pytest.approx(run.metrics["max_attitude_error_deg"], rel=1e-12)
    assert _line(axes[1, 1], f"bound {ATTITUDE_LIMIT_DEG:g}°").get_ydata()[0] == ATTITUDE_LIMIT_DEG
    np.testing.assert_array_equal(_line(axes[2, 1], "normal force").get_ydata(), run.force[:, 0])
    assert [s[2] for s in phase_spans(run)] == ["approach", "push", "release", "retract"]
    assert dashboard.get_suptitle().endswith("PASS")
    assert dashboard.get_suptitle().startswith("single-hinge foot, compliant contact, paper preset: 10° slope")


def test_the_dashboards_physics_checks_hold(run):
    """Linear momentum changes by the contact's impulse only (no other external force: τ0 is a torque), to round-off;
    the contact is passive: after lift-off its net work (the energy's remainder) is not positive."""
    data = dashboard_series(run)
    assert data["momentum_residual"].max() <= 1e-9 * data["momentum_scale"]  # measured 2.8e-11 N s of 13 N s
    remainder = data["energy"]["remainder: the contact's work"]
    touchdown = np.searchsorted(run.t, run.metrics["touchdown_time"])
    assert np.abs(remainder[:touchdown]).max() <= 1e-9  # no contact, no work; the actuators' work closes the balance
    lift_off = [e.t for e in run.events if e.kind == "lift-off"]
    after = np.searchsorted(run.t, lift_off[-1] if lift_off else run.t[-1]) + 1
    # Hunt–Crossley dissipates: the contact took energy (a few mJ of the push's 0.25 J) and gave none back.
    assert remainder[after:].max() <= 1e-4
    assert remainder[-1] < 0


def _covered(fig) -> list[str]:
    """Each legend that overlaps a data point of a line of its axes (in display coordinates, after a draw)."""
    fig.canvas.draw()
    found = []
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is None:
            continue
        box = legend.get_window_extent().padded(2)
        for line in ax.lines:
            xy = line.get_transform().transform(np.column_stack([line.get_xdata(), line.get_ydata()]).astype(float))
            xy = xy[np.isfinite(xy).all(axis=1)]
            inside = (box.x0 <= xy[:, 0]) & (xy[:, 0] <= box.x1) & (box.y0 <= xy[:, 1]) & (xy[:, 1] <= box.y1)
            if inside.any():
                found.append(f"{ax.get_ylabel()!r}: legend over {line.get_label()!r}")
    return found


def test_no_legend_covers_data(run, dashboard):
    force, positions = run.plot()
    for fig in (force, positions, dashboard):
        assert _covered(fig) == []
    # The check sees a legend that does cover data: the same figure with its legend moved onto the lines.
    ax = force.axes[0]
    ax.legend(loc="upper center")
    assert _covered(force)
    plt.close(force)
    plt.close(positions)


def test_every_event_mark_is_in_the_legend(run):
    force, positions = run.plot()
    kinds = {e.kind for e in run.events} - {"phase"}
    assert kinds, "the paper's case has events to mark"
    for fig in (force, positions):
        for ax in fig.axes:
            shown = " ".join(t.get_text() for t in ax.get_legend().get_texts())
            missing = [k for k in kinds if k not in shown]
            assert missing == [], f"{ax.get_ylabel()!r}: no legend entry for the marks of {missing} ({shown!r})"
        plt.close(fig)


@pytest.fixture(scope="module")
def campaign_rows(tmp_path_factory):
    folder = tmp_path_factory.mktemp("envelope")
    run_campaign(load_campaign("paper_envelope", runs=16), folder, workers=1, progress=False)
    return read_rows(folder)


def _has_unit(label: str) -> bool:
    return label.rstrip().endswith("]") and "[" in label


def test_the_campaign_reports_plots_read_right(campaign_rows):
    """Each of the report's figures, drawn from a real campaign: no legend over a run, units on every axis, the
    stiffness (1e2–1e6 N/m, log-uniform) on a log axis wherever it is drawn."""
    df = campaign_rows
    targets = [m for m in METRICS if m in df] + ["passed"]
    figures = report_figures(df, sensitivity(df, targets))
    assert set(figures) == {"pass_fail", "histograms", "envelope"}
    for name, fig in figures.items():
        assert _covered(fig) == [], name
        for ax in fig.axes:
            assert _has_unit(ax.get_xlabel()) and _has_unit(ax.get_ylabel()), (name, ax.get_xlabel(), ax.get_ylabel())
            for label, scale in ((ax.get_xlabel(), ax.get_xscale()), (ax.get_ylabel(), ax.get_yscale())):
                if "stiffness" in label:
                    assert scale == "log", f"{name}: {label} on a {scale} axis"
        plt.close(fig)


def test_a_quantity_spanning_decades_goes_log_on_either_axis():
    rng = np.random.default_rng(1)
    df = pd.DataFrame({"e": rng.uniform(0.1, 0.9, 200), "k": 10 ** rng.uniform(2, 6, 200)})
    df["passed"] = df["e"] > 0.3
    fig = _pass_fail_figure(df, ("e", "k"), ("restitution [1]", "surface stiffness [N/m]"), "the envelope")
    assert (fig.axes[0].get_xscale(), fig.axes[0].get_yscale()) == ("linear", "log")
    plt.close(fig)
    df["k"] = rng.uniform(1e4, 5e4, 200)  # under two decades: linear
    fig = _pass_fail_figure(df, ("e", "k"), ("restitution [1]", "surface stiffness [N/m]"), "the envelope")
    assert fig.axes[0].get_yscale() == "linear"
    plt.close(fig)


def test_the_campaign_envelopes_legend_covers_no_run():
    rng = np.random.default_rng(0)
    df = pd.DataFrame({"k": 10 ** rng.uniform(2, 6, 400), "e": rng.uniform(0.1, 0.9, 400)})
    df["passed"] = df["e"] > 0.3
    fig = _pass_fail_figure(df, ("k", "e"), ("surface stiffness [N/m]", "restitution"), "the envelope")
    assert _covered(fig) == []
    passed = int(df["passed"].sum())
    assert [ln.get_label() for ln in fig.axes[0].lines] == [f"pass ({passed})", f"fail ({len(df) - passed})"]
    plt.close(fig)


def test_a_saved_run_holds_its_dashboard(run, tmp_path):
    written = run.save(tmp_path / "run")
    assert tmp_path / "run" / "dashboard.png" in written
    image = matplotlib.image.imread(tmp_path / "run" / "dashboard.png")
    assert image.shape[0] > 500 and image.shape[1] > 800
    with pytest.raises(ValueError, match="'paper' or 'dashboard'"):
        run.plot("bode")
