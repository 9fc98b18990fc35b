"""A designed configuration as files: the scenario TOML, the gains TOML and each candidate's campaign file.

The scenario file has the layout of ``data/scenario.toml`` and ``data/paper.toml`` (top-level scenario keys, then
one table per section) over the paper's defaults: ``spacemanip simulate --config`` reads it, and so does
``Scenario.from_settings``; copied over ``spacemanip/data/flight.toml`` it is the flight preset.  The gains file is
``data/gains.toml``'s layout (``--gains``).  Every file is written whole through a temporary file.
"""

from __future__ import annotations

import json
import math
from typing import Any

import spacemanip.config.schema as schema
from spacemanip.campaign.design import Campaign
from spacemanip.config.gains import Gains
from spacemanip.config.scenario import SCENARIO_FILES
from spacemanip.gain_design.report import write_whole

__all__ = ["campaign_text", "gains_text", "scenario_text", "toml_value", "write_whole"]


def toml_value(v: Any) -> str:
    """One TOML value: a string, a boolean, a whole number, a float (``repr``: read back bit for bit), a list, a table.

    Parameters
    ----------
    v
        The value.
    """
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"a TOML file takes finite numbers, got {v!r}")
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise ValueError(f"no TOML value for {type(v).__name__} {v!r}")


def _key(k: str) -> str:
    return k if k.replace("_", "").isalnum() else json.dumps(k)


def scenario_text(settings: dict[str, Any], header: list[str], gains: str | None = None) -> str:
    """A scenario file of dotted ``settings`` (scenario and robot keys, file units), sections as the data files'.

    Parameters
    ----------
    settings
        Dotted keys (``end_effector.sole_compliance``) and top-level scenario keys.
    header
        Comment lines (without ``#``) that open the file.
    gains
        The gains file the configuration flies, relative to this one (its ``gains`` key: ``--config`` and
        ``Scenario.from_settings`` read them with it), or None.
    """
    top: dict[str, Any] = {}
    tables: dict[str, dict[str, Any]] = {}
    for key in sorted(settings):
        file = schema.file_of(key, SCENARIO_FILES)
        if file is None:
            raise ValueError(f"{key}: not a scenario or robot setting")
        section, _, name = key.rpartition(".")
        if section:
            tables.setdefault(section, {})[name] = settings[key]
        else:
            top[key] = settings[key]
    lines = [f"# {h}".rstrip() for h in header] + [""]
    lines += [f"gains = {toml_value(gains)}"] if gains is not None else []
    lines += [f"{k} = {toml_value(v)}" for k, v in top.items()]
    for section, table in tables.items():
        lines += ["", f"[{section}]"] + [f"{k} = {toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def gains_text(gains: Gains, header: list[str]) -> str:
    """The gains as ``data/gains.toml`` lays them out, ``header`` as its opening comment.

    Parameters
    ----------
    gains
        The gains.
    header
        Comment lines (without ``#``).
    """
    lines = [f"# {h}".rstrip() for h in header] + [""]
    for section, table in gains.to_toml_dict().items():
        lines.append(f"[{section}]")
        lines += [f"{k} = {toml_value(v)}" for k, v in table.items()]
        lines.append("")
    return "\n".join(lines)


def campaign_text(
    envelope: Campaign, base: dict[str, Any], dispersions: dict[str, dict[str, Any]], runs: int, seed: int, what: str
) -> str:
    """A candidate's campaign file: the envelope's dispersions over its configuration, no time series kept.

    Parameters
    ----------
    envelope
        The envelope (its duration carries over).
    base
        Dotted settings of the candidate's configuration.
    dispersions
        Key → the campaign file's dispersion table (the envelope's, a nominal key's recentred).
    runs, seed
        The sample's size and seed.
    what
        The comment line that says what the file is.
    """
    head = {"runs": runs, "seed": seed, "retain_worst": 0, "retain_failures": 0, "gains": "gains.toml"}
    if envelope.duration is not None:
        head["duration"] = envelope.duration
    lines = [f"# {what}", "", "[campaign]"]
    lines += [f"{k} = {toml_value(v)}" for k, v in head.items()]
    lines += ["", "[base]"] + [f"{_key(k)} = {toml_value(v)}" for k, v in sorted(base.items())]
    lines += ["", "[dispersions]"] + [f"{_key(k)} = {toml_value(v)}" for k, v in sorted(dispersions.items())]
    return "\n".join(lines) + "\n"
