"""Atomic file writes: every artifact appears whole or not at all.

The data is written to a temporary file beside the target and renamed over it, so an
interrupt, a full disk or an exception while writing leaves any existing file intact.
"""

from __future__ import annotations

import contextlib
import csv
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


class RunDirError(ValueError):
    """A run directory that cannot be used: a file, in use by another run, or holding an
    earlier run's results without ``overwrite``."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def claim_dir(path: Union[str, Path], overwrite: bool = False, resume: bool = False) -> Iterator[Path]:
    """Hold ``path`` as this process's output directory for the ``with`` block.

    The directory must be new (or empty) unless ``overwrite``, in which case its contents
    are removed first, so a run's files never sit beside another run's — or, with ``resume``,
    an existing directory whose contents the run continues (kept as they are). A lock file
    (``.lock``, holding the pid) keeps two live runs out of one directory; a lock left by a
    dead process is taken over. Raises :class:`RunDirError`.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise RunDirError(f"{path} exists and is not a directory")
    if resume and not path.is_dir():
        raise RunDirError(f"{path} is not a run directory: there is nothing to resume")
    path.mkdir(parents=True, exist_ok=True)
    lock = path / ".lock"
    try:
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        try:
            pid = int(lock.read_text().strip() or 0)
        except (OSError, ValueError):
            pid = 0
        if pid and pid != os.getpid() and _pid_alive(pid):
            raise RunDirError(f"{path} is in use by another run (pid {pid})") from None
        lock.unlink(missing_ok=True)  # stale: its process is gone
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    with os.fdopen(fd, "w") as f:
        f.write(str(os.getpid()))
    try:
        others = [] if resume else [p for p in path.iterdir() if p.name != ".lock"]
        if others and not overwrite:
            raise RunDirError(
                f"{path} already holds results ({', '.join(sorted(p.name for p in others)[:4])}, …); "
                "pass --overwrite to replace them or choose a new --out"
            )
        for p in others:
            shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
        yield path
    finally:
        lock.unlink(missing_ok=True)
