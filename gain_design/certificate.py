"""The certificate of a design and the scores of its candidates, from a campaign's rows.

A configuration's claim is a probability over the envelope: the share of its
feasible draws that pass the paper's verdict.  Draws no law that holds the
attitude can pass (``μ < 1.1 tan β`` across the arm's plane,
:func:`spacemanip.metrics.across_the_arm`) are counted apart.  The certificate
is the one-sided 95 % Clopper–Pearson lower bound of that share on a
validation sample the search never saw (the randomized-algorithms practice
of Tempo, Calafiore and Dabbene: search on one sample, certify on another),
and the share again with every verdict limit at 80 % of its value.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
from scipy.stats import binomtest

from spacemanip.outcome.verdict import ATTITUDE_LIMIT_DEG, SETTLE_LIMIT, SHOCK_LIMIT, SLIP_LIMIT

__all__ = [
    "CONFIDENCE",
    "STRICT",
    "certificate",
    "clopper_pearson_lower",
    "entry_margins",
    "feasible",
    "score",
]

CONFIDENCE = 0.95
STRICT = 0.8  # every limit at 80 % of its value: the margin a reviewer asks for

#: The verdict entries with a numeric limit, what each measures (a row's column) and its limit from a row.
#: The others (touchdown, push_completed, within_travel, the rigid surface's counts) are a yes or a no or a zero
#: limit: the stricter pass keeps them as they are.
LIMITED = {
    "settles": ("settling_time", lambda rows: SETTLE_LIMIT),
    "no_shock": ("peak_force", lambda rows: SHOCK_LIMIT * rows["desired_force"].astype(float).to_numpy()),
    "no_slip": ("slip_distance", lambda rows: SLIP_LIMIT),
    "attitude_held": ("max_attitude_error_deg", lambda rows: ATTITUDE_LIMIT_DEG),
}


def clopper_pearson_lower(passed: int, n: int, confidence: float = CONFIDENCE) -> float:
    """The one-sided Clopper–Pearson lower confidence bound of a pass rate ``passed / n``.

    ``scipy.stats.binomtest(passed, n, alternative="greater").proportion_ci(confidence, method="exact")``: the
    ``p`` below which ``passed`` or more successes in ``n`` have probability ``1 - confidence``
    (``beta.ppf(1 - confidence, passed, n - passed + 1)``); 0 when nothing passed.

    Parameters
    ----------
    passed, n
        Successes and trials (``n > 0``).
    confidence
        One-sided confidence level.

    Examples
    --------
    >>> round(clopper_pearson_lower(4965, 5000), 4)  # 99.3 % seen on 5,000 draws
    0.9908
    >>> round(clopper_pearson_lower(2000, 2000), 5)  # none failed of 2,000
    0.9985
    """
    if n <= 0:
        raise ValueError(f"n: the validation sample needs at least one feasible draw, got {n}")
    ci = binomtest(int(passed), int(n), alternative="greater").proportion_ci(
        confidence_level=confidence, method="exact"
    )
    return float(ci.low)


def feasible(rows: pd.DataFrame) -> pd.Series:
    """The draws a law that holds the attitude can pass (not ``infeasible``; a run that raised counts as feasible).

    Parameters
    ----------
    rows
        A campaign's rows.
    """
    if "infeasible" not in rows:
        return pd.Series(True, index=rows.index)
    return ~rows["infeasible"].fillna(False).astype(bool)


def entry_margins(rows: pd.DataFrame, scale: float = 1.0) -> pd.DataFrame:
    """Per run and numeric verdict entry, ``1 - measured / (scale × limit)``: ≥ 0 where it holds (NaN: not judged).

    Parameters
    ----------
    rows
        A campaign's rows.
    scale
        The limits' factor (0.8: :data:`STRICT`).
    """
    out = {}
    for name, (column, limit) in LIMITED.items():
        if column not in rows:
            continue
        lim = scale * np.broadcast_to(np.asarray(limit(rows), float), (len(rows),))
        measured = rows[column].astype(float).to_numpy()
        judged = rows[f"verdict.{name}"].notna().to_numpy() if f"verdict.{name}" in rows else np.ones(len(rows), bool)
        out[name] = np.where(judged, 1.0 - measured / lim, np.nan)
    return pd.DataFrame(out, index=rows.index)


def strict_passed(rows: pd.DataFrame, scale: float = STRICT) -> pd.Series:
    """The runs that pass the verdict with every numeric limit at ``scale`` of its value."""
    m = entry_margins(rows, scale)
    holds = (m.fillna(0.0) >= 0.0).all(axis=1) if len(m.columns) else pd.Series(True, index=rows.index)
    return rows["passed"].astype(bool) & holds


def score(rows: pd.DataFrame) -> dict[str, Any]:
    """A candidate's score on the design sample: the feasible pass rate, and a margin term that ranks equal rates.

    ``score = pass rate + 0.01 × mean worst margin``, the worst margin of a run its smallest
    :func:`entry_margins` clipped to [-1, 1] (-1 for a run that raised or never pushed): the optimizer gets a
    slope where the pass rate is flat, and never trades a pass for margin (0.01 is below one draw in 100).

    Parameters
    ----------
    rows
        The candidate's campaign rows.
    """
    ok = feasible(rows)
    sub = rows[ok]
    n = len(sub)
    passed = int(sub["passed"].astype(bool).sum())
    m = entry_margins(sub)
    worst = m.min(axis=1, skipna=True) if len(m.columns) else pd.Series(0.0, index=sub.index)
    worst = worst.where(sub["failure"].fillna("").str.contains(":", regex=False) == False, -1.0)  # noqa: E712
    worst = worst.fillna(-1.0).clip(-1.0, 1.0)
    rate = passed / n if n else 0.0
    soft = float(worst.mean()) if n else -1.0
    failed_by = {}
    for c in (c for c in sub.columns if c.startswith("verdict.")):
        k = int((sub[c] == False).sum())  # noqa: E712 (NaN: not judged)
        if k:
            failed_by[c.removeprefix("verdict.")] = k
    return {
        "runs": len(rows),
        "feasible": n,
        "passed": passed,
        "pass_rate": rate,
        "mean_worst_margin": soft,
        "score": rate + 0.01 * soft,
        "failed_by": failed_by,
    }


def certificate(rows: pd.DataFrame, confidence: float = CONFIDENCE) -> dict[str, Any]:
    """The certificate of a validation sample: the feasible pass rate, its one-sided lower bound, the 80 % rate.

    Parameters
    ----------
    rows
        The validation campaign's rows.
    confidence
        The bound's one-sided confidence level.
    """
    ok = feasible(rows)
    sub = rows[ok]
    n, passed = len(sub), int(sub["passed"].astype(bool).sum())
    strict = int(strict_passed(sub).sum())
    return {
        "draws": len(rows),
        "infeasible": int((~ok).sum()),
        "feasible": n,
        "passed": passed,
        "pass_rate": passed / n if n else math.nan,
        "lower_bound": clopper_pearson_lower(passed, n, confidence) if n else 0.0,
        "confidence": confidence,
        "method": "one-sided Clopper-Pearson (scipy.stats.binomtest, alternative='greater', method='exact')",
        "strict_scale": STRICT,
        "strict_passed": strict,
        "strict_pass_rate": strict / n if n else math.nan,
        "strict_lower_bound": clopper_pearson_lower(strict, n, confidence) if n else 0.0,
    }
