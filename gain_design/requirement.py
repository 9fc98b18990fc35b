"""What ``spacemanip design`` must achieve: the envelope, the verdict's limits, the linear specs, the design space.

A requirement is read whole and checked before anything runs: every design-space key must be a setting
(``spacemanip keys``) and each bound inside ``bounds.toml``'s, a dispersed key joins the space only as the
nominal the envelope spreads around (``nominal = true``), and the base configuration must be valid with each
key at either end of its range.  A refusal is one line naming the key and the bound.

The design table (``[design]`` in the envelope's campaign file, or a design file of its own)::

    [design]
    budget = 96              # candidates judged by the nonlinear loop (all discrete combinations together)
    design_runs = 1000       # the design sample: envelope draws each candidate flies
    validation_runs = 5000   # the validation sample, drawn with its own seed
    seed = 1                 # the design sample's and the search's seed
    validation_seed = 2      # the validation sample's (must differ from seed)
    target = 0.99            # the lower confidence bound the certificate must reach

    [design.space]           # replaces the default space (gain_design/design_space.toml) when given
    "compliance.stiffness" = { low = 0.0, high = 0.5 }
    "compliance.axes" = { values = [1, 2] }
    "approach_speed" = { low = 0.008, high = 0.012, nominal = true }   # the envelope spreads around it
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import spacemanip.config.schema as schema
from spacemanip.campaign.design import Campaign, load_campaign
from spacemanip.campaign.shipped import campaign_path
from spacemanip.config.gains import Gains, load_gains
from spacemanip.config.scenario import SCENARIO_FILES, Scenario
from spacemanip.config.toml_reader import read_toml
from spacemanip.gain_design.synthesis import Specs, parse_specs

__all__ = [
    "DEFAULT_SPACE",
    "DesignKey",
    "Requirement",
    "default_space",
    "load_requirement",
    "parse_space",
    "recentred",
]

DEFAULT_SPACE = Path(__file__).with_name("design_space.toml")
DESIGN_KEYS = {"budget", "design_runs", "validation_runs", "seed", "validation_seed", "target", "space"}
DEFAULTS = {"budget": 96, "design_runs": 1000, "validation_runs": 5000, "seed": 1, "target": 0.99}
LIMITS = {  # the most of each a requirement may ask for, and why
    "budget": (1, 100_000, "candidates: each flies the whole design sample"),
    "design_runs": (1, 1_000_000, "runs: a campaign's limit"),
    "validation_runs": (1, 1_000_000, "runs: a campaign's limit"),
    "seed": (0, 2**63 - 1, "a campaign's seed"),
    "validation_seed": (0, 2**63 - 1, "a campaign's seed"),
}
FILES = ("gains", *SCENARIO_FILES)


@dataclass(frozen=True)
class DesignKey:
    """One key the design may change.

    Parameters
    ----------
    key
        The dotted setting (``spacemanip keys``): a gain (``force.normal_kp``) or a scenario or robot key.
    low, high
        The search's range for a continuous key (file units), inside ``bounds.toml``'s.
    values
        The enumerated values of a discrete key (empty for a continuous one).
    log
        Search the logarithm of a continuous key.
    nominal
        A dispersed key: the design picks the nominal, the envelope spreads around it.
    why
        The range's reason.
    """

    key: str
    low: float | None = None
    high: float | None = None
    values: tuple[Any, ...] = ()
    log: bool = False
    nominal: bool = False
    why: str = ""

    @property
    def discrete(self) -> bool:
        """An enumerated key."""
        return bool(self.values)

    @property
    def is_gain(self) -> bool:
        """A key of ``gains.toml`` (else of the scenario or the robot)."""
        return schema.file_of(self.key, FILES) == "gains"

    def from_unit(self, u: float) -> float:
        """The value at ``u`` ∈ [0, 1] of the search's unit interval (continuous keys)."""
        u = min(1.0, max(0.0, float(u)))
        if self.log:
            return float(math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low))))
        return float(self.low + u * (self.high - self.low))

    def to_unit(self, value: float) -> float:
        """Where ``value`` lies on the unit interval (clipped to it)."""
        if self.high == self.low:
            return 0.5
        if self.log:
            u = (math.log(max(value, self.low)) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        else:
            u = (value - self.low) / (self.high - self.low)
        return min(1.0, max(0.0, float(u)))

    def as_dict(self) -> dict[str, Any]:
        """As ``design.json`` keeps it."""
        if self.discrete:
            return {"key": self.key, "values": list(self.values), "why": self.why}
        return {
            "key": self.key,
            "low": self.low,
            "high": self.high,
            "log": self.log,
            "nominal": self.nominal,
            "why": self.why,
        }


@dataclass(frozen=True)
class Requirement:
    """A design's whole requirement, resolved.

    Parameters
    ----------
    envelope
        The campaign file (its dispersions and base) as loaded.
    envelope_path
        Where it was read.
    base
        Dotted settings of the base configuration (``--preset``, ``--config``, the envelope's ``[base]``,
        ``--set``, in that order).
    gains
        The base gains.
    specs
        The linear specs and the grid (``tune --spec``).
    space
        The design space.
    budget, design_runs, validation_runs, seed, validation_seed, target
        As the design table's.
    command
        The command line that asked for it, as the outputs record it.
    """

    envelope: Campaign
    envelope_path: Path
    base: dict[str, Any]
    gains: Gains
    specs: Specs
    space: tuple[DesignKey, ...]
    budget: int = DEFAULTS["budget"]
    design_runs: int = DEFAULTS["design_runs"]
    validation_runs: int = DEFAULTS["validation_runs"]
    seed: int = DEFAULTS["seed"]
    validation_seed: int = DEFAULTS["seed"] + 1
    target: float = DEFAULTS["target"]
    command: str = ""

    @property
    def continuous(self) -> tuple[DesignKey, ...]:
        """The keys the optimizer moves."""
        return tuple(k for k in self.space if not k.discrete)

    @property
    def discrete(self) -> tuple[DesignKey, ...]:
        """The keys enumerated."""
        return tuple(k for k in self.space if k.discrete)

    def identity(self) -> dict[str, Any]:
        """What a design folder must hold to be resumed: everything that decides its candidates and certificate."""
        return {
            "envelope": self.envelope.text,
            "extends": self.envelope.extends[1] if self.envelope.extends else None,
            "base": _jsonable(self.base),
            "gains": self.gains.to_toml_dict(),
            "specs": _jsonable(self.specs.__dict__),
            "space": [k.as_dict() for k in self.space],
            "budget": self.budget,
            "design_runs": self.design_runs,
            "validation_runs": self.validation_runs,
            "seed": self.seed,
            "validation_seed": self.validation_seed,
            "target": self.target,
        }

    def fingerprint(self) -> str:
        """A short hash of :meth:`identity`."""
        text = json.dumps(self.identity(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def default_space() -> dict[str, Any]:
    """The default design space's table (``gain_design/design_space.toml``)."""
    with open(DEFAULT_SPACE, "rb") as f:
        return tomllib.load(f)


def parse_space(table: dict[str, Any], dispersed: set[str], where: str, default: bool = False) -> list[DesignKey]:
    """The design space of a ``[design.space]`` table, each key and bound checked against ``bounds.toml``.

    Parameters
    ----------
    table
        Key → ``{low, high[, scale, nominal, why]}`` or ``{values[, why]}``.
    dispersed
        The keys the envelope disperses: out of the space unless ``nominal = true`` (the default space drops them).
    where
        How a refusal names the table (``design.space``).
    default
        The table is the default space: a dispersed key is dropped, not refused.
    """
    if not isinstance(table, dict) or not table:
        raise ValueError(f"{where}: expected a table of keys, each {{ low, high }} or {{ values }}")
    out = []
    for key, spec in table.items():
        name = f"{where}.{key}"
        try:
            s = schema.setting_of(key)
        except KeyError:
            raise ValueError(f"{name}: not a setting (see `spacemanip keys`)") from None
        if s.file == "gains" and s.check == "flag":
            raise ValueError(f"{name}: a switch, not a gain; set it with --gains")
        if not isinstance(spec, dict):
            raise ValueError(f"{name}: expected {{ low = ..., high = ... }} or {{ values = [...] }}, got {spec!r}")
        unknown = set(spec) - {"low", "high", "values", "scale", "nominal", "why"}
        if unknown:
            raise ValueError(f"{name}: unknown field {sorted(unknown)[0]!r} (known: low, high, values, scale, nominal)")
        nominal = spec.get("nominal", False)
        if not isinstance(nominal, bool):
            raise ValueError(f"{name}: nominal must be true or false, got {nominal!r}")
        if key in dispersed and not nominal:
            if default:
                continue
            raise ValueError(
                f"{name}: the envelope disperses it (what the design must survive); "
                "nominal = true lets the design pick the nominal the envelope spreads around"
            )
        if nominal and key not in dispersed:
            raise ValueError(f"{name}: nominal = true needs a key the envelope disperses")
        why = str(spec.get("why", ""))
        if "values" in spec:
            values = spec["values"]
            if set(spec) - {"values", "why"} or not isinstance(values, list) or not values:
                raise ValueError(f"{name}: a discrete key takes values = [...] (non-empty) and nothing else")
            for v in values:
                _check_value(s, v, name)
            out.append(DesignKey(key, values=tuple(values), why=why))
            continue
        if s.check in ("choice", "whole", "flag"):
            raise ValueError(f"{name}: a {'whole-number' if s.check == 'whole' else 'named'} key takes values = [...]")
        if isinstance(s.default, list):
            raise ValueError(f"{name}: a vector key cannot be designed (give each design its own value with --set)")
        if "low" not in spec or "high" not in spec:
            raise ValueError(f"{name}: a continuous key takes low and high")
        low, high = spec["low"], spec["high"]
        for what, v in (("low", low), ("high", high)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{name}: {what} must be a finite number, got {v!r}")
        if not low < high:
            raise ValueError(f"{name}: low {low!r} must be below high {high!r}")
        for what, v in (("low", low), ("high", high)):
            if s.low is not None and not s.low <= v <= s.high:
                raise ValueError(
                    f"{name}: {what} {v!r} is outside bounds.toml's [{s.low:g}, {s.high:g}] {s.unit} ({s.why})".rstrip()
                )
        scale = spec.get("scale", "log" if low > 0 and high / low >= 10 else "linear")
        if scale not in ("log", "linear"):
            raise ValueError(f"{name}: scale must be 'log' or 'linear', got {scale!r}")
        if scale == "log" and low <= 0:
            raise ValueError(f"{name}: scale = 'log' needs low > 0, got {low!r}")
        out.append(DesignKey(key, float(low), float(high), log=scale == "log", nominal=nominal, why=why))
    return sorted(out, key=lambda k: k.key)


def _check_value(s: schema.Setting, v: Any, name: str) -> None:
    try:
        s.checked(v)
        s.check_bound(v)
    except ValueError as exc:
        raise ValueError(f"{name}: value {v!r} refused: {exc}") from None


def recentred(campaign: Campaign, key: str, value: float) -> dict[str, Any]:
    """The dispersion of a ``nominal`` key spread around ``value`` instead of its own centre (campaign-file form).

    A uniform range keeps its width, a log-uniform one its ratio, a normal its spread.

    Parameters
    ----------
    campaign
        The envelope.
    key
        The dispersed key.
    value
        The nominal the design picked.
    """
    d = next(d for d in campaign.dispersions if d.key == key)
    a = dict(d.args)
    if d.dist == "uniform":
        shift = value - (a["low"] + a["high"]) / 2
        return {"dist": "uniform", "low": a["low"] + shift, "high": a["high"] + shift}
    if d.dist == "loguniform":
        ratio = value / math.sqrt(a["low"] * a["high"])
        return {"dist": "loguniform", "low": a["low"] * ratio, "high": a["high"] * ratio}
    if d.dist == "normal":
        shift = value - a["mean"]
        out = {"dist": "normal", "mean": value, "std": a["std"]}
        for b in ("low", "high"):
            if b in a:
                out[b] = a[b] + shift
        return out
    raise ValueError(
        f"design.space.{key}: nominal = true takes a uniform, loguniform or normal dispersion, not {d.dist}"
    )


def load_requirement(
    envelope: str | Path,
    design_file: str | Path | None = None,
    base: dict[str, Any] | None = None,
    assigned: dict[str, Any] | None = None,
    gains: Gains | None = None,
    specs: dict[str, Any] | None = None,
    overrides: dict[str, Any] | None = None,
    command: str = "",
) -> Requirement:
    """Read and check a requirement whole (module docstring); a ``ValueError`` of one line if anything is refused.

    Parameters
    ----------
    envelope
        The campaign file (a path or a shipped campaign's name).
    design_file
        A design file (``[design]``) in place of the campaign file's own table.
    base
        Dotted settings of the base configuration (``--preset`` and ``--config``), under the envelope's ``[base]``.
    assigned
        Dotted settings over everything (``--set``).
    gains
        The base gains (the packaged ones when None).
    specs
        The linear specs as ``tune`` takes them: ``items`` (``--spec``), ``stiffness`` (the grid's range: the
        envelope's stiffness dispersion when None) and ``restitutions`` (tune's when None).
    overrides
        Design-table values from the command line (``--budget``, ``--design-runs``, ...), over the file's.
    command
        The command line that asked for it, as the outputs record it.
    """
    path = campaign_path(envelope).absolute()
    table = dict(read_toml(path).get("design", {}))
    if design_file is not None:
        raw = read_toml(design_file)
        if set(raw) - {"design"}:
            raise ValueError(f"{design_file}: a design file holds a [design] table only")
        table = dict(raw.get("design", {}))
    unknown = set(table) - DESIGN_KEYS
    if unknown:
        raise ValueError(f"design.{sorted(unknown)[0]}: unknown key (known: {', '.join(sorted(DESIGN_KEYS))})")
    table.update({k: v for k, v in (overrides or {}).items() if v is not None})
    values: dict[str, Any] = {}
    for key, (lo, hi, why) in LIMITS.items():
        v = table.get(key, DEFAULTS.get(key))
        if key == "validation_seed" and v is None:
            v = values["seed"] + 1
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise ValueError(f"design.{key}: expected a whole number in [{lo}, {hi:,}] ({why}), got {v!r}")
        values[key] = v
    if values["validation_seed"] == values["seed"]:
        raise ValueError("design.validation_seed: must differ from design.seed (the certificate's draws are its own)")
    target = table.get("target", DEFAULTS["target"])
    if isinstance(target, bool) or not isinstance(target, (int, float)) or not 0 < target < 1:
        raise ValueError(f"design.target: a lower confidence bound in (0, 1), got {target!r}")
    campaign = load_campaign(path, runs=values["design_runs"], seed=values["seed"])
    if campaign.design != "random":
        raise ValueError("campaign.design: a design samples its envelope at random (design = 'random')")
    dispersed = {d.key for d in campaign.dispersions}
    if "space" in table:
        space = parse_space(table["space"], dispersed, "design.space")
    else:
        space = parse_space({k: v for k, v in default_space().items()}, dispersed, "design.space", default=True)
    layered = {**(base or {}), **campaign.base, **(assigned or {})}
    for key in sorted(dispersed & set(layered)):
        layered.pop(key)  # the envelope's draw decides it
    _check_space(space, layered, gains or load_gains(), campaign)
    given = specs or {}
    stiffness = given.get("stiffness")
    stiff = next((d for d in campaign.dispersions if d.key == "surface.stiffness"), None)
    if stiffness is None and stiff is not None and stiff.dist in ("uniform", "loguniform"):
        stiffness = (float(stiff.args["low"]), float(stiff.args["high"]))
    specs = parse_specs(given.get("items", {}), stiffness, given.get("restitutions"))
    return Requirement(
        envelope=campaign,
        envelope_path=path,
        base=layered,
        gains=gains or load_gains(),
        specs=specs,
        space=tuple(space),
        budget=values["budget"],
        design_runs=values["design_runs"],
        validation_runs=values["validation_runs"],
        seed=values["seed"],
        validation_seed=values["validation_seed"],
        target=float(target),
        command=command,
    )


def _check_space(space: list[DesignKey], base: dict[str, Any], gains: Gains, campaign: Campaign) -> None:
    """Refuse a space whose ends the base configuration cannot take (relations: push_rise < push_duration, ...)."""
    gain_values = {f"{section}.{k}": v for section, table in gains.to_toml_dict().items() for k, v in table.items()}
    for k in space:
        ends = k.values if k.discrete else (k.low, k.high)
        for v in ends:
            try:
                if k.is_gain:
                    load_gains(**{**gain_values, k.key: v})
                else:
                    Scenario.from_settings(**{**base, k.key: v})
                    if k.nominal:
                        spread = recentred(campaign, k.key, float(v))
                        for end in ("low", "high"):
                            if end in spread:
                                Scenario.from_settings(**{**base, k.key: spread[end]})
            except ValueError as exc:
                raise ValueError(f"design.space.{k.key}: at {v!r} the base configuration is refused: {exc}") from None
