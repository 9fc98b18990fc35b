"""Reading a file the toolkit did not just make: bounded in kind, size, time and depth.

Every file the toolkit reads back (a saved run's record and series, a campaign's stamp, chunks, rows and
retained series, a cached model library, a user's TOML file) comes through :func:`read_bytes`: it is opened
without waiting (a FIFO never blocks the open), must be a regular file once opened (a symbolic link to a
device is refused by what it points to), and is read with a size bound and a time bound.  :func:`read_json`
adds a depth bound before parsing, so that no record can raise ``RecursionError``.  Each refusal is a
``ValueError`` of one line that names the file.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
import time
from pathlib import Path
from typing import Any

__all__ = ["MAX_JSON_DEPTH", "READ_SECONDS", "file_sha256", "read_bytes", "read_json"]

READ_SECONDS = 60.0  # a local file of the sizes below reads in well under a second; a minute means a stalled mount
MAX_JSON_DEPTH = 64  # a run's record nests 4 levels, a campaign's 3: 64 is far past any record the toolkit writes
_BLOCK = 1 << 20


def read_bytes(path: str | Path, limit: int, what: str = "file") -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them, read within :data:`READ_SECONDS`.

    Parameters
    ----------
    path
        The file.
    limit
        The most bytes a genuine file of its kind holds; a larger one is refused.
    what
        What the file should be, as a refusal names it (``"run's record"``, ``"cached library"``, ...).

    Raises
    ------
    FileNotFoundError
        When there is no such file.
    ValueError
        A folder, a FIFO, a device or a socket (whatever a link points to), a file over ``limit`` bytes, one
        that grows while read, or a read that stalls past the time bound.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise ValueError(f"{path}: cannot be read as a {what} ({exc.strerror})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise ValueError(f"{path}: is a folder, not a {what}")
        if not stat.S_ISREG(info.st_mode):
            raise ValueError(f"{path}: not a regular file (a FIFO, a device or a socket), not a {what}")
        if info.st_size > limit:
            raise ValueError(f"{path}: {info.st_size:,} bytes, larger than a {what} can be ({limit:,} bytes)")
        start, parts, total = time.monotonic(), [], 0
        while True:
            block = os.read(fd, min(_BLOCK, limit + 1 - total))
            if not block:
                break
            parts.append(block)
            total += len(block)
            if total > limit:
                raise ValueError(f"{path}: grew past {limit:,} bytes while read, larger than a {what} can be")
            if time.monotonic() - start > READ_SECONDS:
                raise ValueError(f"{path}: reading it took over {READ_SECONDS:g} s (a stalled file system?)")
    except OSError as exc:
        raise ValueError(f"{path}: cannot be read as a {what} ({exc.strerror})") from None
    finally:
        os.close(fd)
    return b"".join(parts)


def file_sha256(path: str | Path, limit: int, what: str = "file") -> str:
    """The SHA-256 (hex) of the regular file ``path``, read by :func:`read_bytes` (same bounds, same refusals).

    Parameters
    ----------
    path, limit, what
        As :func:`read_bytes`'s.
    """
    return hashlib.sha256(read_bytes(path, limit, what)).hexdigest()


def json_depth(text: str) -> int:
    """How deep the brackets of the JSON ``text`` nest (those inside strings not counted).

    Parameters
    ----------
    text
        JSON text.

    Examples
    --------
    >>> json_depth('{"a": [1, {"b": "[[["}]}')
    3
    """
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def read_json(path: str | Path, limit: int, what: str = "record") -> Any:
    """The JSON file ``path`` parsed: read by :func:`read_bytes`, UTF-8, nested at most :data:`MAX_JSON_DEPTH`.

    Parameters
    ----------
    path, limit, what
        As :func:`read_bytes`'s.

    Raises
    ------
    FileNotFoundError
        When there is no such file.
    ValueError
        What :func:`read_bytes` refuses, text that is not UTF-8 or not JSON, or nesting past the bound.
    """
    data = read_bytes(path, limit, what)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a {what} (not UTF-8 text: {exc.reason} at byte {exc.start})") from None
    if (depth := json_depth(text)) > MAX_JSON_DEPTH:
        raise ValueError(f"{path}: not a {what} (nested {depth} deep, more than {MAX_JSON_DEPTH})")
    try:
        return json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ValueError(f"{path}: not a {what} (not valid JSON: {exc})") from None
