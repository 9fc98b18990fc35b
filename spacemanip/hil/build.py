"""``make plant``: the plant as C libraries, and a configuration's case as a file a C program reads.

``python -m spacemanip.hil.build --out DIR [--case FILE] [--preset NAME]`` compiles ``generated/`` and the driver
(``spacemanip/run/native/``: ``plant_api.c`` and the steps it is made of, whose API ``sm_plant.h`` declares) into
``DIR/libspacemanip_plant.a`` and ``.so`` with the headers beside them, using the compiler and flags of the
run time's own build (:data:`spacemanip.model.library_build.CFLAGS`), so that a C program linked with them computes what
:func:`spacemanip.simulate` computes.  A library is built for the compliance variant of the preset
(``compliance.axes``: the flight preset's gimbal is 2): the driver compiled with ``-DSM_AXES=<axes>``, and the copy
of ``sm_plant.h`` beside it defining ``SM_AXES`` so that a program compiled with it has the same sizes.  ``--case``
also writes the preset's case with its own gains (:func:`write_case`).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

from spacemanip.config.gains import Gains
from spacemanip.config.scenario import PRESETS, Scenario
from spacemanip.model.backend import NATIVE
from spacemanip.model.layout import GENERATED, manifest, variant
from spacemanip.model.library_build import (
    CFLAGS,
    DRIVER_SOURCES,
    PLANT_HEADERS,
    build_key,
    compile_objects,
    compiler,
    library_sources,
    variant_builds,
)
from spacemanip.run.case import prepare

__all__ = ["build_plant", "write_case"]

LIBRARY = "spacemanip_plant"


def build_plant(out: Path, axes: int = 1) -> tuple[Path, Path]:
    """Compile the plant of variant ``axes`` into ``out/lib<LIBRARY>.a`` and ``.so`` (its headers beside); return both.

    The model's C compiles as the run time's; the drivers with ``-DSM_AXES=<axes>`` past the paper's one axis
    (:func:`spacemanip.model.library_build.variant_builds`: the sizes and the function names of that variant).  The
    files compile in parallel; when ``out`` already holds the build of the same sources, headers, flags and
    variant (its ``.build-key``), nothing is rebuilt.

    Parameters
    ----------
    out
        The folder (created).
    axes
        ``compliance.axes`` of the configurations the library runs (a C program's case file says its own).

    Raises
    ------
    ValueError
        A variant whose closed loop is not derived.
    """
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (tried $CC, cc, gcc)")
    variant(axes, part="the plant library")  # refused in one line when its closed loop is not derived
    sources, headers = library_sources(GENERATED, NATIVE)
    model = [src for src in sources if src.name not in DRIVER_SOURCES]
    drivers, flags = [src for src in sources if src.name in DRIVER_SOURCES], ()
    if axes != 1:
        (build,) = [b for b in variant_builds(GENERATED, NATIVE) if b.axes == axes]
        drivers, flags = list(build.sources), build.flags
    out.mkdir(parents=True, exist_ok=True)
    static, shared = out / f"lib{LIBRARY}.a", out / f"lib{LIBRARY}.so"
    names = [*PLANT_HEADERS, "closed_loop_layout.h", *manifest()["headers"]]  # ours, then the generated
    stamp = out / ".build-key"
    key = build_key(model + drivers, headers, (*CFLAGS, *flags)) + f" axes={axes} " + cc
    if static.exists() and shared.exists() and stamp.exists() and stamp.read_text().strip() == key:
        if all((out / n).exists() for n in names):
            return static, shared
    stamp.unlink(missing_ok=True)
    (out / "drivers").mkdir(exist_ok=True)  # their objects apart: compiled for the variant
    objects = [str(o) for o in compile_objects(model, [GENERATED, NATIVE], out, CFLAGS, cc)]
    objects += [str(o) for o in compile_objects(drivers, [GENERATED, NATIVE], out / "drivers", (*CFLAGS, *flags), cc)]
    static.unlink(missing_ok=True)
    subprocess.run(["ar", "rcs", str(static), *objects], check=True)
    subprocess.run([cc, *CFLAGS, "-shared", *objects, "-o", str(shared), "-lm"], check=True)
    for name in names:
        shutil.copyfile(NATIVE / name if (NATIVE / name).exists() else GENERATED / name, out / name)
    api = out / "sm_plant.h"  # the library's own header says which variant it is: its program compiles for that one
    api.write_text(
        f"/* make plant: this library is built for compliance.axes = {axes}. */\n"
        f"#ifndef SM_AXES\n#define SM_AXES {axes}\n#endif\n" + api.read_text(encoding="utf-8"),
        encoding="utf-8",
    )
    stamp.write_text(key + "\n")
    return static, shared


def write_case(path: Path, scenario: Scenario | None = None, gains: Gains | None = None) -> None:
    """Write a case as ``name count values…`` lines: what a C program needs to run it with the paper's controller.

    Lines: ``axes`` (the compliance variant: its program must be built for it), ``n_samples``, ``per_ctrl``,
    ``n_sub``, ``aligned``, ``h_s``, ``p``, ``surface``, ``control``, ``limits``, ``x0``, ``cstate0``; values
    printed to round-trip exactly (17 significant digits).

    Parameters
    ----------
    path
        The file.
    scenario, gains
        The case (the paper's when None) and its gains (the scenario's own when None), checked as
        :func:`spacemanip.run.case.prepare` checks every run.
    """
    case = prepare(scenario, gains)
    robot, c = case.robot, case.inputs()
    entries = {
        "axes": [robot.variant.axes],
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
    """Build the plant libraries for a preset's variant (and write its case)."""
    ap = argparse.ArgumentParser(prog="python -m spacemanip.hil.build", description=__doc__)
    ap.add_argument("--out", type=Path, required=True, help="folder for the libraries and headers")
    ap.add_argument("--case", type=Path, help="also write the preset's case to this file")
    ap.add_argument("--preset", choices=tuple(PRESETS), default="paper", help="the configuration (default: paper)")
    args = ap.parse_args(argv)
    scenario = Scenario.preset(args.preset)
    static, shared = build_plant(args.out, scenario.params.compliance.axes)
    print(f"plant: {static} and {shared} (compliance.axes = {scenario.params.compliance.axes})")
    if args.case:
        write_case(args.case, scenario)
        print(f"case: {args.case} (--preset {args.preset})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
