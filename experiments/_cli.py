"""What every ``python -m experiments.<name>`` command line shares."""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path
from typing import Iterator

from jaxuwb import _checks, fileio


def parser(name: str, doc: str | None) -> argparse.ArgumentParser:
    """An argument parser whose usage reads ``python -m experiments.<name>`` and whose help is the module docstring."""
    return argparse.ArgumentParser(
        prog=f"python -m experiments.{name}", description=doc, formatter_class=argparse.RawDescriptionHelpFormatter
    )


def seed(text: str) -> int:
    """An argparse ``type`` for ``--seed``: an integer in [0, 2³² − 1], else a usage error (exit 2)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    try:
        return _checks.seed(value)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_output(ap: argparse.ArgumentParser, default: str) -> None:
    """``--out DIR`` (new or empty unless ``--overwrite``; see :func:`jaxuwb.fileio.claim_dir`) and ``--overwrite``."""
    ap.add_argument(
        "--out",
        type=Path,
        default=Path(default),
        help="output directory, new unless --overwrite (default: %(default)s)",
    )
    ap.add_argument("--overwrite", action="store_true", help="replace the results already in --out (default: refuse)")


@contextlib.contextmanager
def claimed(ap: argparse.ArgumentParser, args) -> Iterator[Path]:
    """``args.out`` claimed for this run (:func:`jaxuwb.fileio.claim_dir`, ``--overwrite``); a
    directory that cannot be claimed is a usage error (exit 2), not a traceback."""
    try:
        with fileio.claim_dir(args.out, overwrite=args.overwrite):
            yield args.out
    except fileio.RunDirError as e:
        ap.error(str(e))


def write_tables(out: Path, name: str, rows: list[dict], columns, md: str) -> None:
    """``name``.csv (every row, floats to 4 decimals) and ``name``.md in ``out``; the Markdown is printed."""
    fileio.write_text(out / f"{name}.csv", fileio.csv_text(rows, columns, ".4f"))
    fileio.write_text(out / f"{name}.md", md)
    print("\n" + md)
