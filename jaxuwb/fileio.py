"""Atomic file writes: every artifact appears whole or not at all.

The data is written to a temporary file beside the target and renamed over it, so an
interrupt, a full disk or an exception while writing leaves any existing file intact.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import io
import os
import shutil
from pathlib import Path
from typing import BinaryIO, Callable, Iterator, Union


def atomic_write(path: Union[str, Path], write: Callable[[BinaryIO], None]) -> Path:
    """Call ``write(f)`` on a temporary binary file, then rename it to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def csv_text(rows, fieldnames, float_format: str | None = None) -> str:
    """``rows`` (dicts) as CSV text with the columns ``fieldnames`` (missing keys left empty,
    extra keys ignored); floats formatted with ``float_format`` (e.g. ``".4f"``) if given."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(fieldnames), lineterminator="\n", restval="", extrasaction="ignore")
    w.writeheader()
    for row in rows:
        w.writerow({k: format(v, float_format) if float_format and isinstance(v, float) else v for k, v in row.items()})
    return buf.getvalue()


def write_text(path: Union[str, Path], text: str) -> Path:
    """Atomically write ``text`` (UTF-8) to ``path``."""
    return atomic_write(path, lambda f: f.write(text.encode()))


def safe_name(text: str, limit: int = 64) -> str:
    """``text`` as one safe path component: every character but letters, digits, ``.``, ``_``
    and ``-`` becomes ``-``, leading dots go (no ``..``, no hidden file), at most ``limit``
    characters; ``"unnamed"`` if nothing is left."""
    out = "".join(c if (c.isascii() and c.isalnum()) or c in "._-" else "-" for c in str(text)).lstrip(".")
    return out[:limit] or "unnamed"


class RunDirError(ValueError):
    """A run directory that cannot be used: a file, in use by another run, holding an earlier
    run's results without ``overwrite``, or refused by the operating system (the path runs
    through a file, a name is too long, no permission)."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _stale_temporaries(path: Path) -> list[Path]:
    """Temporaries of :func:`atomic_write` (``.NAME.PID.tmp``) in ``path`` whose process is gone."""
    out = []
    for p in path.iterdir():
        parts = p.name.split(".")
        if p.name.startswith(".") and len(parts) >= 4 and parts[-1] == "tmp" and parts[-2].isdigit():
            if not _pid_alive(int(parts[-2])):
                out.append(p)
    return out


def _lock(lock: Path) -> int:
    """Take ``lock`` with an exclusive ``flock`` held for the life of the returned descriptor
    (the kernel lets go if the process dies, so no lock is ever stale) and write our pid into it.
    The file at ``lock`` must still be the one locked: a holder unlinks it on release, and a
    claimant that locked the unlinked file tries again. Raises :class:`RunDirError` if another
    live process holds it."""
    for _ in range(100):
        fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:
                pid = os.read(fd, 32).decode(errors="replace").strip()
            finally:
                os.close(fd)
            raise RunDirError(f"{lock.parent} is in use by another run (pid {pid or '?'})") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.write(fd, str(os.getpid()).encode())
            return fd
        os.close(fd)  # we locked a file its holder had just released and unlinked: try again
    raise RunDirError(f"could not lock {lock}")


def clear_dir(path: Path, entries=None) -> None:
    """Remove ``entries`` of the directory ``path`` (default: everything in it but its ``.lock``)."""
    entries = [p for p in Path(path).iterdir() if p.name != ".lock"] if entries is None else entries
    for p in entries:
        shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()


@contextlib.contextmanager
def claim_dir(path: Union[str, Path], overwrite: bool = False, resume: bool = False) -> Iterator[Path]:
    """Hold ``path`` as this process's output directory for the ``with`` block.

    The directory must be new (or empty) unless ``overwrite``, in which case its contents
    are removed first, so a run's files never sit beside another run's — or, with ``resume``,
    an existing directory whose contents the run continues (kept as they are, less the
    temporaries of writes a dead process never finished). A lock file (``.lock``, an exclusive
    ``flock`` holding the pid) keeps two live runs out of one directory; the kernel drops the
    lock of a process that dies, so the next claim takes it over. Raises :class:`RunDirError`.
    """
    path = Path(path)
    lock = path / ".lock"
    try:
        if path.exists() and not path.is_dir():
            raise RunDirError(f"{path} exists and is not a directory")
        if resume and not path.is_dir():
            raise RunDirError(f"{path} is not a run directory: there is nothing to resume")
        path.mkdir(parents=True, exist_ok=True)
        fd = _lock(lock)
    except RunDirError:
        raise
    except (OSError, ValueError) as e:  # under a file, too long a name, no permission, a NUL byte, …
        reason = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
        raise RunDirError(f"cannot use {str(path)[:200]!r} as an output directory: {reason}") from None
    try:
        for p in _stale_temporaries(path):
            p.unlink(missing_ok=True)
        others = [] if resume else [p for p in path.iterdir() if p.name != ".lock"]
        if others and not overwrite:
            raise RunDirError(
                f"{path} already holds results ({', '.join(sorted(p.name for p in others)[:4])}, …); "
                "pass --overwrite to replace them or choose a new --out"
            )
        clear_dir(path, others)
        yield path
    finally:
        lock.unlink(missing_ok=True)
        os.close(fd)
