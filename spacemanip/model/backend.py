"""Load the functions that ``make derive`` wrote to ``generated/``.

Two interchangeable back ends with the same numbers:

- ``compiled``: the C sources are built once into a shared library in a cache
  keyed by the sources' hash and called through ``ctypes`` (about a
  microsecond of overhead per call instead of CasADi's ~20 µs);
- ``serialized``: the serialized CasADi functions, used where no C compiler
  exists (one warning says so).

Longer than most modules: the build and its cache, and the two back ends
that share one calling convention, are kept side by side.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
import warnings
from functools import cache
from itertools import pairwise
from pathlib import Path

import casadi as ca
import numpy as np
import platformdirs

from spacemanip.model.layout import GENERATED, manifest
from spacemanip.model.library_build import (
    CFLAGS,
    DRIVER_SOURCES,
    PORTABLE_CFLAGS,
    answers_known_call,
    build_key,
    build_library,
    compiler,
    library_sources,
    variant_builds,
)
from spacemanip.model.reading import file_sha256, read_bytes

__all__ = [
    "CompiledFunction",
    "GeneratedFunction",
    "SerializedFunction",
    "cache_dir",
    "casadi_function",
    "compiled_library",
    "compiler",
    "generated_sources",
    "library",
    "load_function",
    "parameter_layout",
    "resolve_backend",
    "shipped_library",
    "variant_library",
]


# Hand-written C compiled with the generated sources: the drivers of the compliant and the rigid loop.
NATIVE = Path(__file__).resolve().parent.parent / "run" / "native"
NATIVE_SOURCES = tuple(NATIVE / name for name in DRIVER_SOURCES)
SHIPPED = Path(__file__).resolve().parent.parent / "compiled"  # where a platform wheel's own build of the library lies

Shape = tuple[int, int]


def parameter_layout() -> list[tuple[str, int]]:
    """(dotted name, size) of each entry block of the parameter vector ``p``."""
    return [(e["name"], e["size"]) for e in manifest()["parameters"]]


def cache_dir() -> Path:
    """Where compiled libraries live: ``$SPACEMANIP_CACHE``, else the platform's user cache (``platformdirs``:
    ``$XDG_CACHE_HOME/spacemanip`` or ``~/.cache/spacemanip`` on Linux, ``~/Library/Caches/spacemanip`` on macOS)."""
    if os.environ.get("SPACEMANIP_CACHE"):
        return Path(os.environ["SPACEMANIP_CACHE"])
    return Path(platformdirs.user_cache_dir("spacemanip", appauthor=False))


MAX_LIBRARY_BYTES = 1 << 30  # the compiled model is a few MB; a GiB is no library of ours (a link to /dev/zero)


def _sha256(path: Path) -> str | None:
    """The SHA-256 of the cached library at ``path``, or None when it is no regular file of a library's size."""
    try:
        return file_sha256(path, MAX_LIBRARY_BYTES, "compiled library")
    except (OSError, ValueError):
        return None


def _stamped(path: Path) -> str | None:
    """The hash a library's stamp holds, or None when the stamp is not one (missing, not a file, too long)."""
    try:
        text = read_bytes(path, 256, "library's stamp").decode("ascii").strip()
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    return text if len(text) == 64 else None


def generated_sources() -> list[Path]:
    """The generated C files the driver is compiled with: the model's functions and their lanes form."""
    return library_sources(GENERATED, NATIVE)[0][: -len(NATIVE_SOURCES)]


def shipped_library() -> Path | None:
    """The library a platform wheel carries (built at install from these very sources), or None.

    ``setup.py`` compiles it with :data:`PORTABLE_CFLAGS` into
    ``spacemanip/compiled/`` and writes beside it the key of its sources;
    it is used only while that key is still the sources' (an edited
    checkout falls back to the cache).
    """
    lib = manifest()["library"]
    path = SHIPPED / f"{lib}.so"
    key = SHIPPED / f"{lib}.key"
    if not (path.is_file() and key.is_file()):
        return None
    sources, headers = library_sources(GENERATED, NATIVE)
    if key.read_text(encoding="utf-8").strip() != build_key(sources, headers, PORTABLE_CFLAGS, host=False):
        return None
    return path


def _cache_target() -> Path:
    lib = manifest()["library"]
    sources, headers = library_sources(GENERATED, NATIVE)
    return cache_dir() / build_key(sources, headers, CFLAGS) / f"{lib}.so"


@cache
def compiled_library() -> Path:
    """The compiled model: the wheel's own library when it matches the sources, else the cache's (built once).

    The cache's library is built in parallel, with a line of progress per
    file, into a scratch name and renamed into place only once it loaded and
    answered a known call; its stamp (the library's own hash) is written
    after it, so a torn or foreign file is rebuilt, never loaded.
    """
    shipped = shipped_library()
    return shipped if shipped is not None else _cached_library()


def _cached_library() -> Path:
    """The cache's library: the stamped one, else built now."""
    target = _cache_target()
    stamp = target.with_suffix(".so.sha256")
    held = _stamped(stamp)
    if held is not None and held == _sha256(target):
        return target
    return _build_into_cache(target)


def _build_into_cache(target: Path) -> Path:
    """Build the library into ``target`` (the cache) and stamp it."""
    stamp = target.with_suffix(".so.sha256")
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (tried $CC, cc, gcc)")
    for folder in (cache_dir(), target.parent):
        if folder.exists() and not folder.is_dir():
            raise RuntimeError(f"cache: {folder} is not a folder (set SPACEMANIP_CACHE or XDG_CACHE_HOME elsewhere)")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RuntimeError(f"cache: cannot create {target.parent} ({exc.strerror}); set SPACEMANIP_CACHE") from None
    sources, _ = library_sources(GENERATED, NATIVE)
    print(f"spacemanip: compiling the generated model, once per version and machine, into {target}", file=sys.stderr)
    build_library(sources, [GENERATED, NATIVE], target, CFLAGS, cc=cc, variants=variant_builds(GENERATED, NATIVE))
    stamp_tmp = stamp.with_name(stamp.name + f".{os.getpid()}")
    digest = _sha256(target)
    if digest is None:
        raise RuntimeError(f"cache: {target} was built but cannot be read back; set SPACEMANIP_CACHE elsewhere")
    stamp_tmp.write_text(digest + "\n")
    os.replace(stamp_tmp, stamp)
    return target


class GeneratedFunction:
    """One generated function: numpy in, numpy out, shapes checked.

    Vectors are passed and returned as 1-D arrays, matrices as 2-D.  Inputs
    named in ``pinned`` are bound once (the parameter vector) and left out of
    the calls.  Safe to share between threads: an instance owns its buffers,
    so a call from another thread than its creator's goes to that thread's
    own copy (made on its first call).

    Parameters
    ----------
    name
        The generated function's name.
    pinned
        Inputs bound once (the parameters).
    """

    def __init__(self, name: str, pinned: dict[str, np.ndarray] | None = None):
        self._pinned_given = pinned
        self._thread = threading.get_ident()
        self._copies: dict[int, GeneratedFunction] = {}
        self._copy_lock = threading.Lock()
        sig = manifest()["functions"][name]
        self.name = name
        self.signature: list[tuple[str, Shape]] = [(n, tuple(s)) for n, s in sig["inputs"]]
        self.outputs: list[tuple[str, Shape]] = [(n, tuple(s)) for n, s in sig["outputs"]]
        pinned = dict(pinned or {})
        unknown = set(pinned) - {n for n, _ in self.signature}
        if unknown:
            raise KeyError(f"{name} has no input {sorted(unknown)[0]!r}")
        self.pinned = {
            k: self._column_major(k, self._shape(k), np.asarray(v, dtype=float), batch=False)[0]
            for k, v in pinned.items()
        }
        self.inputs = [(n, s) for n, s in self.signature if n not in self.pinned]
        self._want = [(s[0],) if s[1] == 1 else s for _, s in self.inputs]

    def _shape(self, name: str) -> Shape:
        return dict(self.signature)[name]

    def _mine(self) -> GeneratedFunction:
        """This object in its creator's thread, else this thread's own copy of it."""
        thread = threading.get_ident()
        if thread == self._thread:
            return self
        copy = self._copies.get(thread)
        if copy is None:
            with self._copy_lock:
                copy = self._copies.setdefault(thread, self._copy())
        return copy

    def _copy(self) -> GeneratedFunction:
        raise NotImplementedError

    def _column_major(self, name: str, shape: Shape, a: np.ndarray, batch: bool) -> tuple[np.ndarray, bool]:
        """Check ``a`` against ``shape``; return it in CasADi's column-major layout and whether it is batched."""
        want = (shape[0],) if shape[1] == 1 else shape
        batched = batch and a.ndim == len(want) + 1 and a.shape[1:] == want
        if not batched and a.shape != want and not (shape[1] == 1 and a.shape == shape):
            extra = f" or (n, {', '.join(map(str, want))})" if batch else ""
            raise ValueError(f"{self.name}: {name} must have shape {want}{extra}, got {a.shape}")
        if len(want) == 2:
            a = np.swapaxes(a, -1, -2)
        return np.ascontiguousarray(a, dtype=float), batched

    def _full(self, args: tuple) -> list[np.ndarray]:
        """All inputs in signature order, pinned ones included."""
        it = iter(args)
        return [self.pinned[n] if n in self.pinned else next(it) for n, _ in self.signature]

    def _arity(self, args: tuple) -> None:
        if len(args) != len(self.inputs):
            names = ", ".join(n for n, _ in self.inputs)
            raise TypeError(f"{self.name}({names}) takes {len(self.inputs)} arguments, got {len(args)}")

    def __call__(self, *args: np.ndarray) -> tuple[np.ndarray, ...]:
        """Evaluate at one point; returns one array per output (NaN in gives NaN out)."""
        if threading.get_ident() != self._thread:
            return self._mine()(*args)
        self._arity(args)
        flat = [
            self._column_major(n, s, np.asarray(a, dtype=float), batch=False)[0] for (n, s), a in zip(self.inputs, args)
        ]
        return self._evaluate(self._full(tuple(flat)))

    def batch(self, *args: np.ndarray) -> tuple[np.ndarray, ...]:
        """Evaluate at many points: inputs of shape (n, ...), or unbatched ones shared by all."""
        if threading.get_ident() != self._thread:
            return self._mine().batch(*args)
        self._arity(args)
        checked = [
            self._column_major(n, s, np.asarray(a, dtype=float), batch=True) for (n, s), a in zip(self.inputs, args)
        ]
        sizes = {a.shape[0] for a, b in checked if b}
        if len(sizes) > 1:
            raise ValueError(f"{self.name}: batched inputs have different numbers of states {sorted(sizes)}")
        if sizes == {0}:  # an empty batch: empty outputs of the right shapes
            return tuple(np.zeros((0, *((r,) if c == 1 else (r, c)))) for _, (r, c) in self.outputs)
        flat = self._full(tuple(a for a, _ in checked))
        shared = self._full(tuple(not b for _, b in checked))
        shared = [True if n in self.pinned else s for (n, _), s in zip(self.signature, shared)]
        if not sizes:
            out = tuple(r[None] for r in self._evaluate(flat))
        else:
            out = self._evaluate_batch(flat, shared, sizes.pop())
        return out

    def _shape_out(self, flat: np.ndarray, shape: Shape, n: int | None) -> np.ndarray:
        rows, cols = shape
        if n is None:
            return flat.reshape(rows) if cols == 1 else flat.reshape(cols, rows).T
        return flat.reshape(n, rows) if cols == 1 else flat.reshape(n, cols, rows).transpose(0, 2, 1)

    def _evaluate(self, flat: list[np.ndarray]) -> tuple[np.ndarray, ...]:
        raise NotImplementedError

    def _evaluate_batch(self, flat: list[np.ndarray], shared: list[bool], n: int) -> tuple[np.ndarray, ...]:
        raise NotImplementedError


class CompiledFunction(GeneratedFunction):
    """A generated function called in the compiled library through ``ctypes``.

    Inputs are copied into buffers whose addresses are fixed once: a copy
    costs less than asking numpy for a fresh array's address.

    Parameters
    ----------
    name
        The generated function's name.
    library
        The compiled library.
    pinned
        Inputs bound once (the parameters).
    """

    def __init__(self, name: str, library: ctypes.CDLL, pinned: dict[str, np.ndarray] | None = None):
        super().__init__(name, pinned)
        self._library = library
        self._f = getattr(library, name)
        self._f.restype = ctypes.c_int
        self._batch = getattr(library, f"{name}_batch")
        self._batch.restype = ctypes.c_int
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(library, f"{name}_work")(*[ctypes.byref(s) for s in sizes])
        self._iw = np.zeros(max(sizes[2].value, 1), dtype=np.int64)
        self._w = np.zeros(max(sizes[3].value, 1), dtype=float)
        self._numel = [r * c for _, (r, c) in self.outputs]
        # One buffer for the free inputs and one for the outputs: the arguments'
        # pointers are offsets into them, fixed for the life of the instance.
        self._free = [i for i, (n, _) in enumerate(self.signature) if n not in self.pinned]
        sizes_in = [r * c for _, (r, c) in self.signature]
        self._buf = np.zeros(sum(sizes_in[i] for i in self._free))
        self._in: list[np.ndarray] = []
        offset = 0
        for i, (n, _) in enumerate(self.signature):
            if n in self.pinned:
                self._in.append(self.pinned[n])
            else:
                self._in.append(self._buf[offset : offset + sizes_in[i]])
                offset += sizes_in[i]
        self._outbuf = np.zeros(sum(self._numel))
        bounds = np.cumsum([0, *self._numel])
        self._slices = [slice(a, b) for a, b in pairwise(bounds)]
        self._out = [self._outbuf[s] for s in self._slices]
        self._vector_out = all(c == 1 for _, (_, c) in self.outputs)
        self._arg = (ctypes.c_void_p * max(sizes[0].value, len(self._in)))(*[a.ctypes.data for a in self._in])
        self._res = (ctypes.c_void_p * max(sizes[1].value, len(self._out)))(*[o.ctypes.data for o in self._out])
        # Pre-built ctypes objects: converting them per call costs more than the C body.
        addresses = (ctypes.addressof(self._arg), ctypes.addressof(self._res), self._iw.ctypes.data)
        addresses += (self._w.ctypes.data,)
        self._ptrs = (*(ctypes.c_void_p(a) for a in addresses), ctypes.c_int(0))

    def _copy(self) -> GeneratedFunction:
        return CompiledFunction(self.name, self._library, self._pinned_given)

    def __call__(self, *args: np.ndarray) -> tuple[np.ndarray, ...]:
        """Evaluate at one point; returns one array per output (NaN in gives NaN out)."""
        # The hot path of per-step Python loops: one copy in, one copy out.
        if threading.get_ident() != self._thread:
            return self._mine()(*args)
        try:
            fast = [a.shape for a in args] == self._want
        except AttributeError:
            fast = False
        if not fast:
            return super().__call__(*args)  # the general path explains or transposes
        np.concatenate(args, out=self._buf)
        if self._f(*self._ptrs):
            raise RuntimeError(f"{self.name}: evaluation failed")
        out = self._outbuf.copy()
        if self._vector_out:
            return tuple(out[s] for s in self._slices)
        return tuple(self._shape_out(out[s], sh, None) for s, (_, sh) in zip(self._slices, self.outputs))

    def _evaluate(self, flat: list[np.ndarray]) -> tuple[np.ndarray, ...]:
        for i in self._free:
            self._in[i][:] = flat[i].reshape(-1)
        if self._f(*self._ptrs):
            raise RuntimeError(f"{self.name}: evaluation failed")
        return tuple(self._shape_out(o.copy(), s, None) for o, (_, s) in zip(self._out, self.outputs))

    def _evaluate_batch(self, flat: list[np.ndarray], shared: list[bool], n: int) -> tuple[np.ndarray, ...]:
        arg = (ctypes.c_void_p * len(flat))(*[a.ctypes.data for a in flat])
        stride = (ctypes.c_longlong * len(flat))(*[0 if s else a[0].size for a, s in zip(flat, shared)])
        outs = [np.empty(n * k) for k in self._numel]
        res = (ctypes.c_void_p * len(outs))(*[o.ctypes.data for o in outs])
        rstride = (ctypes.c_longlong * len(outs))(*self._numel)
        if self._batch(ctypes.c_longlong(n), arg, stride, res, rstride, self._iw.ctypes.data, self._w.ctypes.data):
            raise RuntimeError(f"{self.name}: batch evaluation failed")
        return tuple(self._shape_out(o, s, n) for o, (_, s) in zip(outs, self.outputs))


class SerializedFunction(GeneratedFunction):
    """A generated function evaluated by CasADi from its serialized form.

    Parameters
    ----------
    name
        The generated function's name.
    pinned
        Inputs bound once (the parameters).
    """

    def __init__(self, name: str, pinned: dict[str, np.ndarray] | None = None):
        super().__init__(name, pinned)
        # Its own copy: a CasADi function's numeric evaluation is not shared between instances (threads).
        self._f = ca.Function.deserialize((GENERATED / f"{name}.casadi").read_text(encoding="utf-8"))
        self._maps: dict[int, ca.Function] = {}

    def _copy(self) -> GeneratedFunction:
        return SerializedFunction(self.name, self._pinned_given)

    def _evaluate(self, flat: list[np.ndarray]) -> tuple[np.ndarray, ...]:
        res = self._f.call([ca.DM(a.reshape(-1)) for a in flat])
        return tuple(
            self._shape_out(np.asarray(r).reshape(-1, order="F"), s, None) for r, (_, s) in zip(res, self.outputs)
        )

    def _evaluate_batch(self, flat: list[np.ndarray], shared: list[bool], n: int) -> tuple[np.ndarray, ...]:
        if n not in self._maps:
            self._maps[n] = self._f.map(n)
        args = []
        for a, s, (_, (rows, cols)) in zip(flat, shared, self.signature):
            block = a.reshape(-1) if s else a.reshape(n, -1).reshape(-1)
            # map() lays the states side by side: a (rows, cols·n) matrix, column-major.
            args.append(ca.DM(np.tile(block, n) if s else block).reshape((rows, cols * n)))
        res = self._maps[n].call(args)
        return tuple(
            self._shape_out(np.asarray(r).reshape(-1, order="F"), s, n) for r, (_, s) in zip(res, self.outputs)
        )


@cache
def casadi_function(name: str) -> ca.Function:
    """The generated function ``name`` as a CasADi function, to call on symbols (AD, composition)."""
    if name not in manifest()["functions"]:
        raise KeyError(f"no generated function {name!r}; have {', '.join(manifest()['functions'])}")
    return ca.Function.deserialize((GENERATED / f"{name}.casadi").read_text(encoding="utf-8"))


@cache
def library() -> ctypes.CDLL:
    """The compiled library (generated functions and the closed-loop driver), loaded once.

    A shipped library that does not load or answer the known call gives way
    to the cache's.  A cached one that does not (a disk fault, a compiler
    that wrote garbage before this check existed) is removed and built
    again, once; a second failure is an error that names the compiler.
    """
    path = compiled_library()
    why = answers_known_call(path)
    if why is None:
        return ctypes.CDLL(str(path))
    if path.parent == SHIPPED:
        note = f"spacemanip: the library this installation ships, {path}, is not usable ({why}): using the cache's"
        print(note, file=sys.stderr)
        path = _cached_library()
        why = answers_known_call(path)
        if why is None:
            return ctypes.CDLL(str(path))
    print(f"spacemanip: the cached library {path} is not usable ({why}): building it again", file=sys.stderr)
    for stale in (path, path.with_suffix(".so.sha256")):
        stale.unlink(missing_ok=True)
    compiled_library.cache_clear()
    path = _build_into_cache(_cache_target())  # checked before it is stamped: a failure raises, naming the compiler
    return ctypes.CDLL(str(path))


@cache
def variant_library(axes: int) -> ctypes.CDLL:
    """The drivers of the compliance variant with ``axes`` hinges (the paper's one: :func:`library`), loaded once.

    A variant's library is built beside the paper's, from the same model
    (:func:`spacemanip.model.library_build.variant_builds`); one that does not load or answer the known call is
    rebuilt with it, once.

    Parameters
    ----------
    axes
        ``compliance.axes``.
    """
    paper = library()
    if axes == 1:
        return paper
    names = {v.axes: v.library for v in variant_builds(GENERATED, NATIVE)}
    if axes not in names:
        raise ValueError(f"compliance.axes = {axes}: its closed loop is not derived (variants {sorted(names)})")
    path = compiled_library().with_name(names[axes])
    why = answers_known_call(path) if path.is_file() else "it is missing"
    if why is None:
        return ctypes.CDLL(str(path))
    print(
        f"spacemanip: the variant library {path} is not usable ({why}): building the libraries again", file=sys.stderr
    )
    target = _cache_target()
    for stale in (target, target.with_suffix(".so.sha256")):
        stale.unlink(missing_ok=True)
    compiled_library.cache_clear()
    _build_into_cache(target)
    return ctypes.CDLL(str(target.with_name(names[axes])))


_warned = False


def resolve_backend(backend: str = "auto") -> str:
    """``"compiled"`` or ``"serialized"``; ``"auto"`` picks compiled when a C compiler exists.

    Parameters
    ----------
    backend
        ``"auto"``, ``"compiled"`` or ``"serialized"``.
    """
    global _warned
    if backend not in ("auto", "compiled", "serialized"):
        raise ValueError(f"backend: must be 'auto', 'compiled' or 'serialized', got {backend!r}")
    if backend == "auto":
        if compiler() is not None:
            return "compiled"
        if not _warned:
            warnings.warn(
                "no C compiler found: using the serialized CasADi functions (same numbers, slower)", stacklevel=3
            )
            _warned = True
        return "serialized"
    return backend


def load_function(name: str, backend: str = "auto", pinned: dict[str, np.ndarray] | None = None) -> GeneratedFunction:
    """The generated function ``name`` from the chosen back end, with ``pinned`` inputs bound.

    Parameters
    ----------
    name
        The generated function.
    backend
        ``"auto"``, ``"compiled"`` or ``"serialized"``.
    pinned
        Inputs bound once.
    """
    if name not in manifest()["functions"]:
        raise KeyError(f"no generated function {name!r}; have {', '.join(manifest()['functions'])}")
    if resolve_backend(backend) == "compiled":
        return CompiledFunction(name, library(), pinned)
    return SerializedFunction(name, pinned)
