"""The wheel's build step: compile the model's library into the package, so an install starts in seconds.

``pip wheel .`` (and ``pip install .`` from a source tree or an sdist) runs
``build_py`` and then compiles ``generated/`` and the native drivers with
:data:`spacemanip.model.library_build.PORTABLE_CFLAGS` (no ``-march=native``: a
wheel travels to other machines of its platform) into
``spacemanip/compiled/``, with the key of its sources beside it; the run time
uses it while the key matches and otherwise builds into its cache.  The
wheel is then a platform wheel tagged ``py3-none-<platform>``: the library
is loaded through ctypes and uses no symbol of Python's, so one wheel serves
every Python the project supports (``requires-python``); ``auditwheel
repair`` (``make wheel-check``) then turns ``linux_*`` into the manylinux
tag the library's symbols allow.  Its compile prints a line per C file on
standard error, which pip shows with ``-v`` and ``python -m build`` always.  With no C compiler, or with
``SPACEMANIP_NO_PREBUILT=1``, the wheel is built without it (the run time
compiles on first use, or falls back to the serialized functions).  An
editable install (``pip install -e``) uses the cache, never this step.
Everything else is in ``pyproject.toml``.
"""

from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.bdist_wheel import bdist_wheel
from setuptools.command.build_py import build_py
from setuptools.dist import Distribution

ROOT = Path(__file__).resolve().parent


def _library_build():
    # By path: importing the package would import numpy and CasADi, which the build's environment lacks.
    path = ROOT / "spacemanip" / "model" / "library_build.py"
    spec = importlib.util.spec_from_file_location("_spacemanip_library_build", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


class BuildWithLibrary(build_py):
    """``build_py``, then the model's library compiled into the build's ``spacemanip/compiled/``."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False) or os.environ.get("SPACEMANIP_NO_PREBUILT") == "1":
            return
        lb = _library_build()
        if lb.compiler() is None:
            print("spacemanip: no C compiler: the wheel carries no compiled model", file=sys.stderr)
            return
        generated, native = ROOT / "generated", ROOT / "spacemanip" / "run" / "native"
        sources, headers = lb.library_sources(generated, native)
        library = json.loads((generated / "MANIFEST.json").read_text(encoding="utf-8"))["library"]
        out = Path(self.build_lib) / "spacemanip" / "compiled"
        variants = lb.variant_builds(generated, native)  # the gimbal's drivers, beside the paper's
        lb.build_library(sources, [generated, native], out / f"{library}.so", lb.PORTABLE_CFLAGS, variants=variants)
        key = lb.build_key(sources, headers, lb.PORTABLE_CFLAGS, host=False)
        (out / f"{library}.key").write_text(key + "\n", encoding="utf-8")


class BinaryDistribution(Distribution):
    """A distribution with a compiled library inside: its wheel is tagged for the platform, not ``any``."""

    def has_ext_modules(self) -> bool:
        return True


class WheelForEveryPython(bdist_wheel):
    """A platform wheel for any Python 3: the library inside is loaded through ctypes, not imported."""

    def get_tag(self) -> tuple[str, str, str]:
        _, _, platform = super().get_tag()
        return "py3", "none", platform


setup(cmdclass={"build_py": BuildWithLibrary, "bdist_wheel": WheelForEveryPython}, distclass=BinaryDistribution)
