"""The optional layers: ``pip install spacemanip`` runs ``simulate``; a command whose extra is missing names it."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

from spacemanip.cli import EXTRAS

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def _without(modules: tuple[str, ...], argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    """The command line with ``modules`` made unimportable, as an install without their extras has them."""
    block = ", ".join(f"{m!r}: None" for m in modules)
    code = f"import sys; sys.modules.update({{{block}}}); from spacemanip.cli import main; sys.exit(main({argv!r}))"
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd, timeout=600)


def _name(requirement: str) -> str:
    return requirement.split("[")[0].split(">")[0].split("=")[0].split("<")[0].strip().lower()


def test_the_extras_are_what_the_command_line_names_and_the_tests_install():
    extras = PYPROJECT["optional-dependencies"]
    core = {_name(r) for r in PYPROJECT["dependencies"]}
    assert {"control", "salib"}.isdisjoint(core), core  # the gain design's and the Sobol design's only
    assert set(EXTRAS.values()) <= extras.keys()
    test = {_name(r) for r in extras["test"]}
    for name in ("tune", "campaign", "dask", "fmu", "video", "derive"):
        missing = {_name(r) for r in extras[name]} - test
        assert not missing, f"[test] does not pull [{name}]'s {missing}"


def test_simulate_runs_without_the_optional_layers(tmp_path):
    done = _without(("control", "SALib", "dask", "distributed"), ["simulate", "--quiet", "--duration", "0.6"], tmp_path)
    assert done.returncode in (0, 1), done.stderr  # a verdict, passed or failed: the run ran
    assert "touchdown" in done.stdout


def test_tune_without_python_control_names_its_extra_in_one_line(tmp_path):
    done = _without(("control",), ["tune", "--check"], tmp_path)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [
        "spacemanip tune: needs control, which is not installed: pip install 'spacemanip[tune]'"
    ]


def test_a_sobol_campaign_without_salib_names_its_extra_before_its_folder_exists(tmp_path):
    path = tmp_path / "sobol.toml"
    path.write_text(
        '[campaign]\nruns = 16\nseed = 3\ndesign = "sobol"\n\n[dispersions]\n'
        '"surface.stiffness" = { dist = "loguniform", low = 1e3, high = 1e5 }\n'
    )
    done = _without(("SALib",), ["campaign", "run", str(path), "--out", str(tmp_path / "out")], tmp_path)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [
        "spacemanip campaign: needs SALib, which is not installed: pip install 'spacemanip[campaign]'"
    ]
    assert not (tmp_path / "out").exists()
