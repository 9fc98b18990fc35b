"""The model's build: a library is kept only once it loads and answers, a poisoned cache heals, the split C files
are what derive/ writes, and a wheel's own library is used only for the sources it was built from."""

from __future__ import annotations

import os
import stat
import subprocess
import sys

import pytest

from spacemanip.model import backend
from spacemanip.model.library_build import (
    PORTABLE_CFLAGS,
    answers_known_call,
    build_key,
    build_library,
    library_sources,
)

FAKE_CC = """#!/bin/sh
# A compiler that exits 0 and writes garbage where it was asked to write.
while [ $# -gt 0 ]; do
  if [ "$1" = "-o" ]; then shift; printf 'not an object file' > "$1"; fi
  shift
done
exit 0
"""


@pytest.fixture
def fake_cc(tmp_path):
    path = tmp_path / "fake-cc"
    path.write_text(FAKE_CC)
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


def _simulate(env: dict) -> subprocess.CompletedProcess:
    code = "import sys, spacemanip.cli; sys.exit(spacemanip.cli.main(['simulate', '--quiet', '--duration', '0.6']))"
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300, cwd="/")


@pytest.mark.skipif(backend.compiler() is None, reason="needs a C compiler")
def test_the_known_call_tells_a_library_from_garbage(tmp_path):
    assert answers_known_call(backend.compiled_library()) is None
    garbage = tmp_path / "garbage.so"
    garbage.write_bytes(b"not an ELF file")
    assert "does not load" in answers_known_call(garbage)


def test_a_compiler_that_writes_garbage_leaves_nothing_behind(tmp_path, fake_cc):
    sources, _ = library_sources(backend.GENERATED, backend.NATIVE)
    target = tmp_path / "lib" / "model.so"
    with pytest.raises(RuntimeError, match=rf"the library {fake_cc} built is not usable: it does not load.*\$CC"):
        build_library(sources, [backend.GENERATED, backend.NATIVE], target, cc=str(fake_cc), progress=None)
    assert list((tmp_path / "lib").iterdir()) == []  # no library, no scratch folder


def test_a_poisoned_cache_is_removed_and_rebuilt_once_then_the_error_names_the_compiler(tmp_path, fake_cc, monkeypatch):
    """What an older version left when its compiler wrote garbage: a broken library stamped with its own hash."""
    monkeypatch.setenv("SPACEMANIP_CACHE", str(tmp_path / "cache"))
    target = backend._cache_target()
    target.parent.mkdir(parents=True)
    target.write_bytes(b"garbage that an older build stamped")
    target.with_suffix(".so.sha256").write_text(backend._sha256(target) + "\n")
    env = {**os.environ, "SPACEMANIP_CACHE": str(tmp_path / "cache"), "CC": str(fake_cc)}
    done = _simulate(env)
    assert done.returncode == 2, done.stderr
    assert f"the cached library {target} is not usable (it does not load" in done.stderr
    assert done.stderr.count("compiling the generated model") == 1  # rebuilt once, not in a loop
    assert f"the library {fake_cc} built is not usable" in done.stderr and "Traceback" not in done.stderr
    assert not target.exists() and not target.with_suffix(".so.sha256").exists()  # nothing stamped: next run retries


def test_the_generated_model_is_split_into_translation_units_that_derive_wrote():
    manifest = backend.manifest()
    sources = manifest["sources"]
    assert len([s for s in sources if not s.endswith("_lanes.c")]) >= 2
    for name in [*sources, *manifest["headers"]]:
        assert (backend.GENERATED / name).is_file()
        assert name in manifest["files"]  # hashed by derive, so derive-check covers it
    exported = {n for n in manifest["functions"] if "_lanes" not in n}
    text = "".join((backend.GENERATED / s).read_text() for s in sources)
    for name in exported:  # each function in exactly one file
        assert text.count(f"CASADI_SYMBOL_EXPORT int {name}(const casadi_real** arg") == 1, name


def test_a_wheels_library_is_used_only_for_its_own_sources(tmp_path, monkeypatch):
    sources, headers = library_sources(backend.GENERATED, backend.NATIVE)
    lib = backend.manifest()["library"]
    monkeypatch.setattr(backend, "SHIPPED", tmp_path)
    assert backend.shipped_library() is None  # a checkout ships nothing
    (tmp_path / f"{lib}.so").write_bytes(b"stand-in")
    (tmp_path / f"{lib}.key").write_text(build_key(sources, headers, PORTABLE_CFLAGS, host=False) + "\n")
    assert backend.shipped_library() == tmp_path / f"{lib}.so"
    (tmp_path / f"{lib}.key").write_text("0" * 16 + "\n")  # built from other sources: the cache serves
    assert backend.shipped_library() is None
    # The key is the sources' and the flags', not the machine's (a wheel travels), unlike the cache's.
    assert build_key(sources, headers, PORTABLE_CFLAGS, host=False) != build_key(sources, headers, PORTABLE_CFLAGS)


@pytest.mark.skipif(backend.compiler() is None, reason="needs a C compiler")
def test_a_shipped_library_that_does_not_load_gives_way_to_the_cache(tmp_path, monkeypatch, capsys):
    sources, headers = library_sources(backend.GENERATED, backend.NATIVE)
    lib = backend.manifest()["library"]
    cached = backend._cached_library()  # the suite's own, already built
    (tmp_path / f"{lib}.so").write_bytes(b"a wheel's library, damaged on disk")
    (tmp_path / f"{lib}.key").write_text(build_key(sources, headers, PORTABLE_CFLAGS, host=False) + "\n")
    monkeypatch.setattr(backend, "SHIPPED", tmp_path)
    backend.compiled_library.cache_clear()
    try:
        assert backend.compiled_library() == tmp_path / f"{lib}.so"
        loaded = backend.library.__wrapped__()  # not the process's loaded one: a fresh look
        assert loaded._name == str(cached)
        assert "is not usable (it does not load" in capsys.readouterr().err
    finally:
        monkeypatch.undo()
        backend.compiled_library.cache_clear()
    assert backend.compiled_library() == cached
