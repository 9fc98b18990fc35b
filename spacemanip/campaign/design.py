"""A campaign file: the base scenario, the gains, the size, the seed and a dispersion per dotted key.

.. code-block:: toml

    [campaign]
    runs = 2000
    seed = 20261214
    design = "random"            # or "sobol": a Saltelli design (SALib), uniform and log-uniform keys only
    retain_worst = 5             # the time series kept: the 5 worst runs by each retain_metric
    retain_metric = ["peak_force", "settling_time"]   # (default: RETAIN_METRICS, the report's five)
    retain_failures = 3          # and the first 3 runs (lowest index) that fail each verdict entry

    # extends = "paper_envelope.toml"   # a campaign file beside this one: its keys, base and dispersions,
    #                                     # this file's own on top (one level)

    [base]                       # dotted overrides, as `spacemanip simulate --set` takes them
    "surface.inclination_deg" = 10.0

    [dispersions]
    "surface.stiffness" = { dist = "loguniform", low = 1e2, high = 1e6 }
    "surface.restitution" = { dist = "uniform", low = 0.1, high = 0.9 }
    "main_body.mass" = { dist = "normal", mean = 328.0, std = 10.0 }   # redrawn where the key refuses it
    "contact_model" = { dist = "choice", values = ["compliant"] }
    "desired_force" = { dist = "fixed", value = 3.0 }

Run *i*'s inputs are a pure function of (seed, *i*): its generator is
``numpy.random.SeedSequence(seed).spawn(runs)[i]`` (a Sobol design is one
deterministic table), whatever the number or order of the workers.

A file is checked whole before anything is written: every key and table,
every dispersion's arguments (finite numbers, ``low <= high``), one draw of
each against its key, and the base scenario and run 0's, the extreme
values of each dispersion included, through :func:`spacemanip.run.case.check_run`
(the duration and memory ``simulate`` would refuse).

Longer than most modules: it is the one home of what a campaign file may
say and of every check of it, so that nothing is refused after its results
folder exists.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

import spacemanip.config.schema as schema
from spacemanip.campaign.shipped import campaign_path
from spacemanip.config.gains import Gains, gains_from_toml_dict, load_gains
from spacemanip.config.robot import Robot
from spacemanip.config.scenario import SCENARIO_FILES, Scenario, refusal
from spacemanip.config.toml_reader import read_toml
from spacemanip.run.case import check_run

__all__ = ["Campaign", "Dispersion", "load_campaign"]

DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "loguniform": ("low", "high"),
    "normal": ("mean", "std"),
    "choice": ("values",),
    "fixed": ("value",),
}
CAMPAIGN_KEYS = {
    "runs",
    "seed",
    "design",
    "gains",
    "duration",
    "retain_worst",
    "retain_metric",
    "retain_failures",
    "name",
}
REDRAWS = 100  # a truncated normal draw that the key refuses this many times in a row is an error
#: The most runs a campaign may ask for: its rows (about 1 KB each in memory, 70 columns) stay under ~1 GB for the
#: report, its chunk files under 4,000; a larger study is several campaigns with their own seeds.
MAX_RUNS = 1_000_000
MAX_SEED = 2**63 - 1
#: Metrics a campaign can keep the worst runs' time series by (numbers in every finished run's metrics; larger is
#: worse).  The default ``retain_metric`` is the first five, the ones the report ranks.
RETAIN_METRICS = (
    "peak_force",
    "settling_time",
    "slip_distance",
    "ground_give",
    "max_attitude_error_deg",
    "overshoot",
    "steady_error",
    "force_rms_error_after_settling",
    "base_drift",
    "base_velocity_change",
    "saturation_time",
    "max_attitude_error_after_touchdown_deg",
)
DEFAULT_RETAIN_WORST = 5
DEFAULT_RETAIN_FAILURES = 3


@dataclass(frozen=True)
class Dispersion:
    """How one dotted key varies from run to run.

    Parameters
    ----------
    key
        A dotted key of :meth:`spacemanip.Scenario.from_settings` (a scenario or robot setting).
    dist
        ``uniform``, ``loguniform``, ``normal``, ``choice`` or ``fixed``.
    args
        Its arguments (``low``/``high``, ``mean``/``std`` with optional ``low``/``high``, ``values``, ``value``);
        numbers, or lists for a vector key (one entry per component).
    """

    key: str
    dist: str
    args: dict[str, Any]

    def draw(self, rng: np.random.Generator) -> Any:
        """One value for this run (before the key's own check)."""
        a = self.args
        if self.dist == "fixed":
            return a["value"]
        if self.dist == "choice":
            return a["values"][int(rng.integers(len(a["values"])))]
        if self.dist == "uniform":
            return _shaped(rng.uniform(np.asarray(a["low"], float), np.asarray(a["high"], float)))
        if self.dist == "loguniform":
            lo, hi = np.log(np.asarray(a["low"], float)), np.log(np.asarray(a["high"], float))
            return _shaped(np.exp(rng.uniform(lo, hi)))
        return _shaped(rng.normal(np.asarray(a["mean"], float), np.asarray(a["std"], float)))

    def within(self, value: Any) -> bool:
        """Whether a normal draw lies inside its own ``low``/``high`` (when given)."""
        v = np.asarray(value, float)
        return bool(np.all(v >= self.args.get("low", -np.inf)) and np.all(v <= self.args.get("high", np.inf)))

    def from_unit(self, u: np.ndarray) -> Any:
        """The value at ``u`` ∈ [0, 1) of the design's unit cube (uniform and log-uniform only)."""
        lo, hi = np.asarray(self.args["low"], float), np.asarray(self.args["high"], float)
        if self.dist == "loguniform":
            return _shaped(np.exp(np.log(lo) + u * (np.log(hi) - np.log(lo))))
        return _shaped(lo + u * (hi - lo))

    @property
    def width(self) -> int:
        """Components of the key (1 for a scalar)."""
        for name in ("low", "mean", "value"):
            if name in self.args and isinstance(self.args[name], list):
                return len(self.args[name])
        return 1


def _shaped(v: np.ndarray) -> Any:
    return float(v) if np.ndim(v) == 0 else [float(x) for x in v]


@dataclass(frozen=True)
class Campaign:
    """A campaign: what varies, how many runs, from which seed.

    Parameters
    ----------
    text
        The campaign file as written (kept with the results).
    extends
        The file it extends (``campaign.extends``): its name and text, kept beside it; or None.
    base
        Dotted overrides every run shares.
    dispersions
        One per varied key, sorted by key (the order the draws are made in).
    runs, seed
        The size and the seed.
    design
        ``"random"`` or ``"sobol"``.
    gains
        A gains file, or None for ``data/gains.toml``.
    duration
        Simulated time per run (the scenario's own when None), s.
    retain_worst, retain_metric, retain_failures
        Time series kept: the ``retain_worst`` worst runs by each metric of ``retain_metric``, and the first
        ``retain_failures`` runs (by index) that fail each verdict entry.
    gains_text
        The gains file's content (None for ``data/gains.toml``): what the runs use, wherever they run.
    gains_name
        The gains file's name as the campaign file names it (what each row records beside the gains' hash, also
        when the runs read the results folder's copy of it).
    """

    text: str
    base: dict[str, Any]
    dispersions: tuple[Dispersion, ...]
    runs: int
    seed: int
    design: str = "random"
    gains: str | None = None
    duration: float | None = None
    retain_worst: int = DEFAULT_RETAIN_WORST
    retain_metric: tuple[str, ...] = RETAIN_METRICS[:5]
    extends: tuple[str, str] | None = None
    retain_failures: int = DEFAULT_RETAIN_FAILURES
    gains_text: str | None = None
    gains_name: str | None = None

    def load_gains(self) -> Gains:
        """The campaign's gains from :attr:`gains_text`, not from a path."""
        if self.gains_text is None:
            return load_gains()
        return gains_from_toml_dict(tomllib.loads(self.gains_text)).from_file(self.gains_name or self.gains)

    def inputs(self, i: int) -> dict[str, Any]:
        """Run ``i``'s dispersed inputs (dotted key → value): a pure function of (seed, i)."""
        if not 0 <= i < self.runs:
            raise ValueError(f"--run: must be in 0..{self.runs - 1}, got {i}")
        if self.design == "sobol":
            row, out = self.sobol_table()[i], {}
            col = 0
            for d in self.dispersions:
                out[d.key] = d.from_unit(row[col : col + d.width] if d.width > 1 else row[col])
                col += d.width
            return out
        rng = np.random.default_rng(self._stream(i))
        out = {}
        for d in self.dispersions:
            value = d.draw(rng)
            if d.dist == "normal":  # truncated: redrawn outside its low/high and what the key accepts
                for _ in range(REDRAWS):
                    if d.within(value) and refusal({**self.base, d.key: value}) is None:
                        break
                    value = d.draw(rng)
                else:
                    raise ValueError(f"{d.key}: {REDRAWS} draws in a row outside the key's valid range")
            out[d.key] = value
        return out

    def scenario(self, i: int, inputs: dict[str, Any] | None = None) -> Scenario:
        """Run ``i``'s scenario; its sensor noise is seeded by the run's own seed (unless the file sets it).

        ``inputs``: :meth:`inputs` of ``i`` when the caller has them already (drawn when None).
        """
        noise = {"sensor.noise_seed": self.run_seed(i) % 2**63}
        return Scenario.from_settings(**{**noise, **self.base, **(self.inputs(i) if inputs is None else inputs)})

    def run_seed(self, i: int) -> int:
        """A 64-bit integer naming run ``i``'s random stream (recorded with its row)."""
        return int(self._stream(i).generate_state(1, np.uint64)[0])

    def _stream(self, i: int) -> np.random.SeedSequence:
        """``SeedSequence(seed).spawn(runs)[i]``, made directly: the same stream, at no cost in ``runs``."""
        return np.random.SeedSequence(self.seed, spawn_key=(i,))

    def problem(self) -> dict[str, Any]:
        """The SALib problem of a Sobol design: one variable per scalar component, on the unit cube."""
        names = []
        for d in self.dispersions:
            names += [d.key] if d.width == 1 else [f"{d.key}[{j}]" for j in range(d.width)]
        return {"num_vars": len(names), "names": names, "bounds": [[0.0, 1.0]] * len(names)}

    def sobol_table(self) -> np.ndarray:
        """Saltelli's design of a Sobol campaign: one row of the dispersed keys' unit values per run (made once)."""
        table = getattr(self, "_table", None)
        if table is None:
            from SALib.sample import sobol as saltelli

            problem = self.problem()
            base = self.runs // (problem["num_vars"] + 2)
            table = saltelli.sample(problem, base, calc_second_order=False, seed=self.seed % 2**32)
            object.__setattr__(self, "_table", table)
        return table


def load_campaign(
    path: str | Path, runs: int | None = None, seed: int | None = None, gains: str | Path | None = None
) -> Campaign:
    """Read and check a campaign file whole; ``runs`` and ``seed`` override the file's.

    Every key, distribution and range is checked before any run (module
    docstring): an unknown key, an unknown distribution, a bound that is not a
    finite number, crossed bounds, a draw or a range the key refuses
    (restitution above 1, a fraction on a whole-number key), a run that
    ``simulate`` would refuse for its duration or memory: a ``ValueError``
    naming the key and the bound.

    Parameters
    ----------
    path
        The campaign's TOML file, or the name of a packaged one (:func:`campaign_path`).
    runs, seed
        Overrides of the file's ``[campaign]`` values.
    gains
        A gains file in place of the file's ``campaign.gains`` (a results folder keeps its own copy).

    Examples
    --------
    >>> c = load_campaign("paper_envelope", runs=10)  # a shipped campaign, by name
    >>> c.runs, [d.key for d in c.dispersions][:2]
    (10, ['approach_speed', 'surface.azimuth_deg'])
    """
    path = campaign_path(path).absolute()  # a relative folder and its absolute path name the same files
    raw = _sections(path)
    text = path.read_text(encoding="utf-8")
    head = dict(raw.get("campaign", {}))
    extends = head.pop("extends", None)
    extended = None
    if extends is not None:
        # A bare name: the results folder keeps the file under it, beside its own campaign.toml and gains.toml.
        if not isinstance(extends, str) or Path(extends).name != extends or extends in ("campaign.toml", "gains.toml"):
            raise ValueError(
                f"campaign.extends: expected the name of another campaign file beside this one, got {extends!r}"
            )
        parent = _sections(path.parent / extends)
        if "extends" in parent.get("campaign", {}):
            raise ValueError(f"campaign.extends: {extends} extends another file; one level only")
        extended = (extends, (path.parent / extends).read_text(encoding="utf-8"))
        head = {**parent.get("campaign", {}), **head}
        for section in ("base", "dispersions"):
            raw[section] = {**parent.get(section, {}), **raw.get(section, {})}
    if runs is not None:
        head["runs"] = runs
    if seed is not None:
        head["seed"] = seed
    n = _whole("campaign.runs", head.get("runs", 100), 1, MAX_RUNS)
    s = _whole("campaign.seed", head.get("seed", 0), 0, MAX_SEED)
    design = head.get("design", "random")
    if design not in ("random", "sobol"):
        raise ValueError(f"campaign.design: must be 'random' or 'sobol', got {design!r}")
    name = head.get("name")
    if name is not None and not isinstance(name, str):
        raise ValueError(f"campaign.name: expected a string, got {name!r}")
    base = dict(raw.get("base", {}))
    _scenario_of(base, "base")  # the base alone must be a valid scenario
    dispersions = []
    for key, spec in sorted(raw.get("dispersions", {}).items()):
        dispersions.append(_dispersion(key, spec, base))
    if design == "sobol":
        try:  # the [campaign] extra, refused here before a folder is made rather than at the first run
            import SALib  # noqa: F401
        except ModuleNotFoundError:
            msg = "campaign.design: a Sobol design needs SALib: pip install 'spacemanip[campaign]'"
            raise ModuleNotFoundError(msg, name="SALib") from None
        for d in dispersions:
            if d.dist not in ("uniform", "loguniform"):
                raise ValueError(f"{d.key}: a Sobol design takes uniform or loguniform keys only, got {d.dist}")
        if not dispersions:
            raise ValueError("campaign.design: a Sobol design needs at least one dispersed key")
        # Saltelli's design: N (a power of 2) × (D + 2) runs for D inputs; the largest that fits in runs.
        width = sum(d.width for d in dispersions) + 2
        if n < 2 * width:
            raise ValueError(f"campaign.runs: a Sobol design over these keys needs at least {2 * width} runs, got {n}")
        n = 2 ** int(math.log2(n // width)) * width
    worst = _whole("campaign.retain_worst", head.get("retain_worst", DEFAULT_RETAIN_WORST), 0, 1000)
    failures = _whole("campaign.retain_failures", head.get("retain_failures", DEFAULT_RETAIN_FAILURES), 0, 1000)
    metric = head.get("retain_metric", list(RETAIN_METRICS[:5]))
    metrics = [metric] if isinstance(metric, str) else metric
    if not isinstance(metrics, list) or not metrics or not all(isinstance(m, str) for m in metrics):
        raise ValueError(f"campaign.retain_metric: expected a metric's name or a list of them, got {metric!r}")
    for m in metrics:
        if m not in RETAIN_METRICS:
            raise ValueError(f"campaign.retain_metric: unknown metric {m!r} (known: {', '.join(RETAIN_METRICS)})")
    duration = head.get("duration")
    number = isinstance(duration, (int, float)) and not isinstance(duration, bool)
    if duration is not None and not (number and math.isfinite(duration) and duration > 0):
        raise ValueError(f"campaign.duration: must be a finite number > 0 s, got {duration!r}")
    named = head.get("gains")
    gains = str(gains) if gains is not None else named
    gains_text = None
    if gains is not None:
        if not isinstance(gains, str):
            raise ValueError(f"campaign.gains: expected the path of a gains file, got {gains!r}")
        gains = str(_gains_path(gains, path.parent))
        load_gains(gains)  # checked (and read through read_toml) before its text is kept
        gains_text = Path(gains).read_text(encoding="utf-8")
    campaign = Campaign(
        text=text,
        extends=extended,
        base=base,
        dispersions=tuple(dispersions),
        runs=n,
        seed=s,
        design=design,
        gains=gains,
        duration=float(duration) if duration is not None else None,
        retain_worst=worst,
        retain_metric=tuple(dict.fromkeys(metrics)),
        retain_failures=failures,
        gains_text=gains_text,
        gains_name=Path(named).name if isinstance(named, str) else None,
    )
    _check_runs(campaign)
    return campaign


def _gains_path(name: str, folder: Path) -> Path:
    """A campaign's ``gains``: a path (relative to the campaign file's folder), or the bare name of a gains file
    shipped with a preset in ``spacemanip/data`` (``flight_gains.toml``) when no file of that name is beside it."""
    path = Path(name)
    if path.is_absolute():
        return path
    beside = folder / path
    if beside.exists() or path.name != name:
        return beside
    shipped = Path(str(resources.files("spacemanip.data").joinpath(name)))
    return shipped if shipped.is_file() else beside


def _check_runs(campaign: Campaign) -> None:
    """Refuse a campaign whose base, run 0 or any dispersion's extreme ``simulate`` would refuse (size, time).

    The extremes are each dispersion's bounds (a normal's mean ± 4 std, inside its own bounds) with the other
    keys at the base's values: the stiffest surface and the longest push are where the budget is crossed.
    """
    robots: dict = {}
    cases = [("the base scenario", campaign.base)]
    for d in campaign.dispersions:
        for what, value in extremes(d):
            cases.append((f"{d.key} at its {what} {value!r}", {**campaign.base, d.key: value}))
    if campaign.runs and campaign.design == "random":
        cases.append(("run 0", {**campaign.base, **campaign.inputs(0)}))
    for what, overrides in cases:
        try:
            scenario = _scenario_of(overrides, what)
            robot = robots.get(scenario.params) or robots.setdefault(scenario.params, Robot(scenario.params))
            check_run(scenario, campaign.duration or scenario.duration, robot)
        except ValueError as exc:
            raise ValueError(f"{exc} ({what}; campaign.duration = {campaign.duration})") from None


def extremes(d: Dispersion) -> list[tuple[str, Any]]:
    """A dispersion's extreme values, named: its bounds, a normal's mean ± 4 std (where the key takes them), every
    choice, the fixed value.

    Parameters
    ----------
    d
        The dispersion.
    """
    a = d.args
    if d.dist in ("uniform", "loguniform"):
        return [("low", a["low"]), ("high", a["high"])]
    if d.dist == "normal":
        lo = np.maximum(np.asarray(a["mean"], float) - 4 * np.asarray(a["std"], float), a.get("low", -np.inf))
        hi = np.minimum(np.asarray(a["mean"], float) + 4 * np.asarray(a["std"], float), a.get("high", np.inf))
        out = []
        for what, v in (("mean - 4 std", lo), ("mean + 4 std", hi)):
            if refusal({d.key: _shaped(v)}) is None:  # an extreme the key refuses is never drawn (redrawn)
                out.append((what, _shaped(v)))
        return out
    if d.dist == "choice":
        return [("value", v) for v in a["values"]]
    return [("value", a["value"])]


def _scenario_of(overrides: dict[str, Any], what: str) -> Scenario:
    try:
        return Scenario.from_settings(**overrides)
    except TypeError as exc:  # a value of a type no key takes
        raise ValueError(f"{what}: {exc}") from None


def _sections(path: Path) -> dict[str, Any]:
    """A campaign file's tables, its sections and its ``[campaign]`` keys checked."""
    raw = read_toml(path)
    # [design] is `spacemanip design`'s (the design space and its samples over this envelope): a campaign skips it.
    unknown = set(raw) - {"campaign", "base", "dispersions", "design"}
    if unknown:
        raise ValueError(f"{sorted(unknown)[0]}: unknown section (known: campaign, base, dispersions, design)")
    for section in ("campaign", "base", "dispersions"):
        if section in raw and not isinstance(raw[section], dict):
            raise ValueError(f"{section}: expected a table [{section}], got {raw[section]!r}")
    bad = set(raw.get("campaign", {})) - CAMPAIGN_KEYS - {"extends"}
    if bad:
        raise ValueError(f"campaign.{sorted(bad)[0]}: unknown key (known: {', '.join(sorted(CAMPAIGN_KEYS))})")
    return raw


def _whole(name: str, value: Any, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"{name}: expected a whole number in [{low}, {high:,}], got {value!r}")
    return value


def _numbers(key: str, name: str, value: Any) -> None:
    """A dispersion's numeric argument: a finite number or a non-empty list of them."""
    items = value if isinstance(value, list) and value else [value]
    for v in items:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{key}: {name} must be a finite number (or a list of them), got {value!r}")


def _dispersion(key: str, spec: Any, base: dict[str, Any]) -> Dispersion:
    if not isinstance(spec, dict) or "dist" not in spec:
        raise ValueError(f"{key}: expected a table with dist = one of {', '.join(DISTRIBUTIONS)}, got {spec!r}")
    dist = spec["dist"]
    if not isinstance(dist, str) or dist not in DISTRIBUTIONS:
        raise ValueError(f"{key}: unknown dispersion {dist!r} (known: {', '.join(DISTRIBUTIONS)})")
    args = {k: v for k, v in spec.items() if k != "dist"}
    need = set(DISTRIBUTIONS[dist])
    allowed = need | ({"low", "high"} if dist == "normal" else set())
    if need - set(args) or set(args) - allowed:
        raise ValueError(
            f"{key}: a {dist} dispersion takes {', '.join(sorted(allowed))}, got {', '.join(sorted(args))}"
        )
    for name in ("low", "high", "mean", "std"):
        if name in args:
            _numbers(key, name, args[name])
    shapes = {np.shape(args[name]) for name in ("low", "high", "mean", "std") if name in args}
    if len(shapes) > 1:
        raise ValueError(f"{key}: its arguments differ in length ({', '.join(str(s) for s in sorted(shapes))})")
    d = Dispersion(key, dist, args)

    def accepted(value: Any, what: str) -> None:
        refused = refusal({**base, key: value})
        if refused is not None:
            raise ValueError(f"{key}: its {what} {value!r} is refused: {refused}") from None

    if dist in ("uniform", "loguniform"):
        lo, hi = np.asarray(args["low"], float), np.asarray(args["high"], float)
        if np.any(lo > hi):
            raise ValueError(f"{key}: low {args['low']!r} is above high {args['high']!r}")
        if dist == "loguniform" and np.any(lo <= 0):
            raise ValueError(f"{key}: a loguniform dispersion needs low > 0, got {args['low']!r}")
        accepted(args["low"], "low")
        accepted(args["high"], "high")
    elif dist == "normal":
        if np.any(np.asarray(args["std"], float) < 0):
            raise ValueError(f"{key}: std must be >= 0, got {args['std']!r}")
        crossed = "low" in args and "high" in args and np.any(np.asarray(args["low"], float) > args["high"])
        if crossed:
            raise ValueError(f"{key}: low {args['low']!r} is above high {args['high']!r}")
        accepted(args["mean"], "mean")
    elif dist == "choice":
        if not isinstance(args["values"], list) or not args["values"]:
            raise ValueError(f"{key}: values must be a non-empty list")
        for v in args["values"]:
            accepted(v, "value")
    else:
        accepted(args["value"], "value")
    if dist in ("uniform", "loguniform", "normal"):  # one draw, as a run draws it: a whole-number key refuses it
        rng = np.random.default_rng(0)
        value = d.draw(rng)
        for _ in range(REDRAWS if dist == "normal" else 0):  # truncated as a run truncates it
            if d.within(value) and refusal({**base, key: value}) is None:
                break
            value = d.draw(rng)
        refused = refusal({**base, key: value})
        if refused is not None:
            file = schema.file_of(key, SCENARIO_FILES)
            whole = file is not None and getattr(schema.setting(file, key), "check", None) == "whole"
            raise ValueError(
                f"{key}: a {dist} draw ({value!r}) is refused: {refused}"
                + ('; a whole-number key takes dist = "choice" or "fixed"' if whole else "")
            ) from None
    return d
