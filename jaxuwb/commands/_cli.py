"""What every command line shares (``jaxuwb <command>``, ``python -m experiments.<name>``)."""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path
from typing import Iterator

from jaxuwb import _checks, fileio, hosts  # hosts imports JAX on first use only: realtime imports none

#: the program name a command's usage reads: ``python -m experiments.<name>`` from a checkout, set to
#: ``jaxuwb <command>`` by the installed entry point (:func:`jaxuwb.commands.main`)
PROG: str | None = None


def parser(name: str, doc: str | None) -> argparse.ArgumentParser:
    """An argument parser whose usage reads :data:`PROG` (``python -m experiments.<name>`` unless the
    ``jaxuwb`` command set it; a dotted ``name`` such as ``studies.floor`` is the module itself) and
    whose help is the module docstring."""
    return argparse.ArgumentParser(
        prog=PROG or f"python -m {name if '.' in name else 'experiments.' + name}",
        description=doc,
        formatter_class=argparse.RawDescriptionHelpFormatter,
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


def count(lo: int, hi: int):
    """An argparse ``type``: an integer in [``lo``, ``hi``], else a usage error (exit 2) naming the bounds."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be in [{lo}, {hi}], got {value}")
        return value

    parse.__name__ = f"integer in [{lo}, {hi}]"  # what argparse names in its error
    return parse


def add_noises(
    ap: argparse.ArgumentParser, default: list[str], choices, flag: str = "--noise", what: str = "ranging models"
) -> None:
    """``flag NAME …``: one or more ranging models (or kinds) of ``choices``, in any case."""
    ap.add_argument(
        flag,
        nargs="+",
        default=list(default),
        type=str.lower,
        choices=list(choices),
        help=f"{what} (default: %(default)s)",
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


@contextlib.contextmanager
def claimed(ap: argparse.ArgumentParser, args) -> Iterator[Path]:
    """``args.out`` claimed for this run (:func:`jaxuwb.fileio.claim_dir`, ``--overwrite``); a
    directory that cannot be claimed is a usage error (exit 2), not a traceback.

    A run never leaves a silent half behind. A ``ValueError`` (bad input the checks before the
    claim could not see) or an ``OSError`` (a disk that refuses a write) inside the block removes
    everything the run wrote — the claim guarantees that the directory held nothing else — and
    the directory itself if the claim made it, then is one usage-error line (exit 2). Anything
    else (an interrupt, a bug) leaves the files with :data:`INCOMPLETE` beside them, naming the
    error, and is raised as it is."""
    made = not args.out.exists()
    failure = None
    try:
        with fileio.claim_dir(args.out, overwrite=args.overwrite):
            try:
                yield args.out
            except (ValueError, OSError) as e:
                failure = e
                with contextlib.suppress(OSError):
                    fileio.clear_dir(args.out)
            except SystemExit:
                raise
            except BaseException as e:
                with contextlib.suppress(OSError):
                    fileio.write_text(args.out / INCOMPLETE, f"this run stopped before it finished: {e!r}\n")
                raise
    except fileio.RunDirError as e:
        ap.error(str(e))
    if failure is not None:
        if made:
            with contextlib.suppress(OSError):
                args.out.rmdir()
        reason = str(failure).strip().splitlines()[0] if str(failure).strip() else type(failure).__name__
        ap.error(f"{reason[:500]} (nothing was kept in {args.out})")


#: the file a run that stopped half-way leaves beside its partial results (:func:`claimed`)
INCOMPLETE = "INCOMPLETE.txt"


def write_tables(out: Path, name: str, rows: list[dict], columns, md: str) -> None:
    """``name``.csv (every row, floats to 4 decimals) and ``name``.md in ``out``; the Markdown is printed."""
    fileio.write_text(out / f"{name}.csv", fileio.csv_text(rows, columns, ".4f"))
    fileio.write_text(out / f"{name}.md", md)
    print("\n" + md)


def add_hosts(ap: argparse.ArgumentParser) -> None:
    """``--coordinator HOST:PORT --num-processes N --process-id I``: run as one of N processes of
    one JAX runtime (:func:`jaxuwb.hosts.initialize`); every process gets the same command line
    but its own ``--process-id``."""
    g = ap.add_argument_group("several processes or hosts (jax.distributed)")
    g.add_argument("--coordinator", default=None, metavar="HOST:PORT", help="process 0's address, the same for all")
    g.add_argument("--num-processes", type=int, default=None, metavar="N", help="how many processes take part")
    g.add_argument("--process-id", type=int, default=None, metavar="I", help="this process's index, 0 … N−1")


def join_hosts(ap: argparse.ArgumentParser, args) -> None:
    """Join the processes ``--coordinator``/``--num-processes``/``--process-id`` name (all three or
    none); a malformed set is a usage error (exit 2)."""
    given = [args.coordinator is not None, args.num_processes is not None, args.process_id is not None]
    if not any(given):
        return
    if not all(given):
        ap.error("--coordinator, --num-processes and --process-id go together")
    try:
        hosts.initialize(args.coordinator, args.num_processes, args.process_id)
    except ValueError as e:
        ap.error(str(e))
