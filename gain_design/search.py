"""``spacemanip design``'s search: the gains and the passive mechanism over an envelope, then their certificate.

For each combination of the discrete keys (enumerated, in order), CMA-ES
(``cma``) moves the continuous keys on the unit cube of their ranges (a
key's logarithm where its range spans decades), from the base configuration.
Each candidate is judged in two steps:

1. the linear loops (Eqs. 10–14 on the exact linearization, python-control:
   :func:`spacemanip.gain_design.synthesis.design`) on every surface of the
   specs' grid; a candidate that misses a margin anywhere is never flown and
   scores below every one that meets them all, by how far it misses;
2. the compiled closed loop over the seeded design sample of the envelope,
   through the campaign engine (SIMD lanes, local worker processes or a Dask
   cluster), scored by :func:`spacemanip.gain_design.certificate.score`.

When the base gains miss a linear margin, tune's synthesis chooses the force PI
and the attitude PD for the base mechanism first, and the search starts there.

The search is a pure function of the requirement: CMA-ES draws its normal
samples from its own generator, seeded by the design seed and the
combination's index, and every candidate is a campaign folder of its own
(``candidates/NNNN``), so a design killed at any point resumes with the same
command: the finished candidates are read back (each checked against what
the search asks now) and the search goes on from the same state, bit for bit.
The best candidate then flies the validation sample (``validation/``, its own
seed) for the certificate (:func:`spacemanip.gain_design.certificate.certificate`).
"""

from __future__ import annotations

import itertools
import json
import math
import multiprocessing
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

import spacemanip.config.schema as schema
from spacemanip import __version__
from spacemanip.campaign.design import load_campaign
from spacemanip.campaign.runner import run_campaign
from spacemanip.config.gains import Gains, check_travel_margins, load_gains
from spacemanip.config.scenario import Scenario
from spacemanip.gain_design import physical_limits
from spacemanip.gain_design.certificate import certificate, score
from spacemanip.gain_design.configuration import campaign_text, gains_text, write_whole
from spacemanip.gain_design.requirement import Requirement, recentred
from spacemanip.gain_design.synthesis import design as synthesize

__all__ = ["Candidate", "DesignImpossible", "DesignResult", "configuration", "design_configuration", "linear_check"]

SIGMA0 = 0.25  # CMA-ES's first step on the unit cube: a quarter of each key's range
LINEAR_MISS = -1.0  # a candidate that misses a linear margin scores in [-1.5, -0.5], below every flown one


@dataclass
class Candidate:
    """One configuration the search judged.

    Parameters
    ----------
    index
        Its place in the search's order.
    combination
        The discrete keys' values.
    unit
        The continuous keys' place on the unit cube (as CMA-ES asked it).
    values
        Every design key's value (file units).
    linear
        The linear check (:func:`linear_check`).
    scores
        The design sample's score (:func:`spacemanip.gain_design.certificate.score`), or None when not flown.
    """

    index: int
    combination: dict[str, Any]
    unit: list[float]
    values: dict[str, Any]
    linear: dict[str, Any]
    scores: dict[str, Any] | None = None

    @property
    def score(self) -> float:
        """What the search maximizes."""
        if self.scores is None:
            return LINEAR_MISS + 0.5 * max(-1.0, min(1.0, self.linear["worst_ratio"] - 1.0))
        return float(self.scores["score"])

    def as_dict(self) -> dict[str, Any]:
        """As ``design.json`` keeps it."""
        return {
            "index": self.index,
            "combination": self.combination,
            "unit": self.unit,
            "values": self.values,
            "linear": self.linear,
            "scores": self.scores,
            "score": self.score,
        }


@dataclass
class DesignResult:
    """What a design found: every candidate, the chosen one, its certificate, and where they are written.

    Parameters
    ----------
    requirement
        The requirement.
    candidates
        Every candidate judged, in order.
    best
        The chosen candidate (the best score; the first of equals).
    certificate
        The validation sample's certificate.
    validation_rows
        The validation sample's rows.
    folder
        The design folder.
    elapsed
        Seconds this session took.
    settings, gains
        The chosen configuration: dotted scenario settings over the paper's, and its gains.
    """

    requirement: Requirement
    candidates: list[Candidate]
    best: Candidate
    certificate: dict[str, Any]
    validation_rows: Any
    folder: Path
    elapsed: float = 0.0
    settings: dict[str, Any] = field(default_factory=dict)
    gains: Gains | None = None

    @property
    def certified(self) -> bool:
        """The lower bound reaches the requirement's target."""
        return self.certificate["lower_bound"] >= self.requirement.target

    def best_so_far(self) -> list[float]:
        """The best score after each candidate, in the search's order (never decreasing)."""
        return list(np.maximum.accumulate([c.score for c in self.candidates]))


def _gain_values(gains: Gains) -> dict[str, Any]:
    return {f"{s}.{k}": v for s, t in gains.to_toml_dict().items() for k, v in t.items()}


def configuration(req: Requirement, values: dict[str, Any]) -> tuple[dict[str, Any], Gains]:
    """The scenario settings (dotted, over the paper's) and the gains of a candidate's design-key ``values``.

    Parameters
    ----------
    req
        The requirement.
    values
        Design key → value.
    """
    gains = load_gains(**{**_gain_values(req.gains), **{k: v for k, v in values.items() if _is_gain(req, k)}})
    settings = {**req.base, **{k: v for k, v in values.items() if not _is_gain(req, k)}}
    return settings, gains


def _is_gain(req: Requirement, key: str) -> bool:
    return next(k for k in req.space if k.key == key).is_gain


def linear_check(scenario: Scenario, gains: Gains, specs) -> dict[str, Any]:
    """The linear loops' margins on every grid surface (tune's check): passed, the failures and the worst ratio.

    ``worst_ratio`` is the smallest of each margin over its spec, over both loops and every surface (≥ 1 where
    every spec is met; a loop unstable anywhere gives -1).

    Parameters
    ----------
    scenario, gains
        The candidate's nominal case and gains.
    specs
        The specs and the grid.
    """
    d = synthesize(scenario, gains, specs, choose=False, nonlinear=False)
    dt = {"force": 1.0 / scenario.rates.manipulator, "attitude": 1.0 / scenario.rates.attitude}
    ratios, grid = [], []
    for p in d.points:
        row = {"stiffness": p.stiffness, "restitution": p.restitution}
        for name, m in (("force", p.force), ("attitude", p.attitude)):
            if not m.stable:
                ratios.append(-1.0)
            else:
                ratios.append(
                    min(
                        m.gm_db / specs.gm_db,
                        m.pm_deg / specs.pm_deg,
                        m.delay_margin_s / (specs.delay_margin_samples * dt[name]),
                    )
                )
            row[name] = {
                "gm_db": _finite(m.gm_db),
                "pm_deg": _finite(m.pm_deg),
                "delay_margin_s": _finite(m.delay_margin_s),
                "stable": bool(m.stable),
            }
        grid.append(row)
    hierarchy = [f for f in d.failures if f.startswith("hierarchy")]
    return {
        "passed": not d.failures,
        "failures": d.failures,
        "worst_ratio": float(min(ratios)) if not hierarchy else min(float(min(ratios)), 0.99),
        "grid": grid,
    }


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _linear_task(task: tuple) -> dict[str, Any]:
    settings, gains, specs = task
    try:
        scenario = Scenario.from_settings(**settings)
        check_travel_margins(gains, scenario.params)
        return linear_check(scenario, gains, specs)
    except ValueError as exc:  # a configuration the schema refuses: never flown
        return {"passed": False, "failures": [f"refused: {exc}"], "worst_ratio": -1.0, "grid": []}


class _Log:
    """Progress lines: to the terminal (stderr) and appended to the folder's ``design.log``."""

    def __init__(self, folder: Path, quiet: bool):
        self.path, self.quiet = folder / "design.log", quiet

    def __call__(self, text: str) -> None:
        stamp = time.strftime("%H:%M:%S")
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(f"{stamp} {text}\n")
        if not self.quiet:
            print(f"design: {text}", file=sys.stderr, flush=True)


def _dispersions(req: Requirement, values: dict[str, Any]) -> dict[str, dict[str, Any]]:
    out = {d.key: {"dist": d.dist, **d.args} for d in req.envelope.dispersions}
    for k in req.space:
        if k.nominal:
            out[k.key] = recentred(req.envelope, k.key, float(values[k.key]))
    return out


def _fly(
    req: Requirement,
    folder: Path,
    values: dict[str, Any],
    runs: int,
    seed: int,
    what: str,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
):
    """The rows of ``values``' configuration over a sample of the envelope: a campaign folder, resumed if there."""
    settings, gains = configuration(req, values)
    base = {k: v for k, v in settings.items() if not any(k == d.key for d in req.envelope.dispersions)}
    text = campaign_text(req.envelope, base, _dispersions(req, values), runs, seed, what)
    gtext = gains_text(gains, [what])
    for name, body in (("campaign.toml", text), ("gains.toml", gtext)):
        path = folder / name
        if path.exists() and path.read_text(encoding="utf-8") != body:
            raise ValueError(f"{path}: holds another configuration than this design asks for; use a new --out")
        if not path.exists():
            write_whole(path, body)
    campaign = load_campaign(folder / "campaign.toml")
    store = run_campaign(campaign, folder / "results", workers=workers, scheduler=scheduler, progress=progress)
    return store.runs()


def _combinations(req: Requirement) -> list[dict[str, Any]]:
    keys = req.discrete
    return [dict(zip([k.key for k in keys], vs)) for vs in itertools.product(*[k.values for k in keys])]


def _start(req: Requirement, gains: Gains) -> list[float]:
    """The base configuration's place on the unit cube (its values clipped into the space's ranges)."""
    flat = {**_gain_values(gains), **req.base}
    return [k.to_unit(float(flat.get(k.key, schema.setting_of(k.key).default))) for k in req.continuous]


def _values(req: Requirement, combination: dict[str, Any], unit: list[float]) -> dict[str, Any]:
    values = dict(combination)
    for k, u in zip(req.continuous, unit):
        values[k.key] = k.from_unit(u)
    return values


def design_configuration(
    req: Requirement,
    out: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    quiet: bool = False,
) -> DesignResult:
    """Design a configuration for ``req`` into the folder ``out`` (created, or resumed), and certify it.

    Parameters
    ----------
    req
        The requirement (:func:`spacemanip.gain_design.requirement.load_requirement`).
    out
        The design folder: its candidates, validation, configuration files, ``design.json`` and report.
    workers
        Local worker processes for the campaigns and the linear checks (all cores when None).
    scheduler
        A Dask scheduler (``tcp://HOST:PORT`` or ``local:N``) for the campaigns.
    quiet
        No progress lines on the terminal (``design.log`` keeps them).

    Returns
    -------
    DesignResult
        Every candidate, the chosen one and its certificate (the report is
        :func:`spacemanip.gain_design.design_report.write_design`'s).
    """
    import cma  # here: the design's optimizer, which nothing else imports

    t0 = time.monotonic()
    folder = Path(out)
    if folder.is_dir() and any(folder.iterdir()) and not (folder / "requirement.json").exists():
        raise ValueError(f"--out: {folder} holds files that are not a design's; choose a new folder")
    folder.mkdir(parents=True, exist_ok=True)
    ident = {**req.identity(), "version": __version__}
    held_path = folder / "requirement.json"
    if held_path.exists():
        held = json.loads(held_path.read_text(encoding="utf-8"))
        if held != json.loads(json.dumps(ident)):
            changed = sorted(k for k in set(held) | set(ident) if held.get(k) != json.loads(json.dumps(ident)).get(k))
            raise ValueError(f"{folder}: holds another design (its {', '.join(changed)} differ); use a new --out")
    else:
        write_whole(held_path, json.dumps(ident, indent=1, sort_keys=True))
    log = _Log(folder, quiet)
    workers = workers or multiprocessing.cpu_count()
    _check_possible(req)
    log(
        f"{req.fingerprint()}: {len(req.continuous)} continuous keys, {len(req.discrete)} enumerated, "
        f"budget {req.budget}, design sample {req.design_runs} draws (seed {req.seed})"
    )

    base_gains = req.gains
    start_path = folder / "start_gains.json"
    base_path = folder / "base_linear.json"  # the base's linear check, read back on a resume (the folder's own)
    first = json.loads(base_path.read_text(encoding="utf-8")) if base_path.exists() else None
    if first is None:
        first = _linear_task((req.base, base_gains, req.specs))
        write_whole(base_path, json.dumps(first))
    if not first["passed"]:
        if start_path.exists():
            base_gains = load_gains(**json.loads(start_path.read_text(encoding="utf-8")))
        else:
            log("the base gains miss a linear margin: tune's synthesis chooses the force PI and attitude PD first")
            d = synthesize(Scenario.from_settings(**req.base), base_gains, req.specs, choose=True, nonlinear=False)
            base_gains = d.gains
            write_whole(start_path, json.dumps(_gain_values(base_gains), indent=1))
    req_start = replace(req, gains=base_gains)
    x0 = _start(req_start, base_gains)
    combos = _combinations(req)
    candidates: list[Candidate] = []
    share = max(1, req.budget // len(combos))
    dims = len(req.continuous)
    popsize = 4 + int(3 * math.log(max(dims, 1)))
    generations = max(1, share // popsize) if dims else 1
    total = len(combos) * (generations * popsize if dims else 1)
    with multiprocessing.Pool(min(workers, 4)) if workers > 1 else _Serial() as pool:
        for ci, combo in enumerate(combos):
            rng = np.random.default_rng(np.random.SeedSequence(req.seed, spawn_key=(ci,)))
            es = None
            if dims:
                es = cma.CMAEvolutionStrategy(
                    x0,
                    SIGMA0,
                    {
                        "bounds": [0.0, 1.0],
                        "popsize": popsize,
                        "randn": lambda *shape, rng=rng: rng.standard_normal(shape),
                        "verbose": -9,
                        "tolfun": 0.0,
                        "tolx": 0.0,
                        "maxiter": generations,
                    },
                )
                es.inject([x0], force=True)
            label = ", ".join(f"{k}={v}" for k, v in combo.items()) or "no enumerated keys"
            for g in range(generations):
                asked = es.ask() if es is not None else [np.array([])]
                units = [[float(u) for u in np.clip(x, 0.0, 1.0)] for x in asked]
                batch = []
                for unit in units:
                    values = _values(req_start, combo, unit)
                    batch.append((len(candidates) + len(batch), unit, values))
                linear = _linear_results(req_start, folder, batch, pool)
                for (index, unit, values), lin in zip(batch, linear):
                    c = Candidate(index, combo, unit, values, lin)
                    if lin["passed"]:
                        c.scores = _scored(
                            req_start, folder / "candidates" / f"{index:04d}", values, workers, scheduler
                        )
                    candidates.append(c)
                    best = max(candidates, key=lambda c: c.score)
                    flown = (
                        f"feasible pass {100 * c.scores['pass_rate']:.1f} % of {c.scores['feasible']}"
                        if c.scores
                        else "linear margins missed: " + "; ".join(lin["failures"][:1])
                    )
                    log(
                        f"candidate {index + 1}/{total} "
                        f"({label}, generation {g + 1}/{generations}): {flown}; best so far {best.score:.4f} "
                        f"(candidate {best.index + 1}) [{time.monotonic() - t0:.0f} s]"
                    )
                if es is not None:
                    es.tell(asked, [-c.score for c in candidates[-len(asked) :]])
                _write_ledger(folder, req_start, candidates, None)
    best = max(candidates, key=lambda c: c.score)  # max keeps the first of equals: the earliest
    if best.scores is None:
        raise DesignImpossible(
            "linear",
            "no candidate meets the linear margins on every grid surface "
            f"(the best misses: {best.linear['failures'][0]})",
        )
    log(f"validation: candidate {best.index + 1} on {req.validation_runs} draws (seed {req.validation_seed})")
    rows = _fly(
        req_start,
        folder / "validation",
        best.values,
        req.validation_runs,
        req.validation_seed,
        f"validation of candidate {best.index + 1} of design {req.fingerprint()}",
        workers,
        scheduler,
        not quiet,
    )
    cert = certificate(rows)
    log(
        f"certificate: {cert['passed']} of {cert['feasible']} feasible draws pass ({100 * cert['pass_rate']:.2f} %), "
        f"one-sided 95 % lower bound {100 * cert['lower_bound']:.2f} %; with every limit at 80 %: "
        f"{100 * cert['strict_pass_rate']:.2f} % [{time.monotonic() - t0:.0f} s]"
    )
    settings, gains = configuration(req_start, best.values)
    result = DesignResult(req_start, candidates, best, cert, rows, folder, time.monotonic() - t0, settings, gains)
    _write_ledger(folder, req_start, candidates, result)
    return result


def _check_possible(req: Requirement) -> None:
    """Refuse a requirement a physical bound rules out whatever the search picks: the push against the stroke.

    The base's recoil under the push (:func:`spacemanip.gain_design.physical_limits.stroke`) is checked with the
    design space's most favourable start of the linear joint (its lowest ``initial_extension``: the joint extends
    as the base recedes), and the push's length and force as the requirement has them.
    """
    settings = dict(req.base)
    ext = next((k for k in req.space if k.key == "initial_extension" and not k.discrete), None)
    if ext is not None:
        settings["initial_extension"] = ext.low
    s = physical_limits.stroke(Scenario.from_settings(**settings))
    if not s["possible"]:
        start = (
            f"initial_extension {settings.get('initial_extension', schema.setting_of('initial_extension').default)} m"
        )
        raise DesignImpossible(
            "push_completed",
            f"the push lasts {s['push_duration']:g} s but the linear joint's stroke allows at most "
            f"{s['longest_push']:.3g} s under the base's recoil (momentum, from {start}, the base's "
            f"{Scenario.from_settings(**settings).params.main_body.mass:g} kg): no gains or mechanism can complete it; "
            "a shorter or softer push, or a longer stroke, can",
        )


class DesignImpossible(ValueError):
    """No candidate could be flown: the entry that fails and why.

    Parameters
    ----------
    entry
        What fails (``"linear"``: the margins).
    reason
        Why, in one line.
    """

    def __init__(self, entry: str, reason: str):
        super().__init__(reason)
        self.entry = entry


class _Serial:
    """A pool of one: the linear checks in this process."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def map(self, fn, tasks):
        return [fn(t) for t in tasks]


def _linear_results(req: Requirement, folder: Path, batch: list, pool) -> list[dict[str, Any]]:
    """The batch's linear checks: read back where a candidate folder holds its own, else run (in parallel)."""
    out: dict[int, dict] = {}
    todo = []
    for index, _unit, values in batch:
        path = folder / "candidates" / f"{index:04d}" / "linear.json"
        if path.exists():
            held = json.loads(path.read_text(encoding="utf-8"))
            if held.get("values") != json.loads(json.dumps(values)):
                raise ValueError(f"{path}: holds another candidate than this design asks for; use a new --out")
            out[index] = held["linear"]
        else:
            todo.append((index, values))
    tasks = []
    for _index, values in todo:
        settings, gains = configuration(req, values)
        tasks.append((settings, gains, req.specs))
    for (index, values), lin in zip(todo, pool.map(_linear_task, tasks)):
        write_whole(
            folder / "candidates" / f"{index:04d}" / "linear.json", json.dumps({"values": values, "linear": lin})
        )
        out[index] = lin
    return [out[index] for index, _, _ in batch]


def _scored(req: Requirement, folder: Path, values: dict[str, Any], workers, scheduler) -> dict[str, Any]:
    path = folder / "score.json"
    if path.exists():
        held = json.loads(path.read_text(encoding="utf-8"))
        if held.get("values") == json.loads(json.dumps(values)):
            return held["scores"]
    rows = _fly(
        req,
        folder,
        values,
        req.design_runs,
        req.seed,
        f"candidate {folder.name} of a design",
        workers,
        scheduler,
        False,
    )
    scores = score(rows)
    write_whole(path, json.dumps({"values": values, "scores": scores}))
    return scores


def _write_ledger(folder: Path, req: Requirement, candidates: list[Candidate], result: DesignResult | None) -> None:
    best = np.maximum.accumulate([c.score for c in candidates]).tolist() if candidates else []
    doc = {
        "requirement": {**req.identity(), "command": req.command, "envelope_path": str(req.envelope_path)},
        "seeds": {"design": req.seed, "validation": req.validation_seed},
        "candidates": [c.as_dict() for c in candidates],
        "best_so_far": best,
    }
    if result is not None:
        doc["chosen"] = result.best.index
        doc["certificate"] = result.certificate
        doc["configuration"] = {"settings": result.settings, "gains": result.gains.to_toml_dict()}
    write_whole(folder / "design.json", json.dumps(doc, indent=1, default=_plain))


def _plain(v: Any) -> Any:
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, tuple):
        return list(v)
    raise TypeError(f"{type(v).__name__} is not JSON")
