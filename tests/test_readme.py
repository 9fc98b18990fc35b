"""The README's code, run as it stands in the README (extracted, not copied): its Python and its command line
print what it says they print; every command it only shows parses (a ``spacemanip`` line) or names a target
(a ``make`` line); its links and its picture exist."""

from __future__ import annotations

import contextlib
import io
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from spacemanip.cli import build_parser, main

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")
FENCE = re.compile(r"^```(\w*)\n(.*?)^```\n(?:\nprints\n\n```text\n(.*?)^```\n)?", re.M | re.S)
BLOCKS = [(m.group(1), m.group(2), m.group(3)) for m in FENCE.finditer(README)]


def _blocks(kind: str) -> list[tuple[str, str | None]]:
    return [(code, prints) for lang, code, prints in BLOCKS if lang == kind]


def test_the_readme_is_a_start_page():
    assert README.count("\n") < 150
    assert {lang for lang, _, _ in BLOCKS} == {"python", "console", "sh"}, "a block no test reads"
    assert len(_blocks("python")) == 1 and len(_blocks("console")) == 1


@pytest.mark.parametrize("code", [c for c, _ in _blocks("python")], ids=["python"])
def test_the_python_block_prints_what_the_readme_says(code):
    import matplotlib

    matplotlib.use("Agg")
    prints = dict(_blocks("python"))[code]
    assert prints, "the Python block is followed by what it prints"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {"__name__": "readme"})
    assert out.getvalue() == prints


@pytest.mark.parametrize("session", [c for c, _ in _blocks("console")], ids=["console"])
def test_the_command_line_block_prints_what_the_readme_says(session, capsys):
    commands = re.split(r"^\$ ", session, flags=re.M)[1:]
    assert commands
    for command in commands:
        line, _, expected = command.partition("\n")
        args = shlex.split(line)
        assert args[0] == "spacemanip"
        code = main(args[1:])
        assert capsys.readouterr().out == expected
        assert code == (0 if "overall                                  PASS" in expected else 1)


def _shown_commands() -> list[str]:
    lines = []
    for code, _ in _blocks("sh"):
        lines += [ln.split("#")[0].strip() for ln in code.splitlines() if ln.split("#")[0].strip()]
    return lines


@pytest.mark.parametrize("line", _shown_commands())
def test_every_shown_command_exists(line):
    """Shown, not run (a cluster, the whole suite, minutes of campaign): each parses or names a Makefile target."""
    args = shlex.split(line)
    if args[0] == "spacemanip":
        build_parser().parse_args(args[1:])  # SystemExit on an option that does not exist
    elif args[0] == "make":
        targets = re.findall(r"^([\w-]+):", (ROOT / "Makefile").read_text(encoding="utf-8"), flags=re.M)
        assert set(args[1:]) <= set(targets), line
    else:
        assert args[0] == "dask" and args[1] in ("scheduler", "worker"), f"a command no test checks: {line}"


def test_links_and_the_picture_exist(tmp_path):
    for target in re.findall(r"\]\(([^)#]+)\)", README):
        if "://" not in target:
            assert (ROOT / target).exists(), target
    picture = re.search(r"!\[[^\]]*\]\(([^)]+)\)", README).group(1)
    assert (ROOT / picture).is_file()
    drawn = tmp_path / "figure.png"
    subprocess.run([sys.executable, str(ROOT / "docs" / "readme_figure.py"), str(drawn)], check=True, cwd=tmp_path)
    assert drawn.stat().st_size > 10_000
