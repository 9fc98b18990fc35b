"""The C files one by one: each ``tests/native/test_*.c`` compiled with the driver files it names and run.

A test file names what it links on its ``sources:`` line (``-``: nothing; a file it includes for its
static functions is not linked again); ``check.h`` is its harness, and it exits non-zero when a check
fails, printing where.  Each is compiled for every variant the drivers are built for (``-DSM_AXES``:
the state's and stops' sizes).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from spacemanip.model.backend import GENERATED, NATIVE
from spacemanip.model.layout import VARIANTS
from spacemanip.model.library_build import compiler

TESTS = Path(__file__).parent / "native"
UNITS = sorted(TESTS.glob("test_*.c"))


def _linked(test: Path) -> list[Path]:
    line = re.search(r"sources:([^\n*]*)", test.read_text(encoding="utf-8"))
    assert line, f"{test.name}: no 'sources:' line"
    return [NATIVE / name for name in line[1].split() if name != "-"]


@pytest.mark.skipif(compiler() is None, reason="no C compiler")
@pytest.mark.parametrize("axes", sorted(VARIANTS))
@pytest.mark.parametrize("test", UNITS, ids=[t.stem for t in UNITS])
def test_a_c_file_passes_its_unit_tests(test, axes, tmp_path):
    exe = tmp_path / test.stem
    include = [f"-I{d}" for d in (TESTS, NATIVE, GENERATED)]
    command = [compiler(), "-O2", "-Wall", "-Wextra", f"-DSM_AXES={axes}", *include, str(test)]
    built = subprocess.run([*command, *map(str, _linked(test)), "-lm", "-o", str(exe)], capture_output=True, text=True)
    assert built.returncode == 0, built.stderr
    ran = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert ran.returncode == 0, ran.stderr + ran.stdout
    assert re.fullmatch(r"\d+ checks, 0 failed\n", ran.stdout), ran.stdout


def test_every_c_file_of_the_drivers_has_its_unit_tests_or_a_reason():
    """A driver file is tested on its own here, or it needs the generated model and is tested through runs."""
    # Files made of calls to the generated model: whole runs test them (test_compiled_loop, test_hil, ...).
    through_runs = {"compliant_steps.c", "compliant_loop.c", "lanes.c", "plant_api.c", "fmu.c"}
    tested = {f.name for t in UNITS for f in _linked(t)} | {
        name for t in UNITS for name in re.findall(r'#include "(\w+\.c)"', t.read_text(encoding="utf-8"))
    }
    rigid = {f.name for f in NATIVE.glob("rigid*.c")}  # the rigid model's stages: test_rigid_contact's runs
    untested = {f.name for f in NATIVE.glob("*.c")} - tested - through_runs - rigid
    assert not untested, f"C files with no unit test in tests/native/ and no reason here: {sorted(untested)}"
