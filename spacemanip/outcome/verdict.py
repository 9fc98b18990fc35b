"""The paper's verdict on a run: each entry a limit, what the run measured against it, and whether it held.

The entries (issue "The paper's closed loop"), in the order :data:`RULES` lists them: the push started on
touchdown and lasted the ``push_duration`` asked for (not ended early because a joint's travel ran out); no
joint went past its end stop by more than the stop's give; the normal force within ±5 % of F_d no later than
``SETTLE_LIMIT`` after touchdown and until the push ends; peak force ≤ ``SHOCK_LIMIT`` F_d; the sole does not
slide on the surface more than ``SLIP_LIMIT`` after touchdown (the friction model's slip: the ground's own give
under a sole that sticks to it is a metric, ``ground_give``, not a slip); the base attitude within
``ATTITUDE_LIMIT_DEG`` of its command; and, on a rigid surface, no sample pulls and no rim point enters it by
more than ``PENETRATION_LIMIT``.

A :class:`Verdict` is made once, with the run's metrics, when its :class:`~spacemanip.outcome.results.Result` is built
(:func:`judge`, from :func:`spacemanip.outcome.metrics.evaluate`); the CLI prints it, a campaign flattens it into its
rows' ``verdict.<name>`` columns, ``tune`` and the latency study read its :attr:`Verdict.failed`.  A new entry
is one more :class:`Rule` in :data:`RULES`: its name (no number in it: the limit is the entry's), its unit,
what it measures from the metrics and its limit from the scenario.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "ATTITUDE_LIMIT_DEG",
    "OVERALL",
    "PENETRATION_LIMIT",
    "RULES",
    "SETTLE_LIMIT",
    "SHOCK_LIMIT",
    "SLIP_LIMIT",
    "STAGES",
    "Entry",
    "Rule",
    "Verdict",
    "judge",
]

SETTLE_LIMIT = 2.0  # s after touchdown for the normal force to stay within the band around F_d
SHOCK_LIMIT = 1.3  # × F_d: the peak force
SLIP_LIMIT = 1e-3  # m: how far the sole may slide on the surface after touchdown
ATTITUDE_LIMIT_DEG = 0.5  # deg: the base attitude's error
PENETRATION_LIMIT = 1e-6  # m: a rigid surface's rim points stay on or above it (issue 26)
OVERALL = "overall"  # the name :meth:`Verdict.as_dict` gives the whole verdict, after its entries
#: What a run reached, which decides the entries it is judged on: ``"flight"`` (no touchdown), ``"touched"``
#: (touchdown but no push: the travel ran out at touchdown, or the controller never pushed), ``"pushed"``.
STAGES = ("flight", "touched", "pushed")


@dataclass(frozen=True)
class Entry:
    """One entry of a :class:`Verdict`.

    Parameters
    ----------
    name
        What it checks (``"no_shock"``).
    passed
        Whether the run met it.
    measured
        The run's value (None: the run never reached what it measures).
    limit
        The bound it is held to, in ``unit``.
    unit
        The unit of ``measured`` and ``limit`` ("" for a count or a ratio).
    at_least
        True when ``measured`` must reach ``limit`` (≥), False when it must stay within it (≤).
    """

    name: str
    passed: bool
    measured: float | None
    limit: float
    unit: str = ""
    at_least: bool = False

    def describe(self) -> str:
        """``measured <= limit unit``, as the CLI prints it beside PASS or FAIL (``none``: nothing measured).

        Examples
        --------
        >>> Entry("no_shock", True, 3.578, 3.9, "N").describe()
        '3.578 <= 3.9 N'
        """
        measured = "none" if self.measured is None else f"{self.measured:.4g}"
        return f"{measured} {'>=' if self.at_least else '<='} {self.limit:.4g} {self.unit}".rstrip()


@dataclass(frozen=True)
class Verdict:
    """The verdict on a run: its entries in order, :attr:`passed` when every one did.

    Parameters
    ----------
    entries
        The entries (:data:`RULES`'s order).

    Examples
    --------
    >>> v = Verdict((Entry("settles", True, 1.2, SETTLE_LIMIT, "s"), Entry("no_shock", False, 4.2, 3.9, "N")))
    >>> v.passed, v.failed, v["settles"].limit
    (False, ['no_shock'], 2.0)
    >>> v.as_dict()
    {'settles': True, 'no_shock': False, 'overall': False}
    """

    entries: tuple[Entry, ...] = ()

    @property
    def passed(self) -> bool:
        """Every entry passed (and there is one: a run never judged has not passed)."""
        return bool(self.entries) and all(e.passed for e in self.entries)

    @property
    def failed(self) -> list[str]:
        """The names of the entries that failed, in order: the one list of them (campaign rows, tune, plots)."""
        return [e.name for e in self.entries if not e.passed]

    def __getitem__(self, name: str) -> Entry:
        for e in self.entries:
            if e.name == name:
                return e
        raise KeyError(f"{name!r}: not an entry of this verdict ({', '.join(e.name for e in self.entries)})")

    def __contains__(self, name: object) -> bool:
        return any(e.name == name for e in self.entries)

    def __iter__(self) -> Iterator[Entry]:
        return iter(self.entries)

    def __len__(self) -> int:
        return len(self.entries)

    def as_dict(self) -> dict[str, bool]:
        """Each entry's name → passed, then :data:`OVERALL` → :attr:`passed` (the replay page's checks)."""
        return {**{e.name: e.passed for e in self.entries}, OVERALL: self.passed}

    def lines(self) -> list[str]:
        """The verdict for a terminal: a line an entry (PASS or FAIL, measured against its limit), ``overall`` last."""
        rows = [f"  {e.name:<40} {'PASS' if e.passed else 'FAIL'}  {e.describe()}" for e in self.entries]
        return [*rows, f"  {OVERALL:<40} {'PASS' if self.passed else 'FAIL'}"]

    def to_record(self) -> list[dict[str, Any]]:
        """The entries as plain data, as ``run.json`` keeps them under ``"verdict"``."""
        return [
            {
                "name": e.name,
                "passed": e.passed,
                "measured": e.measured,
                "limit": e.limit,
                "unit": e.unit,
                "at_least": e.at_least,
            }
            for e in self.entries
        ]

    @classmethod
    def from_record(cls, record: list[dict[str, Any]]) -> Verdict:
        """The verdict :meth:`to_record` wrote (infinities back from JSON's strings).

        Parameters
        ----------
        record
            ``run.json``'s ``"verdict"`` list.
        """

        def number(v):
            return None if v is None else float(v)

        return cls(
            tuple(
                Entry(
                    str(e["name"]),
                    bool(e["passed"]),
                    number(e["measured"]),
                    float(e["limit"]),
                    str(e["unit"]),
                    bool(e["at_least"]),
                )
                for e in record
            )
        )


def _metric(name: str) -> Callable[[Mapping[str, Any]], float | None]:
    return lambda facts: facts[name]


def _always(scenario: Any) -> bool:
    return True


@dataclass(frozen=True)
class Rule:
    """How one entry is judged: what it measures of a run, against what limit, on which runs.

    Parameters
    ----------
    name
        The entry's name.
    unit
        Its unit.
    stages
        The :data:`STAGES` of a run it judges (a run that never touched down has no settling time).
    measure
        Its measured value from the run's facts (:func:`spacemanip.outcome.metrics.evaluate`'s metrics and what it
        judged beside them).
    limit
        Its limit from the scenario and the facts.
    at_least
        ``measured >= limit`` passes (else ``measured <= limit``).
    applies
        Whether the scenario is judged on it at all (the rigid surface's entries).
    passes
        Whether it passed, from the facts, when that is not the comparison alone (the push completed: within a
        sample of its planned length, and not ended early).
    """

    name: str
    unit: str
    stages: tuple[str, ...]
    measure: Callable[[Mapping[str, Any]], float | None]
    limit: Callable[[Any, Mapping[str, Any]], float]
    at_least: bool = False
    applies: Callable[[Any], bool] = _always
    passes: Callable[[Mapping[str, Any]], bool] | None = None

    def judge(self, facts: Mapping[str, Any], scenario: Any) -> Entry:
        """This rule's entry for a run.

        Parameters
        ----------
        facts
            The run's metrics and judged facts.
        scenario
            Its scenario.
        """
        measured, limit = self.measure(facts), self.limit(scenario, facts)
        if self.passes is not None:
            passed = self.passes(facts)
        elif measured is None:
            passed = False
        else:
            passed = measured >= limit if self.at_least else measured <= limit
        return Entry(
            self.name,
            bool(passed),
            None if measured is None else float(measured),
            float(limit),
            self.unit,
            self.at_least,
        )


_AFTER_TOUCHDOWN = ("touched", "pushed")


def _rigid(scenario: Any) -> bool:
    return scenario.contact_model == "rigid"


#: The paper's verdict, in the order it is printed.  ``facts`` beside the metrics
#: (:func:`spacemanip.outcome.metrics.evaluate`):
#: ``run_end`` (s), ``pushed`` (s the push lasted), ``push_completed``, ``stop_give_share`` (the deepest any joint
#: went past its stop, as a share of that stop's give; ``100 × share ≤ 100`` rounds exactly as each depth ≤ its give).
RULES: tuple[Rule, ...] = (
    Rule("touchdown", "s", ("flight", "touched"), _metric("touchdown_time"), lambda s, f: f["run_end"]),
    Rule(
        "push_completed",
        "s",
        _AFTER_TOUCHDOWN,
        _metric("pushed"),
        lambda s, f: s.push_duration,
        at_least=True,
        passes=_metric("push_completed"),
    ),
    Rule("within_travel", "% of the give", STAGES, lambda f: 100.0 * f["stop_give_share"], lambda s, f: 100.0),
    Rule("settles", "s", ("pushed",), _metric("settling_time"), lambda s, f: SETTLE_LIMIT),
    Rule("no_shock", "N", ("pushed",), _metric("peak_force"), lambda s, f: SHOCK_LIMIT * s.desired_force),
    Rule("no_slip", "m", ("pushed",), _metric("slip_distance"), lambda s, f: SLIP_LIMIT),
    Rule("attitude_held", "deg", ("pushed",), _metric("max_attitude_error_deg"), lambda s, f: ATTITUDE_LIMIT_DEG),
    Rule("no_pull", "samples", STAGES, _metric("pulling_samples"), lambda s, f: 0.0, applies=_rigid),
    Rule("no_penetration", "m", STAGES, _metric("max_penetration"), lambda s, f: PENETRATION_LIMIT, applies=_rigid),
)


def judge(facts: Mapping[str, Any], scenario: Any, stage: str, rules: tuple[Rule, ...] = RULES) -> Verdict:
    """The verdict on a run that reached ``stage``: each rule that judges that stage and applies to its scenario.

    Parameters
    ----------
    facts
        The run's metrics and judged facts (what the rules measure).
    scenario
        Its scenario (the limits).
    stage
        One of :data:`STAGES`.
    rules
        The table (:data:`RULES`).

    Examples
    --------
    >>> from spacemanip import Scenario
    >>> v = judge({"touchdown_time": None, "run_end": 1.0, "stop_give_share": 0.0}, Scenario.paper(), "flight")
    >>> [(e.name, e.passed) for e in v], v.passed
    ([('touchdown', False), ('within_travel', True)], False)
    """
    if stage not in STAGES:
        raise ValueError(f"stage: one of {', '.join(STAGES)}, got {stage!r}")
    return Verdict(tuple(r.judge(facts, scenario) for r in rules if stage in r.stages and r.applies(scenario)))
