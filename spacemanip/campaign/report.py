"""What a campaign says: the pass rate with its confidence interval, what fails, the worst runs, what drives it.

``write_report(results)`` writes ``report.md`` and its PNGs into
``RESULTS/report/``: the pass rate with its exact 95 % interval, failures
per verdict entry, the worst runs per metric (their ids ready for
``spacemanip campaign rerun``), the sensitivity of each failure and metric to
each dispersed input (Sobol indices by SALib for a Sobol design, Spearman
rank correlations otherwise), pass/fail over the two most influential
inputs, histograms of the metrics and the stiffness × restitution map.
``write_report(results, against=BASELINE)`` adds the two campaigns side by
side (pass rates with their intervals, failures per entry, the worst peak
force, slip and settling) and, when both drew the same inputs, the runs that
changed from pass to fail and back.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import binomtest

from spacemanip.campaign.store import read_record, saved_campaign
from spacemanip.config.schema import setting_of

__all__ = [
    "METRICS",
    "beyond_the_arm",
    "compare",
    "feasible_failures",
    "ground_give",
    "input_label",
    "pass_rate_interval",
    "pass_rate_lower_bound",
    "report_figures",
    "sensitivity",
    "spans_decades",
    "write_report",
]

#: The metrics a report looks at, each with its unit and the direction that is worse.
METRICS = {
    "peak_force": "N",
    "settling_time": "s",
    "slip_distance": "m",
    "ground_give": "m",
    "max_attitude_error_deg": "deg",
}


def pass_rate_interval(passed: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper–Pearson) two-sided interval of a pass rate ``passed / n``.

    Exact rather than Wilson's: its coverage is at least ``confidence`` whatever the true rate, which a claim
    about a rate near 100 % needs (``scipy.stats.binomtest(...).proportion_ci(method="exact")``).

    Parameters
    ----------
    passed, n
        Runs that passed and runs.
    confidence
        The interval's confidence level.
    """
    if n == 0:
        return 0.0, 1.0
    ci = binomtest(passed, n).proportion_ci(confidence_level=confidence, method="exact")
    return float(ci.low), float(ci.high)


def pass_rate_lower_bound(passed: int, n: int, confidence: float = 0.95) -> float:
    """The exact (Clopper–Pearson) one-sided lower bound of a pass rate ``passed / n``: the rate a claim "it
    passes at least this often" can be made with, at ``confidence``.

    Parameters
    ----------
    passed, n
        Runs that passed and runs.
    confidence
        The bound's confidence level.
    """
    if n == 0:
        return 0.0
    test = binomtest(passed, n, alternative="greater")
    return float(test.proportion_ci(confidence_level=confidence, method="exact").low)


def read_rows(folder: Path, runs: int | None = None) -> pd.DataFrame:
    """A results folder's ``runs.parquet``, checked: readable, one row per run, every run in ``0..runs-1``.

    Parameters
    ----------
    folder
        The results folder.
    runs
        The campaign's size (unchecked when None).
    """
    path = folder / "runs.parquet"
    if not path.is_file():
        raise ValueError(f"{path}: missing (the campaign has not finished a task: run it, or resume it)")
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # pyarrow's errors for a damaged file have no common base
        raise ValueError(
            f"{path}: damaged ({type(exc).__name__}); `campaign run` the same command merges it again"
        ) from None
    missing = [c for c in ("run", "passed", "failure") if c not in df]
    if missing:
        raise ValueError(f"{path}: has no {missing[0]} column: not a campaign's rows")
    run = df["run"]
    if run.duplicated().any():
        raise ValueError(f"{path}: run {int(run[run.duplicated()].iloc[0])} appears twice")
    if runs is not None and len(run) and not (run.min() >= 0 and run.max() < runs):
        raise ValueError(f"{path}: holds runs outside 0..{runs - 1}: not this campaign's rows")
    return df


def _retained_section(folder: Path) -> list[str]:
    """Markdown lines: the runs whose series are kept, and any that are missing (``retained.json``)."""
    path = folder / "retained.json"
    try:
        record = read_record(path)
        if not isinstance(record, dict):
            raise ValueError("not a table of runs")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, ValueError):
        return ["No retained.json: the campaign's series were not written (resume it)."]
    runs = [int(i) for i in record if str(i).isdigit()]
    missing = [i for i in runs if not (folder / "series" / f"run-{i:07d}.parquet").is_file()]
    lines = [
        f"Time series kept (`series/`, zstd, float32): {len(runs) - len(missing)} runs "
        f"(the worst by each retained metric, the first failures per verdict entry; `retained.json` says why)."
    ]
    if missing:
        shown = ", ".join(map(str, missing[:20])) + (" …" if len(missing) > 20 else "")
        lines.append(f"Missing series: runs {shown} (resume the campaign to make them again, or `campaign rerun`).")
    return lines


def _inputs(df: pd.DataFrame) -> list[str]:
    return [
        c for c in df.columns if c.startswith("in.") and pd.api.types.is_numeric_dtype(df[c]) and df[c].nunique() > 1
    ]


def sensitivity(df: pd.DataFrame, targets: list[str]) -> pd.DataFrame:
    """Spearman rank correlation of each dispersed input (rows) with each target (columns: metrics, failures).

    Parameters
    ----------
    df
        The campaign's rows.
    targets
        Columns to correlate with (booleans count as 0/1).
    """
    from scipy.stats import spearmanr

    out = pd.DataFrame(index=_inputs(df), columns=targets, dtype=float)
    for t in targets:
        y = df[t].astype(float)
        ok = np.isfinite(y)
        for x in out.index:
            if ok.sum() > 2 and y[ok].nunique() > 1:
                out.loc[x, t] = spearmanr(df.loc[ok, x], y[ok]).statistic
    return out


def write_report(results: str | Path, against: str | Path | None = None) -> Path:
    """Write ``report.md`` and its plots into ``results/report``; return the Markdown file.

    Parameters
    ----------
    results
        A campaign's results folder (after ``spacemanip campaign run``).
    against
        Another campaign's results folder (a baseline) to put side by side (:func:`compare`).

    Examples
    --------
    >>> import tempfile
    >>> from spacemanip.campaign import load_campaign, run_campaign, write_report
    >>> folder = tempfile.mkdtemp()
    >>> _ = run_campaign(load_campaign("paper_envelope", runs=3), folder, workers=1, progress=False)
    >>> report = write_report(folder)
    >>> report.name, report.read_text().splitlines()[0]
    ('report.md', '# Campaign report: 3 runs, seed 20261214')
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    folder = Path(results).absolute()
    campaign = saved_campaign(folder)  # a damaged or edited folder: a ValueError naming what
    df = read_rows(folder, campaign.runs)
    if against is not None:
        baseline = saved_campaign(against)
        read_rows(Path(against).absolute(), baseline.runs)
    out = folder / "report"
    out.mkdir(exist_ok=True)
    n, passed = len(df), int(df["passed"].sum())
    lo, hi = pass_rate_interval(passed, n)
    verdicts = [c for c in df.columns if c.startswith("verdict.")]
    lines = [
        f"# Campaign report: {n} runs, seed {campaign.seed}",
        "",
        *(
            [f"Only {n} of the campaign's {campaign.runs} runs are done: resume it for the rest.", ""]
            if n < campaign.runs
            else []
        ),
        f"**Pass rate {100 * passed / max(n, 1):.2f} %** ({passed} of {n}); 95 % Clopper–Pearson interval "
        f"[{100 * lo:.2f} %, {100 * hi:.2f} %].",
        "",
        "## Failures per verdict entry",
        "",
        "| entry | failed | of runs |",
        "|---|---|---|",
    ]
    for v in verdicts:
        failed = int((df[v] == False).sum())  # noqa: E712 (a missing entry, NaN, is not a failure of it)
        lines.append(f"| {v.removeprefix('verdict.')} | {failed} | {100 * failed / max(n, 1):.1f} % |")
    lines += ["", *beyond_the_arm(df)]
    lines += ["", *ground_give(df)]
    lines += ["", *feasible_failures(df)]
    lines += ["", *complementarity(df)]
    if against is not None:
        lines += ["", *compare(against, folder)]
    errors = df[df["failure"].str.contains(":", regex=False)]
    lines += ["", f"Runs that raised (recorded, the campaign went on): {len(errors)}.", ""]
    lines += ["## Worst runs per metric (rerun with `spacemanip campaign rerun RESULTS --run ID`)", ""]
    for metric, unit in METRICS.items():
        if metric in df:
            worst = df.loc[np.isfinite(df[metric].astype(float))].sort_values(metric, ascending=False).head(5)
            shown = ", ".join(f"{int(r.run)} ({r[metric]:.4g} {unit})" for _, r in worst.iterrows())
            lines.append(f"- {metric}: {shown}")
    targets = [m for m in METRICS if m in df] + ["passed"] + verdicts
    sens = sensitivity(df, targets)
    lines += ["", *_retained_section(folder)]
    lines += ["", "## What drives each metric and failure", ""]
    lines += _sobol_section(campaign, df)
    lines += ["Spearman rank correlation of each dispersed input with each metric and verdict entry:", ""]
    lines.append("| input | " + " | ".join(t.removeprefix("verdict.") for t in targets) + " |")
    lines.append("|---|" + "---|" * len(targets))
    for x in sens.index:
        lines.append(f"| {x.removeprefix('in.')} | " + " | ".join(f"{v:+.2f}" for v in sens.loc[x]) + " |")
    lines.append("")
    figures = report_figures(df, sens)
    for name, fig in figures.items():
        fig.savefig(out / f"{name}.png", dpi=110)
        plt.close(fig)
        lines += [f"![{FIGURE_ALT[name]}]({name}.png)", ""]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return report


def complementarity(df: pd.DataFrame) -> list[str]:
    """Whether the surface ever pulled or was entered (issue 26), counted from the rows' metrics.

    ``pulling_samples`` and ``max_penetration`` (m) are every run's
    (:func:`spacemanip.outcome.metrics.rigid_contact_checks`);
    a rigid surface is not entered by more than 1e-6 m, a compliant one is by its spring's compression.
    """
    if "pulling_samples" not in df:
        return []
    ran = df[np.isfinite(df["pulling_samples"].astype(float))]
    # The rigid runs: the verdict judges their depth (a compliant run's has no such entry).
    rigid = ran["verdict.no_penetration"].notna() if "verdict.no_penetration" in ran else ran["run"] < 0
    pulled = int((ran["pulling_samples"] > 0).sum())
    deep = int((ran.loc[rigid, "max_penetration"] > 1e-6).sum()) if rigid.any() else 0
    stopped = int(df["failure"].str.contains(":", regex=False).sum()) if "failure" in df else 0
    return [
        "## Complementarity (the surface only pushes)",
        "",
        f"- runs with a pulling sample: {pulled} of {len(ran)}",
        f"- rigid runs deeper than 1e-6 m into the surface: {deep} of {int(rigid.sum())}",
        f"- runs stopped with a reason: {stopped} of {len(df)}",
    ]


def beyond_the_arm(df: pd.DataFrame) -> list[str]:
    """Markdown lines: the draws whose slope across the arm's plane no law that holds the attitude can push on.

    With the attitude held the surface must supply ``N tan β`` along itself
    (:func:`spacemanip.outcome.metrics.across_the_arm`): a draw with ``μ < tan β``
    slides whatever the controller, and one with ``μ < 1.1 tan β`` (the
    push's dynamic peak of ``|T|/N`` above ``tan β``) is counted apart as
    infeasible.  The pass rate of the feasible rest, with its exact 95 %
    interval and one-sided lower bound, is what a controller or a mechanism can still win.

    Parameters
    ----------
    df
        The campaign's rows.
    """
    if "infeasible" not in df:
        return []
    infeasible = df["infeasible"].fillna(False).astype(bool)
    short = df["friction_short_across"] if "friction_short_across" in df else pd.Series(False, index=df.index)
    bound = infeasible & short.fillna(False).astype(bool)
    rest = df[~infeasible]
    n, failed = len(df), int((~df["passed"]).sum())
    explained = int((infeasible & ~df["passed"]).sum())
    passed_rest = int(rest["passed"].sum())
    lo, hi = pass_rate_interval(passed_rest, len(rest))
    bound_rest = pass_rate_lower_bound(passed_rest, len(rest))
    return [
        "## Failures by physics: a slope across the arm's plane",
        "",
        "The arm moves the foot only in its plane, so with the attitude held the surface must give "
        "`N tan β` along it (β the slope across the plane): the push needs μ ≥ tan β; a draw with "
        "μ < 1.1 tan β (the push's dynamic peak of |T|/N) is infeasible, counted apart.",
        "",
        f"- infeasible draws: {int(infeasible.sum())} of {n} ({100 * infeasible.sum() / max(n, 1):.1f} %): "
        f"{int(bound.sum())} below the bound μ < tan β itself; "
        f"{explained} of them fail (they are {100 * explained / max(failed, 1):.1f} % of the {failed} failures)",
        f"- **feasible draws: {100 * passed_rest / max(len(rest), 1):.2f} % pass** ({passed_rest} of {len(rest)}); "
        f"95 % Clopper–Pearson interval [{100 * lo:.2f} %, {100 * hi:.2f} %], one-sided 95 % lower bound "
        f"{100 * bound_rest:.2f} %; "
        "their failures are the controller's and the mechanism's to win",
        "",
    ]


def feasible_failures(df: pd.DataFrame) -> list[str]:
    """Markdown lines: where the feasible draws' failures lie, per verdict entry, by ground stiffness and slope across.

    Counts over decades of ``in.surface.stiffness`` and 5° bins of the slope across the arm's plane, with each
    entry's median number (settling time, slide): the two inputs the issue found to drive them (the foot on its
    edge across the arm, the weakly turned sole on soft ground).

    Parameters
    ----------
    df
        The campaign's rows.
    """
    need = ("infeasible", "slope_across_arm_deg", "in.surface.stiffness")
    if any(c not in df for c in need):
        return []
    finite = np.isfinite(df["slope_across_arm_deg"].astype(float)) & np.isfinite(
        df["in.surface.stiffness"].astype(float)
    )
    failed = df[finite & ~df["infeasible"].fillna(False).astype(bool) & ~df["passed"]]  # runs that raised: apart
    if not len(failed):
        return ["## The feasible draws' failures", "", "None.", ""]
    decade = np.floor(np.log10(failed["in.surface.stiffness"].astype(float))).astype(int)
    across = (failed["slope_across_arm_deg"].astype(float) // 5 * 5).astype(int)
    lines = ["## The feasible draws' failures, where they lie", ""]
    lines += [
        "| entry | failed | median | by stiffness decade (N/m) | by slope across the arm (deg) |",
        "|---|---|---|---|---|",
    ]
    numbers = {
        "verdict.settles": ("settling_time", 1.0, "s"),
        "verdict.no_slip": ("slip_distance", 1e3, "mm"),
    }
    for v in (c for c in failed.columns if c.startswith("verdict.")):
        sel = failed[v] == False  # noqa: E712 (NaN: not judged)
        if not sel.any():
            continue
        column, scale, unit = numbers.get(v, (None, 1.0, ""))
        median = f"{scale * failed.loc[sel, column].astype(float).median():.3g} {unit}" if column in failed else "—"
        by_k = ", ".join(f"1e{d}: {n}" for d, n in decade[sel].value_counts().sort_index().items())
        by_b = ", ".join(f"{b}–{b + 5}: {n}" for b, n in across[sel].value_counts().sort_index().items())
        lines.append(f"| {v.removeprefix('verdict.')} | {int(sel.sum())} | {median} | {by_k} | {by_b} |")
    return [*lines, "", *_each_failure(failed)]


EACH_FAILURE = 40  # feasible failures listed one by one, the least friction margin first


def _each_failure(failed: pd.DataFrame) -> list[str]:
    """Markdown lines: each feasible failure with its ground and its friction margin across the arm's plane.

    The margin is μ / tan β across: the push needs ``|T|/N`` = tan β across the plane (:func:`beyond_the_arm`), so a
    margin near 1.1 leaves the push's dynamic peak of ``|T|/N`` little room; a slide at a wide margin, or a late
    settling, is the mechanism's.
    """
    need = ("run", "in.surface.friction", "friction_needed_across", "in.surface.restitution", "slip_distance")
    if any(c not in failed for c in need):
        return []
    margin = failed["in.surface.friction"].astype(float) / failed["friction_needed_across"].astype(float)
    order = failed.assign(margin=margin).sort_values("margin")
    shown = order.head(EACH_FAILURE)
    lines = [
        "Each one, the least friction margin across the arm first"
        + (f" (the first {EACH_FAILURE} of {len(order)})" if len(order) > EACH_FAILURE else "")
        + ": μ / tan β across near 1.1 leaves the push's dynamic |T|/N little room; past it, the mechanism's.",
        "",
        "| run | failed | slide, mm | settling, s | k, N/m | e | μ | across, deg | μ / tan β across |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in shown.iterrows():
        settle = float(r.get("settling_time", math.nan))
        lines.append(
            f"| {int(r['run'])} | {r.get('failure', '')} | {1e3 * float(r['slip_distance']):.2f} | "
            f"{settle:.2f} | {float(r['in.surface.stiffness']):.3g} | {float(r['in.surface.restitution']):.2f} | "
            f"{float(r['in.surface.friction']):.2f} | {float(r['slope_across_arm_deg']):.1f} | {r['margin']:.2f} |"
        )
    return [*lines, ""]


def ground_give(df: pd.DataFrame) -> list[str]:
    """Markdown lines: the ground's elastic give under the push, measured beside ``F_d tan β / k_t``; it fails no run.

    ``ground_give`` is the foot's centre's travel along the surface from the push's
    flattest sample on (m); ``ground_give_predicted`` the tangential spring's give
    under the force across the arm's plane (:func:`spacemanip.outcome.metrics.across_the_arm`).

    Parameters
    ----------
    df
        The campaign's rows.
    """
    if "ground_give" not in df or "ground_give_predicted" not in df:
        return []
    give = df["ground_give"].astype(float)
    predicted = df["ground_give_predicted"].astype(float)
    ok = np.isfinite(give) & np.isfinite(predicted)
    if not ok.any():
        return []
    big = ok & (give > 1e-3)
    worst = give[ok].idxmax()
    return [
        "## The ground's give (a metric, not a failure)",
        "",
        f"- ground_give: median {1e3 * give[ok].median():.3g} mm, worst {1e3 * give[worst]:.3g} mm "
        f"(run {int(df.loc[worst, 'run'])}, predicted {1e3 * predicted[worst]:.3g} mm); "
        f"{int(big.sum())} of {int(ok.sum())} runs give more than 1 mm "
        f"(predicted F_d tan β / k_t > 1 mm for {int((ok & (predicted > 1e-3)).sum())})",
        "",
    ]


def compare(baseline: str | Path, results: str | Path) -> list[str]:
    """Markdown lines: two campaigns side by side, and the runs that changed when both drew the same inputs.

    Parameters
    ----------
    baseline, results
        Two campaigns' results folders: the baseline first.
    """
    folders = (Path(baseline).absolute(), Path(results).absolute())
    frames = [read_rows(f) for f in folders]
    names = [f.name for f in folders]

    def worst(df: pd.DataFrame, column: str) -> str:
        if column not in df:
            return "—"
        values = df[column].astype(float)
        values = values[np.isfinite(values)]
        return f"{values.max():.4g} (run {int(df.loc[values.idxmax(), 'run'])})" if len(values) else "—"

    lines = [
        f"## Side by side: {names[0]} (baseline) and {names[1]}",
        "",
        f"| | {names[0]} | {names[1]} |",
        "|---|---|---|",
    ]
    row = []
    for df in frames:
        n, passed = len(df), int(df["passed"].sum())
        lo, hi = pass_rate_interval(passed, n)
        row.append(f"{100 * passed / max(n, 1):.2f} % of {n} [{100 * lo:.2f}, {100 * hi:.2f}] %")
    lines.append(f"| pass rate [95 % Clopper–Pearson] | {row[0]} | {row[1]} |")
    for column, label in (
        ("peak_force", "worst peak force, N"),
        ("slip_distance", "worst slip, m"),
        ("ground_give", "worst ground give, m"),
        ("settling_time", "worst settling, s"),
    ):
        lines.append(f"| {label} | {worst(frames[0], column)} | {worst(frames[1], column)} |")
    verdicts = sorted({c for df in frames for c in df.columns if c.startswith("verdict.")})
    for v in verdicts:
        cells = [f"{int((df[v] == False).sum())}" if v in df else "—" for df in frames]  # noqa: E712
        lines.append(f"| failed {v.removeprefix('verdict.')} | {cells[0]} | {cells[1]} |")
    inputs = [c for c in frames[0].columns if c.startswith("in.")]
    both = frames[0].merge(frames[1], on="run", suffixes=("_a", "_b"))
    same = (
        bool(len(both))
        and set(inputs) == {c for c in frames[1].columns if c.startswith("in.")}
        and all(np.array_equal(both[f"{c}_a"].to_numpy(), both[f"{c}_b"].to_numpy()) for c in inputs)
    )
    lines.append("")
    if same:
        fixed = both.loc[~both["passed_a"] & both["passed_b"], "run"].astype(int).tolist()
        broke = both.loc[both["passed_a"] & ~both["passed_b"], "run"].astype(int).tolist()
        lines += [
            f"Both drew the same inputs for {len(both)} runs (same seed and dispersions): "
            f"{len(fixed)} failed in the baseline and pass here, {len(broke)} passed there and fail here.",
            "",
            f"- fixed: {', '.join(map(str, fixed[:20]))}{' …' if len(fixed) > 20 else ''}",
            f"- broken: {', '.join(map(str, broke[:20]))}{' …' if len(broke) > 20 else ''}",
        ]
    else:
        lines.append("The two drew different inputs (seed, size or dispersions differ): compared as populations only.")
    return [*lines, ""]


#: The report's figures, in the order the report shows them, with the text that stands for each.
FIGURE_ALT = {"pass_fail": "pass/fail", "histograms": "histograms", "envelope": "envelope"}


def spans_decades(values: pd.Series | np.ndarray) -> bool:
    """Whether ``values`` are positive and span two decades or more (so a plot of them takes a log axis).

    Parameters
    ----------
    values
        The numbers (NaN and infinities ignored).

    Examples
    --------
    >>> spans_decades([1e2, 3e4, 1e6]), spans_decades([1e4, 5e4]), spans_decades([0.0, 1.0, 500.0])
    (True, False, False)
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return bool(v.size > 1 and v.min() > 0 and v.max() >= 100 * v.min())


def input_label(column: str) -> str:
    """The axis label of an input column: its key and its unit (``in.surface.stiffness`` → ``... [N/m]``).

    A key with no unit (a ratio such as the restitution) is labelled ``[1]``; a vector's entry keeps its
    index (``main_body.inertia[0] [kg m²]``).

    Parameters
    ----------
    column
        A row's input column, ``in.`` and the dispersed key (and ``[j]`` for a vector's entry).

    Raises
    ------
    ValueError
        The key is no key of the packaged files.

    Examples
    --------
    >>> input_label("in.surface.stiffness"), input_label("in.surface.restitution")
    ('surface.stiffness [N/m]', 'surface.restitution [1]')
    """
    key = column.removeprefix("in.")
    try:
        unit = setting_of(key.partition("[")[0]).unit
    except KeyError:
        raise ValueError(f"{column}: not a key of the packaged files, so its unit is unknown") from None
    return f"{key} [{unit or '1'}]"


def report_figures(df: pd.DataFrame, sens: pd.DataFrame):
    """The report's figures (matplotlib), by name: ``pass_fail``, ``histograms``, ``envelope`` where the rows allow.

    ``pass_fail`` shows the runs over the two inputs that rank highest for ``passed`` in ``sens``
    (:func:`sensitivity`), ``envelope`` over the surface's stiffness and restitution.  Every quantity that
    spans decades (:func:`spans_decades`: the stiffness, drawn log-uniformly over four) is on a log axis, and
    every axis label carries its unit.

    Parameters
    ----------
    df
        The campaign's rows (:func:`read_rows`).
    sens
        The rank correlations of the inputs with the targets, ``passed`` among them (:func:`sensitivity`).
    """
    import matplotlib.pyplot as plt

    figures = {}
    if len(sens.index):
        top = sens["passed"].abs().sort_values(ascending=False).index[:2]
        if len(top) == 2:
            title = "pass / fail over the two most influential inputs"
            figures["pass_fail"] = _pass_fail_figure(df, top, (input_label(top[0]), input_label(top[1])), title)
    # No legends: one histogram a panel, named by its x label.
    fig, axes = plt.subplots(2, 2, figsize=(9, 7), layout="constrained")
    for ax, metric in zip(axes.flat, ("peak_force", "settling_time", "slip_distance", "max_attitude_error_deg")):
        label = f"{metric} [{METRICS[metric]}]"
        if metric in df:
            values = df[metric].astype(float)
            values = values[np.isfinite(values)]
            if spans_decades(values):
                ax.hist(values, bins=np.geomspace(values.min(), values.max(), 41))
                ax.set_xscale("log")
            else:
                ax.hist(values, bins=40)
        else:
            ax.text(0.5, 0.5, "not recorded", transform=ax.transAxes, ha="center", va="center")
        ax.set_xlabel(label)
        ax.set_ylabel("runs [count]")
    figures["histograms"] = fig
    k, e = "in.surface.stiffness", "in.surface.restitution"
    if k in df and e in df:
        title = "the envelope: stiffness × restitution"
        figures["envelope"] = _pass_fail_figure(df, (k, e), (input_label(k), input_label(e)), title)
    return figures


def _pass_fail_figure(df: pd.DataFrame, columns, labels, title: str):
    """Runs that passed and failed over two inputs, each on a log axis where it spans decades."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5), layout="constrained")
    for ok, style in ((True, "g."), (False, "rx")):
        sel = df["passed"] == ok
        name = f"{'pass' if ok else 'fail'} ({int(sel.sum())})"
        ax.plot(df.loc[sel, columns[0]], df.loc[sel, columns[1]], style, label=name)
    if spans_decades(df[columns[0]]):
        ax.set_xscale("log")
    if spans_decades(df[columns[1]]):
        ax.set_yscale("log")
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    # Outside the axes: a legend inside covers points wherever the envelope puts them.
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)
    ax.set_title(title)
    return fig


def _sobol_section(campaign, df: pd.DataFrame) -> list[str]:
    if campaign.design != "sobol":
        return []
    from SALib.analyze import sobol  # the [campaign] extra, needed by a Sobol design's report only

    problem = campaign.problem()
    rows = len(campaign.sobol_table())
    lines = ["First-order and total Sobol indices (SALib, Saltelli design):", ""]
    lines.append("| input | target | S1 | ST |")
    lines.append("|---|---|---|---|")
    for target in ("passed", "peak_force"):
        y = df.sort_values("run")[target].astype(float).to_numpy()[:rows]
        if len(y) < rows or not np.all(np.isfinite(y)) or np.ptp(y) == 0:
            continue
        s = sobol.analyze(problem, y, calc_second_order=False, seed=campaign.seed % 2**32)
        for name, s1, st in zip(problem["names"], s["S1"], s["ST"]):
            lines.append(f"| {name} | {target} | {s1:+.3f} | {st:.3f} |")
    return [*lines, ""]
