"""What every ``python -m experiments.<name>`` command line shares."""

from __future__ import annotations

import argparse
from pathlib import Path


def parser(name: str, doc: str | None) -> argparse.ArgumentParser:
    """An argument parser whose usage reads ``python -m experiments.<name>`` and whose help is the module docstring."""
    return argparse.ArgumentParser(
        prog=f"python -m experiments.{name}", description=doc, formatter_class=argparse.RawDescriptionHelpFormatter
    )


def add_output(ap: argparse.ArgumentParser, default: str) -> None:
    """``--out DIR`` (new or empty unless ``--overwrite``; see :func:`jaxuwb.fileio.claim_dir`) and ``--overwrite``."""
    ap.add_argument(
        "--out",
        type=Path,
        default=Path(default),
        help="output directory, new unless --overwrite (default: %(default)s)",
    )
    ap.add_argument("--overwrite", action="store_true", help="replace the results already in --out (default: refuse)")
