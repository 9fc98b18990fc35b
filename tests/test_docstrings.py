"""The API reference's examples: every public function of ``spacemanip`` (and of its campaigns, keys and metrics)
has an ``Examples`` section, and every docstring example in the package runs as a doctest and prints what it says."""

from __future__ import annotations

import doctest
import importlib
import inspect
import os
import pkgutil

import pytest

import spacemanip

# The public faces: what ``import spacemanip`` exports, and the packages a user imports by name in the guide.
PUBLIC = (
    "spacemanip",
    "spacemanip.campaign",
    "spacemanip.config.keys",
    "spacemanip.model.machine",
    "spacemanip.outcome.metrics",
    "spacemanip.run.simulation",
)


def _modules() -> list[str]:
    names = ["spacemanip"]
    for info in pkgutil.walk_packages(spacemanip.__path__, "spacemanip."):
        names.append(info.name)
    return sorted(names)


def _public_callables():
    for name in PUBLIC:
        module = importlib.import_module(name)
        for attr in module.__all__:
            obj = getattr(module, attr)
            if inspect.isfunction(obj) or (inspect.isclass(obj) and obj.__name__ in ("Robot", "Scenario")):
                yield f"{name}.{attr}", obj


def test_every_public_function_has_an_examples_section():
    missing = [q for q, obj in _public_callables() if "Examples\n--------" not in (inspect.getdoc(obj) or "")]
    assert not missing, missing


@pytest.mark.parametrize("name", [m for m in _modules() if "Examples" in (importlib.util.find_spec(m).origin and
                                  open(importlib.util.find_spec(m).origin, encoding="utf-8").read())])
def test_the_examples_run(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # an example that writes, writes here
    os.environ.setdefault("MPLBACKEND", "Agg")
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = [t for t in finder.find(module, name) if t.examples]
    assert tests, f"{name} has an Examples section but no example"
    for test in tests:
        runner.run(test)
    failed, attempted = runner.summarize(verbose=False)
    assert failed == 0 and attempted > 0, f"{failed} of {attempted} examples failed in {name}"
