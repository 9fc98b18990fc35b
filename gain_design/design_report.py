"""A design's outputs: the configuration (scenario and gains TOML) and the report (markdown and plots).

``report/report.md`` says what a design review asks: the certificate (the
feasible pass rate on the validation sample, its one-sided 95 %
Clopper–Pearson lower bound, the rate with every limit at 80 %), the chosen
configuration, its linear margins on the stiffness grid, the search's
best-so-far, which keys moved the pass rate, and each remaining failure with
the physical bound that explains it where one applies
(:mod:`spacemanip.gain_design.physical_limits`).  When the bound misses the
target it names the verdict entry that fails, where in the envelope, and why.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from spacemanip.config.scenario import Scenario
from spacemanip.gain_design import physical_limits
from spacemanip.gain_design.certificate import CONFIDENCE, feasible
from spacemanip.gain_design.configuration import gains_text, scenario_text, write_whole
from spacemanip.gain_design.search import DesignResult

__all__ = ["failure_reasons", "write_design", "write_impossible"]


def _certificate_line(result: DesignResult) -> str:
    c = result.certificate
    return (
        f"{c['passed']} of {c['feasible']} feasible validation draws pass ({100 * c['pass_rate']:.2f} %), one-sided "
        f"95 % Clopper-Pearson lower bound {100 * c['lower_bound']:.2f} % (target {100 * result.requirement.target:g} "
        f"%); every limit at 80 %: {100 * c['strict_pass_rate']:.2f} %"
    )


def write_configuration(result: DesignResult) -> tuple[Path, Path]:
    """``scenario.toml`` and ``gains.toml`` in the design folder, each saying the command and certificate.

    Parameters
    ----------
    result
        The design.
    """
    req = result.requirement
    dispersed = {d.key for d in req.envelope.dispersions}
    header = [
        f"Written by `{req.command or 'spacemanip design'}`",
        f"(design {req.fingerprint()}, candidate {result.best.index + 1} of {len(result.candidates)};",
        f"envelope {req.envelope_path.name}, design sample {req.design_runs} draws seed {req.seed},",
        f"validation {req.validation_runs} draws seed {req.validation_seed}).",
        f"Certificate: {_certificate_line(result)}.",
    ]
    settings = {k: _plain(v) for k, v in result.settings.items() if k not in dispersed}
    for k in req.space:
        if k.nominal:  # the nominal the envelope spreads around: written for --config, the envelope's range aside
            settings[k.key] = _plain(result.best.values[k.key])
    scenario = result.folder / "scenario.toml"
    gains = result.folder / "gains.toml"
    write_whole(
        scenario,
        scenario_text(settings, ["The scenario of a designed configuration over the paper's.", *header], gains.name),
    )
    write_whole(gains, gains_text(result.gains, ["The gains of a designed configuration.", *header]))
    return scenario, gains


def _plain(v: Any) -> Any:
    if isinstance(v, (np.floating,)):
        return float(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, tuple):
        return list(v)
    return v


def failure_reasons(result: DesignResult) -> list[str]:
    """Markdown lines: each verdict entry the validation sample's feasible draws fail, where, and its bound.

    Parameters
    ----------
    result
        The design.
    """
    rows = result.validation_rows
    sub = rows[feasible(rows)]
    failed = sub[~sub["passed"].astype(bool)]
    lines = ["## What fails, where, and why", ""]
    infeasible = int((~feasible(rows)).sum())
    lines.append(
        f"- friction across the arm's plane: {infeasible} of {len(rows)} validation draws have μ < 1.1 tan β across "
        "it; with the attitude held the ground must give N tan β along itself, so no law passes them: "
        "counted apart, outside the certificate"
    )
    settings = {
        k: v for k, v in result.settings.items() if k not in {d.key for d in result.requirement.envelope.dispersions}
    }
    scenario = Scenario.from_settings(**settings)
    s = physical_limits.stroke(scenario)
    lines.append(
        f"- stroke against recoil: the push lasts {s['push_duration']:g} s, the stroke allows "
        f"{s['longest_push']:.3g} s under the base's recoil (momentum): "
        + ("room left" if s["possible"] else "**the push cannot complete**")
    )
    if not len(failed):
        return [*lines, "", "No feasible validation draw fails.", ""]
    lines += [
        "",
        "| entry | fails | stiffness decades (N/m) | restitution | slope across (deg) | bound |",
        "|---|---|---|---|---|---|",
    ]
    for column in (c for c in failed.columns if c.startswith("verdict.")):
        sel = failed[failed[column] == False]  # noqa: E712 (NaN: not judged)
        if not len(sel):
            continue
        entry = column.removeprefix("verdict.")
        k = sel["in.surface.stiffness"].astype(float) if "in.surface.stiffness" in sel else None
        decades = (
            ", ".join(f"1e{d}: {n}" for d, n in np.floor(np.log10(k)).astype(int).value_counts().sort_index().items())
            if k is not None
            else "—"
        )
        e = sel["in.surface.restitution"].astype(float) if "in.surface.restitution" in sel else None
        rest = f"{e.min():.2f}–{e.max():.2f}" if e is not None else "—"
        across = sel["slope_across_arm_deg"].astype(float) if "slope_across_arm_deg" in sel else None
        slope = f"{across.min():.1f}–{across.max():.1f}" if across is not None else "—"
        lines.append(f"| {entry} | {len(sel)} | {decades} | {rest} | {slope} | {_bound(entry, sel, scenario)} |")
    return [*lines, ""]


def _bound(entry: str, sel: pd.DataFrame, scenario: Scenario) -> str:
    """The physical bound behind an entry's failures, or that none applies (the mechanism's and the loop's)."""
    if entry == "no_shock" and "in.surface.stiffness" in sel:
        k = float(sel["in.surface.stiffness"].max())
        v = float(sel["in.approach_speed"].max()) if "in.approach_speed" in sel else None
        im = physical_limits.impact(scenario, k, v)
        text = (
            f"touchdown at {k:.3g} N/m, {100 * im['speed']:.2g} cm/s: elastic peak v√(k m) ≈ {im['peak']:.3g} N "
            f"(m = {im['mass']:.3g} kg at the rim, pad in series) against {im['limit']:.3g} N over "
            f"{1e3 * im['half_period']:.3g} ms; measured {float(sel['peak_force'].max()):.3g} N"
        )
        if im["peak"] > im["limit"]:
            return f"**the impact**: {text}: only the pad, the hinge or a slower approach lower it"
        return f"not the impact ({text}): the push's own overshoot or a bounce, the mechanism's and the loop's"
    if entry == "no_slip" and "friction_needed_across" in sel:
        margin = (sel["in.surface.friction"].astype(float) / sel["friction_needed_across"].astype(float)).min()
        return (
            f"not friction alone: the least μ / tan β across the arm among them is {margin:.2f} (feasible: ≥ 1.1); "
            "the landing's and the push's tangential force, the mechanism's and the loop's"
        )
    if entry == "push_completed":
        s = physical_limits.stroke(scenario)
        if not s["possible"]:
            return f"**the stroke**: push {s['push_duration']:g} s, the stroke allows {s['longest_push']:.3g} s"
        return f"not the stroke at the nominal approach (it allows {s['longest_push']:.3g} s): a stop reached"
    return "no physical bound applies: the mechanism's and the loop's"


def _sensitivity(result: DesignResult) -> tuple[list[str], dict[str, float]]:
    flown = [c for c in result.candidates if c.scores is not None]
    lines = ["## Which keys moved the pass rate", ""]
    if len(flown) < 3:
        return [*lines, "Too few candidates flown to rank the keys.", ""], {}
    rate = pd.Series([c.scores["pass_rate"] for c in flown])
    effect = {}
    for k in result.requirement.space:
        x = pd.Series([c.values[k.key] for c in flown])
        if k.discrete:
            best = {str(v): rate[x == v].max() for v in k.values if (x == v).any()}
            effect[k.key] = float(max(best.values()) - min(best.values())) if len(best) > 1 else 0.0
            lines.append(
                f"- {k.key}: best pass rate per value " + ", ".join(f"{v}: {100 * r:.1f} %" for v, r in best.items())
            )
        elif x.nunique() > 1:
            rho = x.rank().corr(rate.rank())
            effect[k.key] = 0.0 if math.isnan(rho) else float(rho)
    ranked = sorted(
        ((v, k) for k, v in effect.items() if not any(s.key == k and s.discrete for s in result.requirement.space)),
        key=lambda t: -abs(t[0]),
    )
    lines += [
        "",
        "Spearman rank correlation of each continuous key with the design sample's pass rate, over the "
        f"{len(flown)} candidates flown (the strongest first):",
        "",
    ]
    lines += [f"- {k}: {v:+.2f}" for v, k in ranked]
    return [*lines, ""], effect


def _plots(result: DesignResult, folder: Path, effect: dict[str, float]) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    c = result.certificate
    fig, ax = plt.subplots(figsize=(6, 3.2))
    bars = [
        ("pass rate", c["pass_rate"], c["lower_bound"]),
        ("limits at 80 %", c["strict_pass_rate"], c["strict_lower_bound"]),
    ]
    for i, (_, rate, low) in enumerate(bars):
        ax.bar(i, 100 * rate, color="tab:blue" if i == 0 else "tab:gray")
        ax.errorbar(i, 100 * low, yerr=[[0], [100 * (rate - low)]], fmt="v", color="k", capsize=6)
    ax.axhline(
        100 * result.requirement.target, color="tab:red", ls="--", label=f"target {100 * result.requirement.target:g} %"
    )
    ax.set_xticks(range(len(bars)), [b[0] for b in bars])
    ax.set_ylabel("feasible draws passing, %")
    lows = [b[2] for b in bars]
    ax.set_ylim(max(0.0, 100 * min(lows) - 5), 100.5)
    ax.set_title(f"certificate: {c['feasible']} feasible validation draws (▼ one-sided 95 % lower bound)")
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(folder / "certificate.png", dpi=110)
    plt.close(fig)
    names.append("certificate.png")

    fig, ax = plt.subplots(figsize=(6, 3.2))
    scores = [cand.score for cand in result.candidates]
    ax.plot(range(1, len(scores) + 1), scores, ".", color="tab:gray", label="candidate")
    ax.plot(range(1, len(scores) + 1), result.best_so_far(), "-", color="tab:blue", label="best so far")
    ax.set_xlabel("candidate (evaluation)")
    ax.set_ylabel("score (feasible pass rate + 0.01 margin)")
    ax.set_ylim(max(-0.05, min(s for s in scores if s > -0.5) - 0.05) if any(s > -0.5 for s in scores) else -1.6, 1.02)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(folder / "best_so_far.png", dpi=110)
    plt.close(fig)
    names.append("best_so_far.png")

    grid = result.best.linear["grid"]
    if grid:
        fig, axes = plt.subplots(1, 2, figsize=(8, 3.2), sharex=True)
        spec = result.requirement.specs
        for e in sorted({g["restitution"] for g in grid}):
            pts = [g for g in grid if g["restitution"] == e]
            k = [g["stiffness"] for g in pts]
            for ax, what, lim in ((axes[0], "gm_db", spec.gm_db), (axes[1], "pm_deg", spec.pm_deg)):
                for loop, ls in (("force", "-"), ("attitude", "--")):
                    y = [g[loop][what] if g[loop][what] is not None else np.nan for g in pts]
                    ax.semilogx(k, y, ls, marker="o", ms=3, label=f"{loop}, e = {e:g}")
                ax.axhline(lim, color="tab:red", lw=1)
        axes[0].set_ylabel("gain margin, dB")
        axes[1].set_ylabel("phase margin, deg")
        for ax in axes:
            ax.set_xlabel("surface stiffness, N/m")
        axes[1].legend(fontsize=7)
        fig.suptitle("the chosen configuration's linear margins on the stiffness grid (red: the spec)")
        fig.tight_layout()
        fig.savefig(folder / "margins.png", dpi=110)
        plt.close(fig)
        names.append("margins.png")

    ranked = sorted(((k, v) for k, v in effect.items()), key=lambda t: -abs(t[1]))
    if ranked:
        fig, ax = plt.subplots(figsize=(6, 0.3 * len(ranked) + 1.2))
        ax.barh([k for k, _ in ranked][::-1], [v for _, v in ranked][::-1], color="tab:blue")
        ax.set_xlabel("rank correlation with the pass rate (enumerated: best-rate spread)")
        fig.tight_layout()
        fig.savefig(folder / "keys.png", dpi=110)
        plt.close(fig)
        names.append("keys.png")
    return names


def write_design(result: DesignResult) -> Path:
    """Write the configuration files and ``report/report.md`` with its plots; the report's path.

    Parameters
    ----------
    result
        The design.
    """
    scenario, gains = write_configuration(result)
    folder = result.folder / "report"
    folder.mkdir(parents=True, exist_ok=True)
    req = result.requirement
    sens, effect = _sensitivity(result)
    plots = _plots(result, folder, effect)
    verdict = "CERTIFIED" if result.certified else "NOT CERTIFIED"
    lines = [
        f"# Design {req.fingerprint()}: {verdict}",
        "",
        f"`{req.command or 'spacemanip design'}`",
        "",
        "## Certificate",
        "",
        f"- {_certificate_line(result)}",
        f"- with every limit at 80 %: lower bound {100 * result.certificate['strict_lower_bound']:.2f} %",
        f"- validation draws {result.certificate['draws']}, of which {result.certificate['infeasible']} infeasible "
        f"(μ < 1.1 tan β across the arm's plane), seed {req.validation_seed}; the design sample's seed {req.seed}",
        "",
        "![certificate](certificate.png)",
        "",
        "## The configuration",
        "",
        f"`{scenario.name}` (`--config`) and `{gains.name}` (`--gains`); candidate {result.best.index + 1} of "
        f"{len(result.candidates)}:",
        "",
        "| key | value | range |",
        "|---|---|---|",
    ]
    for k in req.space:
        v = result.best.values[k.key]
        rng = (
            ", ".join(str(x) for x in k.values)
            if k.discrete
            else f"{k.low:g} – {k.high:g}" + (" (log)" if k.log else "")
        )
        lines.append(f"| {k.key} | {v:.4g} |" if isinstance(v, float) else f"| {k.key} | {v} |")
        lines[-1] += f" {rng} |"
    lines += ["", "## Linear margins on the stiffness grid", ""]
    lin = result.best.linear
    lines.append(
        "Every grid surface meets the specs "
        f"(GM ≥ {req.specs.gm_db} dB, PM ≥ {req.specs.pm_deg}°, "
        f"delay margin ≥ {req.specs.delay_margin_samples} samples; "
        f"the worst margin is {lin['worst_ratio']:.2f} times its spec)."
        if lin["passed"]
        else "The linear margins are missed: " + "; ".join(lin["failures"])
    )
    lines += ["", "![margins](margins.png)", "", "## The search", ""]
    flown = sum(c.scores is not None for c in result.candidates)
    lines.append(
        f"{len(result.candidates)} candidates ({flown} flown over {req.design_runs} design draws, the rest missed a "
        f"linear margin), CMA-ES over {len(req.continuous)} continuous keys for each of the "
        f"{max(1, int(np.prod([len(k.values) for k in req.discrete])))} combinations of the enumerated keys; "
        f"best design-sample score {result.best.score:.4f}; this session {result.elapsed:.0f} s."
    )
    lines += ["", "![best so far](best_so_far.png)", "", *sens]
    if "keys.png" in plots:
        lines += ["![keys](keys.png)", ""]
    lines += failure_reasons(result)
    if not result.certified:
        lines += [
            "## Why the target is not met",
            "",
            f"The lower bound {100 * result.certificate['lower_bound']:.2f} % misses the target "
            f"{100 * req.target:g} %: the entries above fail, where the table says; a bound that names a physical "
            "limit is not the controller's to win, the others may be with a larger budget or a wider design space.",
            f"Even with no failure, a lower bound of {100 * req.target:g} % needs at least "
            f"{math.ceil(math.log(1 - CONFIDENCE) / math.log(req.target))} feasible validation draws "
            f"(this sample has {result.certificate['feasible']}).",
            "",
        ]
    path = folder / "report.md"
    write_whole(path, "\n".join(lines) + "\n")
    return path


def write_impossible(folder: Path, req: Any, exc: Exception) -> Path:
    """``report/report.md`` of a requirement a physical bound rules out: the entry, the bound, nothing flown.

    Parameters
    ----------
    folder
        The design folder.
    req
        The requirement.
    exc
        The :class:`~spacemanip.gain_design.search.DesignImpossible` raised (its ``entry`` and reason).
    """
    path = folder / "report" / "report.md"
    lines = [
        f"# Design {req.fingerprint()}: IMPOSSIBLE",
        "",
        f"`{req.command or 'spacemanip design'}`",
        "",
        f"- verdict entry: **{getattr(exc, 'entry', '?')}**, over the whole envelope ({req.envelope_path.name})",
        f"- why: {exc}",
        "",
        "No candidate was flown: the bound holds whatever the gains and the design space's mechanism are.",
    ]
    write_whole(path, "\n".join(lines) + "\n")
    return path
