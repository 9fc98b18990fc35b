"""``make plant``: the plant as C libraries, and the paper's case as a file a C program reads.

``python -m spacemanip.hil.build --out DIR [--case FILE]`` compiles ``generated/`` and the driver
(``spacemanip/run/native/``: ``plant_api.c`` and the steps it is made of, whose API ``sm_plant.h`` declares) into
``DIR/libspacemanip_plant.a`` and ``.so`` with the headers beside them, using the compiler and flags of the
run time's own build (:data:`spacemanip.model.library_build.CFLAGS`), so that a C program linked with them computes what
:func:`spacemanip.simulate` computes.  ``--case`` also writes the paper's case (:func:`write_case`).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

from spacemanip.config.gains import Gains
from spacemanip.config.scenario import Scenario
from spacemanip.model.backend import NATIVE
from spacemanip.model.layout import GENERATED, manifest, variant
from spacemanip.model.library_build import CFLAGS, PLANT_HEADERS, build_key, compile_objects, compiler, library_sources
from spacemanip.run.case import prepare

__all__ = ["build_plant", "write_case"]

LIBRARY = "spacemanip_plant"


def build_plant(out: Path) -> tuple[Path, Path]:
    """Compile the plant into ``out/lib<LIBRARY>.a`` and ``.so`` (and copy its headers there); return both.

    The C files compile in parallel; when ``out`` already holds the build of
    the same sources, headers and flags (its ``.build-key``), nothing is
    rebuilt.

    Parameters
    ----------
    out
        The folder (created).
    """
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (tried $CC, cc, gcc)")
    out.mkdir(parents=True, exist_ok=True)
    sources, headers = library_sources(GENERATED, NATIVE)
    static, shared = out / f"lib{LIBRARY}.a", out / f"lib{LIBRARY}.so"
    names = [*PLANT_HEADERS, "closed_loop_layout.h", *manifest()["headers"]]  # ours, then the generated
    stamp = out / ".build-key"
    key = build_key(sources, headers, CFLAGS) + " " + cc
    if static.exists() and shared.exists() and stamp.exists() and stamp.read_text().strip() == key:
        if all((out / n).exists() for n in names):
            return static, shared
    stamp.unlink(missing_ok=True)
    objects = [str(o) for o in compile_objects(sources, [GENERATED, NATIVE], out, CFLAGS, cc)]
    static.unlink(missing_ok=True)
    subprocess.run(["ar", "rcs", str(static), *objects], check=True)
    subprocess.run([cc, *CFLAGS, "-shared", *objects, "-o", str(shared), "-lm"], check=True)
    for name in names:
        shutil.copyfile(NATIVE / name if (NATIVE / name).exists() else GENERATED / name, out / name)
    stamp.write_text(key + "\n")
    return static, shared


def write_case(path: Path, scenario: Scenario | None = None, gains: Gains | None = None) -> None:
    """Write a case as ``name count values…`` lines: what a C program needs to run it with the paper's controller.

    Lines: ``n_samples``, ``per_ctrl``, ``n_sub``, ``aligned``, ``h_s``, ``p``, ``surface``, ``control``,
    ``limits``, ``x0``, ``cstate0``; values printed to round-trip exactly (17 significant digits).

    Parameters
    ----------
    path
        The file.
    scenario, gains
        The case (the paper's when None) and its gains (the defaults when None), checked as
        :func:`spacemanip.run.case.prepare` checks every run.
    """
    case = prepare(scenario, gains)
    variant(case.robot.variant.axes, part="the plant library's case file", needs="none")
    robot, c = case.robot, case.inputs()
    entries = {
        "n_samples": [c.n_samples],
        "per_ctrl": [c.per_ctrl],
        "n_sub": [c.n_sub],
        "aligned": [int(robot.aligned_geometry)],
        "h_s": [c.h_s],
        "p": c.p,
        "surface": c.surface,
        "control": c.control,
        "limits": c.limits,
        "x0": c.x0,
        "cstate0": c.cstate0,
    }
    lines = [f"{name} {len(v)} " + " ".join(repr(float(a)) for a in v) for name, v in entries.items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    """Build the plant libraries (and write the paper's case)."""
    ap = argparse.ArgumentParser(prog="python -m spacemanip.hil.build", description=__doc__)
    ap.add_argument("--out", type=Path, required=True, help="folder for the libraries and headers")
    ap.add_argument("--case", type=Path, help="also write the paper's case to this file")
    args = ap.parse_args(argv)
    static, shared = build_plant(args.out)
    print(f"plant: {static} and {shared}")
    if args.case:
        write_case(args.case)
        print(f"case: {args.case}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
