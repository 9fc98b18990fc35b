"""The one reader of every TOML file: a user's (parameters, scenarios, gains, campaigns), checked before it is
read, and the packaged ones in ``spacemanip/data``."""

from __future__ import annotations

import copy
import functools
import os
import stat
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

__all__ = ["MAX_TOML_BYTES", "read_default", "read_toml"]

MAX_TOML_BYTES = 1 << 20  # a parameter, gains or campaign file is a few kB; a MiB is far past any real one


def read_toml(path: str | Path) -> dict[str, Any]:
    """A user's TOML file, or a ``ValueError`` naming the file and what is wrong with it.

    The one reader of every user file (parameters, scenarios, gains, campaigns): it refuses what is not a
    regular file (a folder, a FIFO that would block, a device such as ``/dev/zero`` that never ends) and a
    file larger than ``MAX_TOML_BYTES``, before reading it; a syntax error names the line.

    Parameters
    ----------
    path
        The file.

    Examples
    --------
    >>> read_toml("/")
    Traceback (most recent call last):
    ...
    ValueError: /: is a folder, not a TOML file
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path: expected a file name, got {type(path).__name__} {path!r}")
    path = Path(path)
    try:
        # O_NONBLOCK: opening a FIFO does not wait for a writer; fstat of what was opened, not of the name,
        # so nothing can be swapped in between the check and the read.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except OSError as exc:
        raise ValueError(f"{path}: cannot be read ({exc.strerror})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise ValueError(f"{path}: is a folder, not a TOML file")
        if not stat.S_ISREG(info.st_mode):
            raise ValueError(f"{path}: not a regular file (a FIFO, a device or a socket), not a TOML file")
        if info.st_size > MAX_TOML_BYTES:
            raise ValueError(
                f"{path}: {info.st_size} bytes, larger than a TOML file of settings can be ({MAX_TOML_BYTES} bytes)"
            )
        with os.fdopen(os.dup(fd), "rb") as f:
            data = f.read(MAX_TOML_BYTES + 1)
    except OSError as exc:
        raise ValueError(f"{path}: cannot be read ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(data) > MAX_TOML_BYTES:  # it grew after the check
        raise ValueError(f"{path}: larger than a TOML file of settings can be ({MAX_TOML_BYTES} bytes)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ValueError(f"{path}: not valid TOML (nested too deeply)") from None


def read_default(name: str) -> dict[str, Any]:
    """One of the TOML files shipped in ``spacemanip/data`` (a fresh copy: the caller may change it).

    Parameters
    ----------
    name
        Its file name, e.g. ``"paper.toml"``.
    """
    return copy.deepcopy(read_default_once(name))


@functools.cache
def read_default_once(name: str) -> dict[str, Any]:
    """A packaged TOML file, read once (shared: never change it; :func:`read_default` gives a copy)."""
    return tomllib.loads(resources.files("spacemanip.data").joinpath(name).read_text(encoding="utf-8"))
