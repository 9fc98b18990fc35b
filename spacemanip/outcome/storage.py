"""Records the toolkit writes and trusts again: sealed, written whole, locked, and never over a user's file.

A seal is a content hash of a record's exact bytes, kept in the file where the folder's identity lives (a
run's ``run.json``, a campaign's ``campaign.json``), and that file seals itself on its last line.  The hash
is SHA-256; with ``SPACEMANIP_SEAL_KEY`` set it is an HMAC-SHA256 under that key (a keyed seal: only a
holder of the key can forge one).  Loading, resuming and reporting verify every seal and refuse a changed
file in one line that names it.

A folder of results appears complete or not at all: it is written into a fresh scratch folder beside its
target and renamed into place (a previous one renamed away first).  A save replaces only what it wrote
itself: files it knows by name *and* kind inside a folder whose record it recognizes.  Anything else in the
way is a refusal naming the path.  Scratch folders carry a marker with their writer's pid and token; a
killed writer's scratch is removed by the next save only when its marker says it is a save's and its
writer is gone, and only the files a save writes are removed from it.  A lock (``filelock``, an advisory
``flock`` the system releases when its holder dies) refuses a second writer while the first lives.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import re
import secrets
import stat
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from spacemanip.model.reading import read_bytes

__all__ = [
    "SEAL_KEY_ENV",
    "check_output_folder",
    "content_seal",
    "folder_lock",
    "folder_writer",
    "remove_own",
    "seal_text",
    "unseal_text",
    "verify_content",
    "warn_unsealed",
]

NAME_MAX = 255  # bytes of one name on Linux's file systems (ext4, xfs, btrfs, tmpfs)
SCRATCH_SUFFIX = 32  # what ".<name>.<pid>.<8 hex>" and ".<name>.lock" add to a folder's name, with room
SEAL_KEY_ENV = "SPACEMANIP_SEAL_KEY"
SCRATCH_MARK = ".spacemanip-scratch"  # inside a save's scratch folder: "<pid> <token>"
_SEAL_LINE = re.compile(rb',?\n  "seal": \{"kind": "(sha256|hmac-sha256)", "digest": "([0-9a-f]{64})"\}\n\}\n\Z')
_LOCK_TEXT = re.compile(rb"\s*(spacemanip\s+)?\d*\s*")  # an empty flock file, or an older pid lock
_warned: set[str] = set()


def _seal_kind() -> tuple[str, bytes | None]:
    key = os.environ.get(SEAL_KEY_ENV)
    return ("hmac-sha256", key.encode()) if key else ("sha256", None)


def _digest(data: bytes, kind: str, key: bytes | None) -> str:
    if kind == "hmac-sha256":
        return hmac.new(key or b"", data, hashlib.sha256).hexdigest()
    return hashlib.sha256(data).hexdigest()


def content_seal(data: bytes) -> str:
    """The plain SHA-256 (hex) of a file's bytes, as a record lists the files it seals.

    Parameters
    ----------
    data
        The file's bytes.
    """
    return hashlib.sha256(data).hexdigest()


def verify_content(data: bytes, expected: object, name: str) -> None:
    """Refuse ``data`` unless its SHA-256 is ``expected`` (a record's entry for the file ``name``).

    Parameters
    ----------
    data
        The file's bytes as read.
    expected
        The digest its record holds.
    name
        The file, as the refusal names it.
    """
    got = content_seal(data)
    if not isinstance(expected, str) or not hmac.compare_digest(got, expected):
        raise ValueError(
            f"{name}: changed since it was written (SHA-256 {got[:12]}…, its record sealed {str(expected)[:12]}…): "
            "refused"
        )


def seal_text(body: str) -> bytes:
    """A JSON object's text (``json.dumps(..., indent=2)`` of a dict) sealed: its last entry ``"seal"`` holds the
    digest of the whole file's bytes with the digest itself written as 64 zeros.

    Parameters
    ----------
    body
        The object's text, ending in ``}`` (no ``"seal"`` entry yet).
    """
    kind, key = _seal_kind()
    head = body.rstrip()
    if not head.endswith("}"):
        raise RuntimeError("seal_text: not a JSON object's text")  # a bug, never an input
    head = head[:-1].rstrip()
    comma = "," if not head.endswith("{") else ""

    # The digest goes into the seal line alone: the body may hold "{}" itself (an empty dict, as a run's
    # wire has with nothing refused), so no text substitution over the whole file.
    def sealed(digest: str) -> bytes:
        return f'{head}{comma}\n  "seal": {{"kind": "{kind}", "digest": "{digest}"}}\n}}\n'.encode()

    return sealed(_digest(sealed("0" * 64), kind, key))


def unseal_text(data: bytes, name: str) -> bool:
    """Check the seal on a record's last line (:func:`seal_text`); False for a record written before seals.

    Parameters
    ----------
    data
        The record's bytes.
    name
        The file, as a refusal names it.

    Raises
    ------
    ValueError
        A seal that does not match the bytes, a damaged seal, or a keyed one without (or with another) key.
    """
    m = _SEAL_LINE.search(data)
    if m is None:
        if b'"seal"' in data:
            raise ValueError(f"{name}: its seal is damaged (the last entry is not a seal this toolkit writes): refused")
        return False
    kind_written = m[1].decode()
    key = _seal_kind()[1]
    if kind_written == "hmac-sha256" and key is None:
        raise ValueError(f"{name}: sealed with a key: set {SEAL_KEY_ENV} to the key it was sealed with to read it")
    if kind_written == "sha256" and key is not None:
        raise ValueError(
            f"{name}: sealed without a key while {SEAL_KEY_ENV} is set (anyone could have made that seal): unset "
            f"{SEAL_KEY_ENV} to read it unkeyed"
        )
    blank = data[: m.start(2)] + b"0" * 64 + data[m.end(2) :]
    if not hmac.compare_digest(_digest(blank, kind_written, key), m[2].decode()):
        raise ValueError(
            f"{name}: changed since it was written (its {'keyed ' if key else ''}seal does not match its bytes"
            f"{', or the key is not the one it was sealed with' if key else ''}): refused"
        )
    return True


def warn_unsealed(what: str) -> None:
    """Warn, once per kind of record, that a record written before seals is read unverified.

    Parameters
    ----------
    what
        The kind of record (``"run"``, ``"campaign folder"``, ``"run series in CSV"``).
    """
    if what not in _warned:
        _warned.add(what)
        warnings.warn(
            f"a {what} written before this version's seals: read without a content check (save it again to seal it)",
            UserWarning,
            stacklevel=3,
        )


def check_output_folder(folder: str | Path, owned: tuple[str, ...], recognize=None, option: str = "--out") -> Path:
    """``folder`` as a place to write, or a ``ValueError`` saying why not.

    It must be named, not be a file or a link, not lie under a file, be writable where it would be created,
    not be held by another live writer, and, when it exists and is not empty, be a previous save's: every
    entry a regular file named in ``owned`` and ``recognize(folder)`` true (its record is one this toolkit
    wrote).  A save replaces only such a folder, so a user's other files are never removed.

    Parameters
    ----------
    folder
        The ``--out`` folder.
    owned
        The names a previous write of the same kind left there (each a regular file).
    recognize
        ``recognize(folder) -> str | None``: why the folder's record is not a save's, or None when it is.
    option
        How a refusal names the folder.
    """
    if str(folder).strip() == "":
        raise ValueError(f"{option}: expected a folder name, got an empty string")
    folder = Path(folder).expanduser().absolute()
    longest = NAME_MAX - SCRATCH_SUFFIX
    if len(os.fsencode(folder.name)) > longest:
        raise ValueError(
            f"{option}: the folder's name is {len(os.fsencode(folder.name))} bytes, longer than {longest} (the file "
            f"system's {NAME_MAX} less room for the save's scratch and lock names beside it)"
        )
    try:
        info = os.lstat(folder)
    except (FileNotFoundError, NotADirectoryError):  # new, or under a file: said below
        info = None
    except OSError as exc:  # a name too long for the file system, a component that is not a folder, ...
        raise ValueError(f"{option}: {_shown(folder)} cannot be a folder ({exc.strerror})") from None
    if info is not None and stat.S_ISLNK(info.st_mode):  # a save renames a new folder over the name
        raise ValueError(
            f"{option}: {folder} is a symbolic link (to {os.readlink(folder)}); a save replaces the folder whole and "
            "would replace the link: name the folder itself"
        )
    if info is not None and not stat.S_ISDIR(info.st_mode):
        raise ValueError(f"{option}: {folder} is a file, not a folder")
    if info is not None:
        entries = sorted(folder.iterdir())
        foreign = [p.name for p in entries if p.name not in owned]
        if foreign:
            raise ValueError(
                f"{option}: {folder} holds other files ({', '.join(foreign[:3])}{', …' if len(foreign) > 3 else ''}): "
                "a save replaces only a folder it wrote; choose a new or a run's folder"
            )
        for p in entries:
            if not stat.S_ISREG(os.lstat(p).st_mode):
                raise ValueError(
                    f"{option}: {p} is not a regular file (a folder, a link or a device) though a save writes a file "
                    "of that name: it is not a save's; move it or choose a new folder"
                )
        why = recognize(folder) if entries and recognize is not None else None
        if why is not None:
            raise ValueError(f"{option}: {folder} is not a folder this toolkit saved ({why}); choose a new folder")
    existing = folder.parent
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(f"{option}: {existing} is a file, so {folder} cannot be created under it")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f"{option}: {existing} is not writable")
    _check_lock_file(_lock_path(folder), option)
    return folder


def _lock_path(folder: Path) -> Path:
    return folder.parent / f".{folder.name}.lock"


def _check_lock_file(lock: Path, option: str = "--out") -> None:
    """Refuse a lock name held by something that is not a lock this toolkit takes (a user's file or folder)."""
    try:
        info = os.lstat(lock)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise ValueError(f"{option}: its lock {lock} cannot be used ({exc.strerror})") from None
    if not stat.S_ISREG(info.st_mode) or info.st_size > 64:
        raise ValueError(f"{option}: {lock} is in the way of the save's lock and is not one: move it")
    if _LOCK_TEXT.fullmatch(read_bytes(lock, 64, "lock file")) is None:
        raise ValueError(f"{option}: {lock} is in the way of the save's lock and is not one: move it")


@contextmanager
def folder_lock(folder: Path, option: str = "--out") -> Iterator[None]:
    """Hold the lock ``.<name>.lock`` beside ``folder``; another live holder refuses in one line.

    A lock left by a process that is gone is not held (the system releases a ``flock`` with its holder) and is
    taken over; its file is removed on release while still held, so no second writer can hold a removed one.

    Parameters
    ----------
    folder
        The folder written.
    option
        How a refusal names it.

    Raises
    ------
    FileExistsError
        When another process holds the lock.
    """
    from filelock import FileLock, Timeout

    lock_path = _lock_path(folder)
    _check_lock_file(lock_path, option)
    folder.parent.mkdir(parents=True, exist_ok=True)
    lock = FileLock(lock_path, timeout=0)
    try:
        lock.acquire()
    except Timeout:
        raise FileExistsError(
            f"{option}: {folder} is in use by another spacemanip process (its lock {lock_path.name})"
        ) from None
    try:
        yield
    finally:
        try:
            os.unlink(lock_path)
        except OSError:
            pass
        lock.release()


def remove_own(folder: Path, owned: tuple[str, ...]) -> bool:
    """Remove from ``folder`` the regular files named in ``owned`` (and the scratch marker), then the folder if it
    is empty; True when it is gone.  Anything else is left where it is.

    Parameters
    ----------
    folder
        A folder the toolkit wrote.
    owned
        The names it wrote there.
    """
    for name in (*owned, SCRATCH_MARK):
        p = folder / name
        try:
            if stat.S_ISREG(os.lstat(p).st_mode):
                os.unlink(p)
        except OSError:
            continue
    try:
        os.rmdir(folder)
    except OSError:
        return False
    return True


def _scratch_owner(path: Path) -> tuple[int, str] | None:
    """The pid and token in a scratch folder's marker, or None when it is not a save's scratch folder."""
    mark = path / SCRATCH_MARK
    try:
        if not stat.S_ISDIR(os.lstat(path).st_mode) or not stat.S_ISREG(os.lstat(mark).st_mode):
            return None
        text = mark.read_bytes()[:100].decode("ascii").split()
    except (OSError, UnicodeDecodeError):
        return None
    if len(text) != 2 or not text[0].isdigit() or path.name.split(".")[-1] != text[1]:
        return None
    return int(text[0]), text[1]


def _remove_stale_scratch(folder: Path, owned: tuple[str, ...]) -> None:
    """Scratch folders ``.<name>.<pid>.<token>`` beside ``folder`` whose marker names a writer that is gone."""
    for scratch in folder.parent.glob(f".{folder.name}.*.*"):
        owner = _scratch_owner(scratch)
        if owner is not None and owner[0] != os.getpid() and not _alive(owner[0]):
            remove_own(scratch, owned)


def _shown(path: Path) -> str:
    """A path as an error shows it: a name of thousands of characters cut to its two ends."""
    text = str(path)
    return text if len(text) <= 120 else f"{text[:60]}…{text[-40:]}"


def _fresh_folder(parent: Path, prefix: str) -> Path:
    """A new empty folder ``parent/prefix<token>`` marked as this process's scratch, mode 0o777 less the umask."""
    for _ in range(100):
        token = secrets.token_hex(4)
        path = parent / f"{prefix}{token}"
        try:
            os.mkdir(path, 0o777)
        except FileExistsError:
            continue
        (path / SCRATCH_MARK).write_text(f"{os.getpid()} {token}\n", encoding="ascii")
        return path
    raise FileExistsError(f"{parent}: no fresh name for a scratch folder {prefix}*")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextmanager
def folder_writer(folder: Path, owned: tuple[str, ...], recheck=None) -> Iterator[Path]:
    """Yield a scratch folder to fill; on success it becomes ``folder`` whole (see the module's docstring).

    Parameters
    ----------
    folder
        The target, already checked by :func:`check_output_folder`.
    owned
        The names a save of this kind writes: all a previous save's folder may hold, all removed of it.
    recheck
        Called with ``folder`` under the lock, before anything is replaced: :func:`check_output_folder` again, so
        that what is replaced is what was checked.
    """
    with folder_lock(folder):
        if recheck is not None:
            recheck(folder)
        _remove_stale_scratch(folder, owned)
        scratch = _fresh_folder(folder.parent, f".{folder.name}.{os.getpid()}.")
        try:
            yield scratch
            os.unlink(scratch / SCRATCH_MARK)
            if folder.exists():
                old = _fresh_folder(folder.parent, f".{folder.name}.{os.getpid()}.")
                os.unlink(old / SCRATCH_MARK)
                os.rmdir(old)
                os.rename(folder, old)
                os.rename(scratch, folder)
                (old / SCRATCH_MARK).write_text(f"{os.getpid()} {old.name.split('.')[-1]}\n", encoding="ascii")
                remove_own(old, owned)
            else:
                os.rename(scratch, folder)
        finally:
            if scratch.exists() and _scratch_owner(scratch) is not None:
                remove_own(scratch, owned)
