"""Parameter loading and validation (issue: foundation, item 2)."""

from __future__ import annotations

import math

import pytest

from spacemanip import load_params
from spacemanip.config.schema import settings


def test_defaults_are_table_1():
    p = load_params()
    assert p.main_body.mass == 328.0
    assert p.main_body.inertia == (138.0, 65.0, 134.0)
    assert p.link1.mass == 1.70
    assert p.link1.inertia == (0.00362, 0.00441, 0.00362)
    assert p.link2.mass == 2.86
    assert p.link2.inertia == (0.0337, 0.0337, 0.00418)


def test_box_geometry_reproduces_table_1_inertias():
    """The documented box size is the uniform solid with Table 1's main-body inertias (to 0.5 %)."""
    p = load_params()
    a, b, c = p.main_body.size
    m = p.main_body.mass
    box = (m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12)
    for got, want in zip(box, p.main_body.inertia):
        assert got == pytest.approx(want, rel=5e-3)


def test_link_geometry_reproduces_table_1_inertias():
    """Link 2 as a uniform rod r 0.054 m with its documented length has Table 1's moments (to 1 %)."""
    p = load_params()
    length = -p.link2.hinge_position[2]
    r = 0.054
    m = p.link2.mass
    assert m * (3 * r * r + length * length) / 12 == pytest.approx(p.link2.inertia[0], rel=1e-2)
    assert m * r * r / 2 == pytest.approx(p.link2.inertia[2], rel=1e-2)


def test_degrees_are_converted_once():
    p = load_params(**{"compliance.rest_angle_deg": 10.0})
    assert p.compliance.rest_angle == pytest.approx(math.radians(10.0))
    assert p.to_toml_dict()["compliance"]["rest_angle_deg"] == pytest.approx(10.0)


def test_override_and_file(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[main_body]\nmass = 300.0\n[compliance]\nstiffness = 1.5\n")
    p = load_params(f, **{"link2.mass": 3.0})
    assert (p.main_body.mass, p.compliance.stiffness, p.link2.mass) == (300.0, 1.5, 3.0)
    assert p.link1.mass == 1.70


def test_round_trip_through_toml_dict():
    from spacemanip.config.params import params_from_dict

    p = load_params(**{"compliance.rest_angle_deg": 3.0})
    again = params_from_dict(p.to_toml_dict())
    assert again.compliance.rest_angle == pytest.approx(p.compliance.rest_angle, rel=1e-15)
    assert again.main_body == p.main_body and again.link2 == p.link2


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("main_body.mass", -1.0, r"main_body\.mass: must be > 0"),
        ("link1.mass", 0.0, r"link1\.mass: must be > 0"),
        ("link2.mass", float("nan"), r"link2\.mass: must be finite"),
        ("end_effector.mass", float("inf"), r"end_effector\.mass: must be finite"),
        ("main_body.inertia", [1.0, 1.0, 3.0], r"main_body\.inertia: moment \[2\].*triangle inequality"),
        ("link1.inertia", [1.0, -1.0, 1.0], r"link1\.inertia\[1\]: must be > 0"),
        ("link2.inertia", [1.0, 1.0], r"link2\.inertia: expected a list of 3 numbers"),
        ("compliance.stiffness", -0.1, r"compliance\.stiffness: must be >= 0"),
        ("compliance.damping", -1e-3, r"compliance\.damping: must be >= 0"),
        ("main_body.mass", "heavy", r"main_body\.mass: expected a number, got str"),
        ("main_body.mass", True, r"main_body\.mass: expected a number, got bool"),
        ("link1.joint_axis", [0.0, 2.0, 0.0], r"link1\.joint_axis: must be a unit vector, got norm 2"),
        ("link2.stroke", [0.3, 0.1], r"link2\.stroke: lower bound 0\.3 must be < upper bound 0\.1"),
        ("main_body.colour", "grey", r"main_body\.colour: unknown key"),
        ("wheels.mass", 1.0, r"wheels: unknown key"),
    ],
)
def test_bad_values_are_refused(key, value, message):
    with pytest.raises(ValueError, match=message):
        load_params(**{key: value})


def test_bad_file_is_refused(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[main_body]\nmass = -5\n")
    with pytest.raises(ValueError, match=r"main_body\.mass: must be > 0, got -5"):
        load_params(f)
    f.write_text("[main_body\nmass = 1\n")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_params(f)


def test_every_key_has_its_reason_in_the_schema_and_no_data_line_says_another():
    """Each default's reason is ``bounds.toml``'s ``reason``; paper.toml and scenario.toml carry values only, and the
    comments ``spacemanip tune`` writes into gains.toml are the schema's unit and reason, word for word."""
    from importlib import resources

    from spacemanip.config.schema import FILES

    for file in FILES:
        assert not [s.key for s in settings(file) if not s.reason], f"{file}: keys with no reason in bounds.toml"
    for file, name in FILES.items():
        section = ""
        for line in resources.files("spacemanip.data").joinpath(name).read_text(encoding="utf-8").splitlines():
            if line.startswith("["):
                section = line.strip("[] ")
            elif "=" in line and not line.startswith("#") and section != "report":
                key = f"{section}.{line.split('=')[0].strip()}" if section else line.split("=")[0].strip()
                comment = line.partition("#")[2].strip()
                if file != "gains":
                    assert not comment, f"{name}: {key} says its reason on its line; it belongs in bounds.toml"
                else:
                    s = next(s for s in settings(file) if s.key == key)
                    assert comment == (f"{s.unit}: {s.reason}" if s.unit else s.reason), key


