"""The command line that teaches: --version, examples under every --help, ``keys``, the verdict first."""

from __future__ import annotations

import re
import tomllib
from importlib import resources
from importlib.metadata import version

import pytest

from spacemanip.cli import main
from spacemanip.config.keys import key_reference
from spacemanip.config.scenario import Scenario


def _subcommands(parser=None, prefix=()) -> list[list[str]]:
    """Every subcommand of the parser, nested ones too (``campaign run``), as the words that name it."""
    import argparse

    from spacemanip.cli import build_parser

    parser = parser or build_parser()
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out.append([*prefix, name])
                out += _subcommands(sub, (*prefix, name))
    return out


SUBCOMMANDS = _subcommands()


def test_version_is_the_installed_distributions(capsys):
    assert main(["--version"]) == 0  # main returns argparse's exit status (it raises no SystemExit)
    assert capsys.readouterr().out.strip() == f"spacemanip {version('spacemanip')}"


@pytest.mark.parametrize("command", SUBCOMMANDS, ids=" ".join)
def test_every_help_shows_two_examples_of_its_own_command(command, capsys):
    assert main([*command, "--help"]) == 0
    text = capsys.readouterr().out
    examples = text.split("examples:")[1]
    runs = re.findall(r"^  spacemanip (\S+)", examples, flags=re.M)
    assert len(runs) >= 2 and set(runs) == {command[0]}, examples


def test_simulate_help_names_where_the_keys_are(capsys):
    assert main(["simulate", "--help"]) == 0
    assert "spacemanip keys" in capsys.readouterr().out


def test_keys_lists_every_key_the_code_accepts_with_the_files_defaults():
    from spacemanip.config.toml_reader import read_default

    listed = {k.key: k for k in key_reference()}
    every = set()  # every key of the three files, read here from the files themselves, not from the schema
    for name in ("scenario.toml", "paper.toml", "gains.toml"):
        for head, value in read_default(name).items():
            if head != "report":
                every |= {f"{head}.{k}" for k in value} if isinstance(value, dict) else {head}
    assert set(listed) == every
    for group in ("scenario", "paper", "gains"):
        raw = tomllib.loads(resources.files("spacemanip.data").joinpath(f"{group}.toml").read_text())
        for section, table in raw.items():
            for key, value in table.items() if isinstance(table, dict) else [(None, table)]:
                dotted = section if key is None else f"{section}.{key}"
                if dotted in listed:
                    assert listed[dotted].default == value, dotted


def test_each_listed_bound_is_what_the_validation_refuses_with():
    """The bound shown for a scenario key is the message a value outside it gets."""
    listed = {k.key: k for k in key_reference("scenario")}
    for key, bad in (("approach_speed", 0.2), ("surface.restitution", 1.5), ("contact_model", "magnetic")):
        with pytest.raises(ValueError) as refused:
            Scenario.from_settings(**{key: bad})
        message = str(refused.value).removeprefix(f"{key}: ").split(", got")[0]
        assert message in listed[key].bound, (key, message, listed[key].bound)
    assert listed["surface.stiffness"].unit == "N/m" and listed["approach_speed"].unit == "m/s"


def test_keys_of_one_section_and_an_unknown_one(capsys):
    assert main(["keys", "surface"]) == 0
    out = capsys.readouterr().out
    assert "surface.stiffness = 10000 N/m" in out and "desired_force" not in out and "bound:" in out
    assert main(["keys", "gains"]) == 0
    assert "force.normal_kp" in capsys.readouterr().out
    assert main(["keys", "weather"]) == 2
    assert "unknown section 'weather'" in capsys.readouterr().err


def test_the_verdict_comes_first_and_agrees_with_the_api(tmp_path, capsys):
    from spacemanip import simulate

    args = ["simulate", "--set", "surface.stiffness=1e3", "--duration", "0.6", "--quiet"]
    assert main(args) == 1
    text = capsys.readouterr().out
    assert text.startswith("verdict:")
    printed = re.findall(r"^  (\S+)\s+(PASS|FAIL)(?:  (.*))?$", text.split("metrics:")[0], flags=re.M)
    v = simulate(Scenario.from_settings(**{"surface.stiffness": 1e3}), duration=0.6).verdict
    # Each entry as the API judges it, with what it measured against its limit; ``overall`` last, without one.
    assert printed == [(e.name, "PASS" if e.passed else "FAIL", e.describe()) for e in v] + [("overall", "FAIL", "")]
    assert v.passed is False and v.failed
    assert "more with --all" in text and "base_drift" not in text
    assert main([*args, "--all"]) == 1
    assert "base_drift" in capsys.readouterr().out


def test_a_packaged_campaign_runs_by_name(tmp_path, capsys):
    out = tmp_path / "env"
    assert main(["campaign", "run", "paper_envelope", "--runs", "2", "--workers", "1", "--out", str(out)]) == 0
    assert "2 runs" in capsys.readouterr().out and (out / "runs.parquet").is_file()
    assert main(["campaign", "run", "no_such_campaign"]) == 2
    packaged = (
        "envelope_flight, envelope_flight_rigid, envelope_improved, envelope_sole_pad, mass_properties, paper_envelope"
    )
    assert f"packaged: {packaged}" in capsys.readouterr().err
