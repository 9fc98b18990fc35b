"""One configuration, one answer: a scenario carries its robot and its gains, from Python as from the command line.

``Scenario.flight()``, a preset, a ``--config`` file (its ``gains`` key) and a design's output name the gains they
fly; ``simulate(scenario)`` flies them unless given others; ``run.json`` and each campaign row record which gains
flew (their content's hash and their file's name).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from spacemanip import Scenario, simulate
from spacemanip.cli import main
from spacemanip.config.gains import load_gains
from spacemanip.config.scenario import preset_file
from spacemanip.outcome.results import Result
from spacemanip.outcome.storage import seal_text

SERIES = ("t", "q", "z", "commands", "force", "force_lateral", "ee_position", "ee_tilt", "slid", "stop_peak")


def test_the_flight_configuration_carries_its_gains_into_simulate():
    """Scenario.flight() names data/flight_gains.toml (tangential Ki = 0); simulate flies it unless given others."""
    flight = Scenario.flight()
    assert flight.gains == load_gains(preset_file("flight").parent / "flight_gains.toml")
    assert flight.gains.tangential_ki == 0.0 and load_gains().tangential_ki > 0.0  # not the default gains
    assert flight.gains.source == "flight_gains.toml" and Scenario.paper().gains.source == "gains.toml"
    short = simulate(flight, duration=0.3)
    assert short.gains == flight.gains and short.scenario.gains == flight.gains
    other = simulate(flight, gains=load_gains(), duration=0.3)  # given others: those fly, and the case says so
    assert other.gains == load_gains() and other.scenario.gains == load_gains()


def test_the_gains_hash_is_of_their_values_not_of_where_they_came_from(tmp_path):
    """A file that sets one key to its default hashes as the defaults; one bit of one gain changes the hash."""
    same = tmp_path / "same.toml"
    same.write_text(f"[force]\nnormal_kp = {load_gains().normal_kp!r}\n")
    assert load_gains(same).digest == load_gains().digest and load_gains(same).source == "same.toml"
    nudged = load_gains(**{"force.normal_kp": np.nextafter(load_gains().normal_kp, 1.0)})
    assert nudged.digest != load_gains().digest and nudged.digest.startswith("sha256:")


def test_a_config_file_names_its_gains_beside_it(tmp_path, capsys):
    """``gains = "FILE"`` in a scenario file: read relative to it, by the API and by --config alike."""
    (tmp_path / "mine_gains.toml").write_text("[force]\nnormal_kp = 0.05\n")
    config = tmp_path / "scenario.toml"
    config.write_text('gains = "mine_gains.toml"\ndesired_force = 2.5\n')
    s = Scenario.from_settings(config)
    assert s.gains.normal_kp == 0.05 and s.gains.source == "mine_gains.toml" and s.desired_force == 2.5
    assert Scenario.from_settings(config, gains=load_gains()).gains == load_gains()  # the caller's win
    out = tmp_path / "run"
    main(["simulate", "--config", str(config), "--duration", "0.3", "--out", str(out), "--quiet"])
    record = json.loads((out / "run.json").read_text())
    assert record["gains"]["force"]["normal_kp"] == 0.05
    assert record["gains_source"] == {"sha256": s.gains.digest, "file": "mine_gains.toml"}
    config.write_text('gains = "missing.toml"\n')
    assert main(["simulate", "--config", str(config), "--duration", "0.3"]) == 2
    err = capsys.readouterr().err.strip()
    assert "missing.toml" in err and len(err.splitlines()) == 1, err
    config.write_text("gains = 3\n")
    with pytest.raises(ValueError, match="gains: expected the path of a gains TOML file"):
        Scenario.from_settings(config)


def test_a_record_whose_gains_do_not_match_their_hash_is_refused(tmp_path):
    """run.json's gains_source.sha256 is checked on load: an edited gain is not believed."""
    r = simulate(Scenario.flight(), duration=0.3)
    r.save(tmp_path / "run")
    back = Result.load(tmp_path / "run")
    assert back.gains == r.gains and back.gains.source == "flight_gains.toml" and back.scenario == r.scenario
    path = tmp_path / "run" / "run.json"
    record = json.loads(path.read_text())
    record["gains"]["force"]["normal_kp"] *= 2.0
    path.write_text(json.dumps(record))  # the seal refuses the edit first
    with pytest.raises(ValueError, match=r"run\.json: its seal is damaged"):
        Result.load(tmp_path / "run")
    record.pop("seal")  # resealed as a forger who knows the plain scheme would: the gains' own hash refuses it
    path.write_bytes(seal_text(json.dumps(record, indent=2)))
    with pytest.raises(ValueError, match=r"gains_source\.sha256"):
        Result.load(tmp_path / "run")


@pytest.mark.parametrize(
    ("preset", "api"), [("paper", Scenario.paper), ("flight", Scenario.flight)], ids=["paper", "flight"]
)
def test_the_api_and_the_command_line_give_the_same_run_bit_for_bit(preset, api, tmp_path):
    """``simulate(Scenario.<preset>())`` and ``spacemanip simulate --preset <preset>``: the whole run, every sample
    of every series equal to the bit, the same gains (hash and file), metrics and verdict."""
    out = tmp_path / preset
    code = main(["simulate", "--preset", preset, "--out", str(out), "--quiet"])
    ours = simulate(api())
    assert code == (0 if ours.verdict.passed else 1)
    theirs = Result.load(out)
    for name in SERIES:
        np.testing.assert_array_equal(getattr(theirs, name), getattr(ours, name), err_msg=name)
    assert theirs.gains == ours.gains and theirs.gains.source == ours.gains.source == api().gains.source
    assert theirs.scenario == ours.scenario and theirs.events == ours.events
    assert list(theirs.verdict) == list(ours.verdict) and theirs.metrics == ours.metrics
    record = json.loads((out / "run.json").read_text())
    assert record["gains_source"] == {"sha256": ours.gains.digest, "file": ours.gains.source}


def test_each_campaign_row_records_the_gains_that_flew(tmp_path):
    """The flight envelope's rows: the flight gains' hash and file name, as Scenario.flight() carries them."""
    from spacemanip.campaign import load_campaign, run_campaign

    store = run_campaign(load_campaign("envelope_flight", runs=2), tmp_path / "c", workers=1, progress=False)
    rows = store.runs()
    assert list(rows.columns[:4]) == ["run", "seed", "gains_sha256", "gains_file"]
    assert set(rows["gains_sha256"]) == {Scenario.flight().gains.digest}
    assert set(rows["gains_file"]) == {"flight_gains.toml"}
    paper = run_campaign(load_campaign("paper_envelope", runs=1), tmp_path / "p", workers=1, progress=False).runs()
    assert list(paper["gains_sha256"]) == [load_gains().digest] and list(paper["gains_file"]) == ["gains.toml"]
