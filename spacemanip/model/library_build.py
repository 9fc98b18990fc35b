"""Build the model's shared library from ``generated/`` and the native drivers: in parallel, with progress, checked.

The standard library only, so that the wheel's build (``setup.py``, in an
environment without numpy or CasADi) compiles with the same code as the run
time's cache (:func:`spacemanip.model.backend.compiled_library`).  Each C file is
compiled to an object on its own, as many at once as there are cores, then
linked; the library is accepted only once it has loaded and answered a
known call (``base_rotation`` of a quarter turn about x), so a compiler that
exits 0 and writes garbage never leaves a library behind.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "CFLAGS",
    "DRIVER_SOURCES",
    "PLANT_HEADERS",
    "PORTABLE_CFLAGS",
    "VariantBuild",
    "answers_known_call",
    "build_key",
    "build_library",
    "compiler",
    "emit_layout",
    "library_sources",
    "variant_builds",
]

# IEEE semantics kept (no -ffast-math); -march=native is safe in the cache because its key includes the host.
# -Wno-psabi: GCC notes that passing an 8-lane vector by value changes the ABI where AVX-512 is off; the lanes'
# vectors only pass between static functions of one file, never across an interface, so the note is noise.
CFLAGS = (
    "-O3",
    "-march=native",
    "-fno-math-errno",
    "-fno-trapping-math",
    "-fno-semantic-interposition",
    "-fPIC",
    "-Wno-psabi",
)
# A wheel travels to other machines of its platform: the same flags without host-only instructions.
PORTABLE_CFLAGS = tuple(f for f in CFLAGS if f != "-march=native")
# The rigid model's driver, by stage (rigid_contact.h): its modes, impacts, time steps, event-driven step, loop.
RIGID_SOURCES = ("rigid_modes.c", "rigid_impacts.c", "rigid_time_steps.c", "rigid_event_step.c", "rigid_loop.c")
# The hand-written drivers in the package's native/ folder, one job a file: the steps both drivers share, the
# random numbers, the real-time pacing, the compliant model's steps, its loop, its lanes, the plant alone and
# the rigid model's driver.  Beside them each build compiles LAYOUT_SOURCE, emitted from the structs' header.
DRIVER_SOURCES = (
    "steps.c",
    "rng.c",
    "pacing.c",
    "compliant_steps.c",
    "compliant_loop.c",
    "lanes.c",
    "plant_api.c",
    *RIGID_SOURCES,
)
# The compiler's layout of the structs in STRUCT_HEADER (sm_layout_field), emitted into each build by the
# header's parser (native/header.py) so that the ctypes faces made from the same header are checked at load.
STRUCT_HEADER, LAYOUT_SOURCE, HEADER_PARSER = "sm_sim.h", "sm_layout.c", "header.py"
# The driver sources of each optional part of a variant's closed loop (MANIFEST.json's variants' "parts"): a
# variant without it is built without them.
PART_SOURCES = {"rigid": RIGID_SOURCES, "lanes": ("lanes.c",)}
# The plant library's public headers (make plant copies them beside the generated ones): its API and its struct.
PLANT_HEADERS = ("sm_plant.h", "sm_sim.h")


def compiler() -> str | None:
    """The C compiler to use (``$CC``, ``cc`` or ``gcc``), or None when there is none."""
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name and shutil.which(name):
            return name
    return None


def library_sources(generated: Path, native: Path) -> tuple[list[Path], list[Path]]:
    """The C files the library compiles from (``MANIFEST.json``'s ``sources``, then the drivers) and the headers.

    Parameters
    ----------
    generated
        The ``generated/`` folder.
    native
        The package's ``native/`` folder (the hand-written drivers).
    """
    manifest = json.loads((generated / "MANIFEST.json").read_text(encoding="utf-8"))
    lib = manifest["library"]
    names = manifest.get("sources", [f"{lib}.c", f"{lib}_lanes.c"])  # an older manifest lists none: model, lanes
    sources = [generated / n for n in names] + [native / n for n in DRIVER_SOURCES]
    headers = [*sorted(generated.glob("*.h")), *sorted(native.glob("*.h")), native / HEADER_PARSER]
    return sources, headers


def emit_layout(include: list[Path], folder: Path) -> Path:
    """Write ``folder/sm_layout.c``: the compiler's layout of the structs of the first ``sm_sim.h`` in ``include``.

    The parser is the package's own (``native/header.py``), loaded by path: this module runs without the package.

    Parameters
    ----------
    include
        The folders searched for headers (the package's ``native/`` among them).
    folder
        Where the C file goes.
    """
    native = next(d for d in include if (d / STRUCT_HEADER).exists())
    spec = importlib.util.spec_from_file_location("_spacemanip_native_header", native / HEADER_PARSER)
    header = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = header  # its dataclasses look their module up there
    spec.loader.exec_module(header)
    out = folder / LAYOUT_SOURCE
    structs = header.parse((native / STRUCT_HEADER).read_text(encoding="utf-8"))
    out.write_text(header.layout_source(structs, STRUCT_HEADER), encoding="utf-8")
    return out


@dataclass(frozen=True)
class VariantBuild:
    """A compliance variant's drivers (``compliance.axes`` > 1), linked beside the paper's with the same model.

    ``library``: the file name (``<library><suffix>.so``, beside the main one); ``sources``: the driver files it
    compiles again with ``flags`` (``-DSM_AXES=<axes>``: ``closed_loop_layout.h``'s sizes and function names).
    """

    axes: int
    library: str
    sources: tuple[Path, ...]
    flags: tuple[str, ...]


def variant_builds(generated: Path, native: Path) -> list[VariantBuild]:
    """The variants (``MANIFEST.json``'s ``variants`` past the paper's one axis) whose closed loop is derived.

    Each is its own library of the model's objects and its drivers compiled for it; a part its closed loop is not
    derived with (``parts``: the rigid model, the SIMD lanes) leaves that driver file out.

    Parameters
    ----------
    generated
        The ``generated/`` folder.
    native
        The package's ``native/`` folder.
    """
    manifest = json.loads((generated / "MANIFEST.json").read_text(encoding="utf-8"))
    out = []
    for axes, v in sorted(manifest.get("variants", {}).items(), key=lambda kv: int(kv[0])):
        if int(axes) == 1 or not v.get("closed_loop"):
            continue
        left_out = {n for part, derived in v.get("parts", {}).items() if not derived for n in PART_SOURCES[part]}
        sources = tuple(native / n for n in DRIVER_SOURCES if n not in left_out)
        out.append(VariantBuild(int(axes), f"{manifest['library']}{v['suffix']}.so", sources, (f"-DSM_AXES={axes}",)))
    return out


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(("model name", "flags")):
                return line
    except OSError:
        pass
    return ""


def build_key(sources: list[Path], headers: list[Path], flags: tuple[str, ...], host: bool = True) -> str:
    """The hash a build is known by: its sources, headers and flags, and (``host``) the machine it is for.

    Parameters
    ----------
    sources, headers
        The files compiled and included.
    flags
        The compiler's flags.
    host
        Include the machine (its system and CPU): a ``-march=native`` build is for this host only.
    """
    digest = hashlib.sha256()
    for f in (*sources, *headers):
        digest.update(f.name.encode())
        digest.update(f.read_bytes())
    digest.update(" ".join(flags).encode())
    if host:
        digest.update((" ".join(platform.uname()) + _cpu_model()).encode())
    return digest.hexdigest()[:16]


def answers_known_call(path: Path) -> str | None:
    """None when the library at ``path`` loads and turns a quarter turn about x into Rx(90°); else why not.

    The call is ``base_rotation``: the attitude of the main body from its quaternion.

    Parameters
    ----------
    path
        A shared library built from ``generated/``.
    """
    try:
        lib = ctypes.CDLL(str(path))
        f = lib.base_rotation
        sizes = [ctypes.c_longlong() for _ in range(4)]
        lib.base_rotation_work(*[ctypes.byref(s) for s in sizes])
        n_p = lib.base_rotation_sparsity_in
        n_p.restype = ctypes.POINTER(ctypes.c_longlong)
        rows_p = n_p(1)[0]
    except (OSError, AttributeError) as exc:
        return f"it does not load ({exc})"
    half = math.sqrt(0.5)
    q = (ctypes.c_double * 10)(0.0, 0.0, 0.0, half, half, 0.0, 0.0, 0.0, 0.0, 0.0)
    p = (ctypes.c_double * max(rows_p, 1))()
    out = (ctypes.c_double * 9)()
    arg = (ctypes.c_void_p * max(sizes[0].value, 2))(ctypes.addressof(q), ctypes.addressof(p))
    res = (ctypes.c_void_p * max(sizes[1].value, 1))(ctypes.addressof(out))
    iw = (ctypes.c_longlong * max(sizes[2].value, 1))()
    w = (ctypes.c_double * max(sizes[3].value, 1))()
    f.restype = ctypes.c_int
    if f(arg, res, iw, w, ctypes.c_int(0)) != 0:
        return "its base_rotation call failed"
    want = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0)  # Rx(90°), column-major
    if any(abs(a - b) > 1e-12 for a, b in zip(out, want)):
        return f"its base_rotation of a quarter turn about x is {[round(v, 6) for v in out]}, not Rx(90°)"
    return None


def _progress(message: str) -> None:
    print(f"spacemanip: {message}", file=sys.stderr, flush=True)


def compile_objects(
    sources: list[Path],
    include: list[Path],
    folder: Path,
    flags: tuple[str, ...] = CFLAGS,
    cc: str | None = None,
    jobs: int | None = None,
    progress: Callable[[str], None] | None = _progress,
) -> list[Path]:
    """Compile each of ``sources`` into ``folder/<stem>.o``, ``jobs`` at a time (default: the usable cores).

    Parameters
    ----------
    sources
        The C files.
    include
        Folders searched for headers.
    folder
        Where the objects go.
    flags
        The compiler's flags.
    cc
        The compiler (default :func:`compiler`).
    jobs
        Files compiled at once.
    progress
        Called with a line per compiled file (None: quiet).
    """
    cc = cc or compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (tried $CC, cc, gcc)")
    if jobs is None:
        jobs = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    include_flags = [f"-I{d}" for d in include]
    start = time.perf_counter()
    done = 0

    def compile_one(src: Path) -> Path:
        nonlocal done
        obj = folder / f"{src.stem}.o"
        command = [cc, *flags, *include_flags, "-c", str(src), "-o", str(obj)]
        out = subprocess.run(command, capture_output=True, text=True)
        if out.returncode != 0:
            raise RuntimeError(f"{cc} failed on {src.name}:\n{out.stderr[-4000:]}")
        if out.stderr.strip() and progress:
            progress(f"{cc} warned on {src.name}:\n{out.stderr.strip()[-2000:]}")
        done += 1
        if progress:
            progress(f"compiled {done}/{len(sources)} {src.name} ({time.perf_counter() - start:.0f} s)")
        return obj

    if progress:
        progress(f"compiling the model: {len(sources)} C files, {jobs} at a time, with {cc}")
    # The largest first: with two cores, a long file does not end up last and alone.
    order = sorted(sources, key=lambda s: (-s.stat().st_size, s.name))
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        built = dict(zip(order, pool.map(compile_one, order)))
    return [built[s] for s in sources]


def build_library(
    sources: list[Path],
    include: list[Path],
    target: Path,
    flags: tuple[str, ...] = CFLAGS,
    cc: str | None = None,
    jobs: int | None = None,
    progress: Callable[[str], None] | None = _progress,
    variants: list[VariantBuild] = (),
) -> Path:
    """Compile ``sources`` into the shared library ``target`` (:func:`compile_objects`); check it; return ``target``.

    Each of ``variants`` (:func:`variant_builds`) is linked beside it from the same model objects and its own
    drivers' objects, checked the same way, and renamed into place before ``target`` (whose presence says
    that all of them are there).

    Objects and the library are built in a scratch folder beside ``target``
    and the library renamed into place only once it has loaded and answered
    the known call (:func:`answers_known_call`): processes that start
    together never load a half-written or a broken library.

    Parameters
    ----------
    sources
        The C files.
    include
        Folders searched for headers.
    target
        The library to write.
    flags
        The compiler's flags (``-shared`` is added at the link).
    cc
        The compiler (default :func:`compiler`).
    jobs
        Files compiled at once (default: the cores this process may use).
    progress
        Called with a line per compiled file (None: quiet).
    variants
        The compliance variants' libraries to build beside ``target``.

    Raises
    ------
    RuntimeError
        No compiler, a failed compile, or a library that does not load or answer; the message names the compiler.
    """
    cc = cc or compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (tried $CC, cc, gcc)")
    target.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=".build-", dir=target.parent))
    start = time.perf_counter()
    try:
        layout = emit_layout(include, scratch)
        objects = compile_objects([*sources, layout], include, scratch, flags, cc, jobs, progress)
        model = [o for src, o in zip(sources, objects) if src.name not in DRIVER_SOURCES]
        links = [(target.name, objects)]
        for v in variants:  # the model's objects once; each variant's drivers compiled for it
            folder = scratch / f"axes{v.axes}"
            folder.mkdir()
            own = compile_objects([*v.sources, layout], include, folder, (*flags, *v.flags), cc, jobs, progress)
            links.append((v.library, model + own))
        for name, objs in links:
            built = scratch / name
            command = [cc, *flags, "-shared", *map(str, objs), "-o", str(built), "-lm"]
            out = subprocess.run(command, capture_output=True, text=True)
            if out.returncode != 0:
                raise RuntimeError(f"{cc} failed to link {name}:\n{out.stderr[-4000:]}")
            why = answers_known_call(built)
            if why is not None:
                raise RuntimeError(f"the library {cc} built is not usable: {why}; check the compiler ($CC={cc})")
        for name, _ in links[::-1]:
            os.replace(scratch / name, target.with_name(name))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    if progress:
        progress(f"built {target} in {time.perf_counter() - start:.0f} s")
    return target
