"""The one schema of every setting: its data is the packaged files, a key is its TOML lines, nothing else."""

from __future__ import annotations

import math

import pytest

import spacemanip.config.schema as schema
from spacemanip import Scenario, load_gains, load_params
from spacemanip.config.keys import key_reference
from spacemanip.config.toml_reader import read_default, read_default_once


@pytest.fixture
def data(monkeypatch):
    """The packaged files as the schema reads them, changeable for one test (the caches cleared both ways)."""
    files = {name: read_default(name) for name in ("paper.toml", "scenario.toml", "gains.toml", "bounds.toml")}
    caches = (schema._schema, schema._defaults, schema.sections)

    def clear():
        for cache in caches:
            cache.cache_clear()

    monkeypatch.setattr(schema, "read_default_once", lambda name: files[name])
    clear()
    yield files
    monkeypatch.undo()
    clear()


def test_each_file_reads_back_what_it_writes_in_its_own_units():
    for file, name in schema.FILES.items():
        defaults = read_default(name)
        defaults.pop("report", None)
        code = schema.read(file, {})
        back = schema.write(file, code)
        assert back.keys() == defaults.keys()
        for key, value in schema.flat(back).items():
            want = schema.flat(defaults)[key]
            if key.endswith("_deg"):  # radians and back: to the last bit or two
                assert value == pytest.approx(want, rel=1e-15, abs=1e-15), key
            else:
                assert value == want, key  # exact where nothing is converted


def test_degrees_in_the_files_are_radians_in_the_code():
    assert load_params().link1.angle_limits == (math.radians(-45.0), math.radians(45.0))
    assert Scenario.paper().surface.inclination == math.radians(10.0)
    assert load_gains().travel_rotary_margin == math.radians(2.0)
    assert {s.key for s in schema.settings("scenario") if s.degrees} >= {"surface.inclination_deg", "initial_rate_deg"}


def test_a_key_added_to_the_data_files_alone_is_read_checked_bounded_and_listed(data):
    data["paper.toml"]["compliance"]["axes"] = 1
    data["bounds.toml"]["paper"]["compliance"]["axes"] = {
        "min": 1,
        "max": 2,
        "unit": "",
        "why": "one hinge (the paper's) or two",
    }
    axes = schema.setting("paper", "compliance.axes")
    assert (axes.check, axes.default, axes.low, axes.high) == ("whole", 1, 1, 2)
    assert schema.read("paper", {"compliance.axes": 2})["compliance.axes"] == 2
    with pytest.raises(ValueError, match=r"compliance\.axes: expected a whole number in \[1, 2\], got 3"):
        schema.read("paper", {"compliance.axes": 3})
    listed = {k.key: k for k in key_reference("compliance")}
    assert listed["compliance.axes"].bound == "expected a whole number in [1, 2]"


def test_a_relation_in_the_data_is_checked_with_the_keys_it_names(data):
    data["bounds.toml"]["scenario"]["initial_gap"]["below"] = "desired_force"  # a nonsense rule, to see it bite
    with pytest.raises(ValueError, match=r"initial_gap: must be < desired_force \(0\.001 N\), got 0\.005"):
        schema.read("scenario", {"desired_force": 0.001})


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["bounds.toml"]["scenario"]["surface"]["stiffness"].update(minimum=0), "unknown field minimum"),
        (lambda d: d["bounds.toml"]["scenario"]["surface"].update(wetness={"why": "?"}), "surface.wetness is not"),
        (lambda d: d["bounds.toml"]["scenario"]["push_rise"].update(below="push_time"), "names push_time, not a key"),
        (lambda d: d["bounds.toml"]["paper"]["link2"]["mass"].update(check="heavy"), "unknown check 'heavy'"),
    ],
)
def test_a_mistake_in_the_schemas_data_is_named_on_load(data, edit, message):
    edit(data)
    with pytest.raises(RuntimeError, match=message):
        schema.settings("paper")


def test_the_real_data_loads_as_the_package_ships_it():
    assert read_default_once("bounds.toml") is read_default_once("bounds.toml")  # read once, shared
    assert len(schema.settings("paper")) >= 40 and len(schema.settings("gains")) == 15
