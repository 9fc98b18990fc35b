"""Writing a folder whole: checked before anything runs, written in scratch, renamed into place, locked.

A folder of results appears complete or not at all: it is written into a
fresh scratch folder beside its target and renamed into place (a previous
one renamed away first, then removed).  A lock file beside it, holding its
writer's pid, refuses a second writer while the first lives; the scratch
folders and locks of writers that were killed are removed by the next one.
"""

from __future__ import annotations

import os
import secrets
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["check_output_folder", "folder_writer"]

NAME_MAX = 255  # bytes of one name on Linux's file systems (ext4, xfs, btrfs, tmpfs)
SCRATCH_SUFFIX = 32  # what ".<name>.<pid>.<8 hex>" and ".<name>.lock" add to a folder's name, with room


def check_output_folder(folder: str | Path, owned: tuple[str, ...]) -> Path:
    """``folder`` as a place to write, or a ``ValueError`` saying why not.

    It must be named, not be a file, not lie under a file, be writable where
    it would be created, not be held by another live writer, and, when it
    exists, hold nothing but the files in ``owned`` (a write replaces the
    folder whole, so a user's other files are never removed).

    Parameters
    ----------
    folder
        The ``--out`` folder.
    owned
        The names a previous write of the same kind left there.
    """
    if str(folder).strip() == "":
        raise ValueError("--out: expected a folder name, got an empty string")
    folder = Path(folder).expanduser().absolute()
    longest = NAME_MAX - SCRATCH_SUFFIX
    if len(os.fsencode(folder.name)) > longest:
        raise ValueError(
            f"--out: the folder's name is {len(os.fsencode(folder.name))} bytes, longer than {longest} (the file "
            f"system's {NAME_MAX} less room for the save's scratch and lock names beside it)"
        )
    try:
        os.lstat(folder)
    except (FileNotFoundError, NotADirectoryError):  # new, or under a file: said below
        pass
    except OSError as exc:  # a name too long for the file system, a component that is not a folder, ...
        raise ValueError(f"--out: {_shown(folder)} cannot be a folder ({exc.strerror})") from None
    if folder.is_symlink():  # a save renames a new folder over the name: the link itself would be replaced
        raise ValueError(
            f"--out: {folder} is a symbolic link (to {os.readlink(folder)}); a save replaces the folder whole and "
            "would replace the link: name the folder itself"
        )
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"--out: {folder} is a file, not a folder")
    if folder.exists():
        foreign = sorted(p.name for p in folder.iterdir() if p.name not in owned)
        if foreign:
            raise ValueError(
                f"--out: {folder} holds other files ({', '.join(foreign[:3])}{', …' if len(foreign) > 3 else ''}): "
                "a save replaces the folder whole; choose a new or a run's folder"
            )
    lock = folder.parent / f".{folder.name}.lock"
    holder = _pid_in(lock.read_text(errors="replace").strip()) if lock.is_file() else None
    if holder is not None and holder != os.getpid() and _alive(holder):
        raise ValueError(f"--out: {folder} is being written by another save (pid {holder})")
    existing = folder.parent
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(f"--out: {existing} is a file, so {folder} cannot be created under it")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f"--out: {existing} is not writable")
    return folder


@contextmanager
def _save_lock(folder: Path):
    """Hold ``.<folder>.lock`` beside ``folder`` (its holder's pid inside); a live holder refuses the save."""
    lock = folder.parent / f".{folder.name}.lock"
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            break
        except FileExistsError:
            holder = _pid_in(lock.read_text(errors="replace").strip()) if lock.exists() else None
            if holder is not None and _alive(holder):
                raise FileExistsError(f"{folder}: another save (pid {holder}) is writing it") from None
            lock.unlink(missing_ok=True)  # its holder died: the lock is stale
    else:
        raise FileExistsError(f"{folder}: its lock {lock} cannot be taken")
    try:
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        yield
    finally:
        lock.unlink(missing_ok=True)


def _remove_stale_scratch(folder: Path) -> None:
    """Scratch folders ``.<name>.<pid>.*`` beside ``folder`` whose writer is gone (killed mid-save)."""
    for scratch in folder.parent.glob(f".{folder.name}.*.*"):
        pid = _pid_in(scratch.name[len(folder.name) + 2 :].split(".")[0])
        if scratch.is_dir() and pid is not None and (pid == os.getpid() or not _alive(pid)):
            shutil.rmtree(scratch, ignore_errors=True)


def _shown(path: Path) -> str:
    """A path as an error shows it: a name of thousands of characters cut to its two ends."""
    text = str(path)
    return text if len(text) <= 120 else f"{text[:60]}…{text[-40:]}"


def _fresh_folder(parent: Path, prefix: str) -> Path:
    """A new empty folder ``parent/prefix<random>``, made with mode 0o777 less the umask (as ``mkdir`` makes
    any folder; ``tempfile.mkdtemp``'s 0o700 would leave a saved run readable by its owner only)."""
    for _ in range(100):
        path = parent / f"{prefix}{secrets.token_hex(4)}"
        try:
            os.mkdir(path, 0o777)
            return path
        except FileExistsError:
            continue
    raise FileExistsError(f"{parent}: no fresh name for a scratch folder {prefix}*")


def _pid_in(text: str) -> int | None:
    return int(text) if text.isdigit() else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextmanager
def folder_writer(folder: Path) -> Iterator[Path]:
    """Yield a scratch folder to fill; on success it becomes ``folder`` whole (see the module's docstring).

    Parameters
    ----------
    folder
        The target, already checked by :func:`check_output_folder`.
    """
    folder.parent.mkdir(parents=True, exist_ok=True)
    with _save_lock(folder):
        _remove_stale_scratch(folder)
        scratch = _fresh_folder(folder.parent, f".{folder.name}.{os.getpid()}.")
        try:
            yield scratch
            if folder.exists():
                old = _fresh_folder(folder.parent, f".{folder.name}.{os.getpid()}.")
                os.rmdir(old)
                os.rename(folder, old)
                os.rename(scratch, folder)
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.rename(scratch, folder)
        finally:
            shutil.rmtree(scratch, ignore_errors=True)
