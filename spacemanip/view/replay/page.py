"""The replay's HTML page: the scene's data and three.js inlined into one file that opens with no server.

three.js r170 (``three@0.170.0``) is vendored in ``vendor/``: its
``build/three.module.min.js``, ``examples/jsm/controls/OrbitControls.js`` and
``LICENSE`` (MIT), unchanged, as ``npm pack three@0.170.0`` delivers them.
r170 is the last release whose minified module build is one file (r171
splits it in two, which a data: URL cannot import relatively).  The page
maps the bare ``three`` import to a data: URL of that file with an import
map, so the browser loads nothing from anywhere.
"""

from __future__ import annotations

import base64
import json
import os
from importlib.resources import files
from pathlib import Path
from typing import Any

from spacemanip.view.replay.scene import scene_data

__all__ = ["THREE_VERSION", "replay_html", "write_replay"]

THREE_VERSION = "0.170.0"


def _vendored(name: str) -> str:
    return base64.b64encode((files("spacemanip.view.replay") / "vendor" / name).read_bytes()).decode("ascii")


def replay_html(result: Any, title: str = "") -> str:
    """The replay page of ``result`` as one HTML string (about 1 MB: three.js is most of it).

    Parameters
    ----------
    result
        A run (:class:`spacemanip.Result`).
    title
        The page's heading (default: the scenario in a line).
    """
    data = json.dumps(scene_data(result, title), separators=(",", ":"), allow_nan=False)
    page = (files("spacemanip.view.replay") / "page.html").read_text(encoding="utf-8")
    # "</" inside a script element would end it: JSON allows "<\/" for the same text.
    return (
        page.replace("__THREE__", _vendored("three.module.min.js"))
        .replace("__ORBIT__", _vendored("OrbitControls.js"))
        .replace("__SCENE__", data.replace("</", "<\\/"))
    )


def write_replay(result: Any, path: str | Path, title: str = "") -> Path:
    """Write the replay of ``result`` to ``path`` (an ``.html`` file); return the path.

    Written to a temporary name beside it and renamed into place, so a reader
    never opens half a page.

    Parameters
    ----------
    result
        A run (:class:`spacemanip.Result`).
    path
        The HTML file to write.
    title
        The page's heading (default: the scenario in a line).
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"replay: {path} is a folder; give a file name such as {path / 'replay.html'}")
    if not path.parent.is_dir():
        raise ValueError(f"replay: {path.parent} is not a folder")
    html = replay_html(result, title)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(html, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
