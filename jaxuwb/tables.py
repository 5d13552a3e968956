"""Markdown tables, the one writer every report uses (the commands' summaries and the studies'
pages): a header, rows of cells and each column's alignment in, GitHub-flavoured lines out.
Plumbing: imports no other jaxuwb module."""

from __future__ import annotations

from typing import Iterable, Sequence

#: a column's alignment → its separator cell: left, right or centre
ALIGN = {"l": "---", "r": "---:", "c": ":---:"}
#: a ``|`` inside a cell, escaped
PIPE = "\\|"


def markdown(header: Sequence[str], rows: Iterable[Sequence[object]], align: str | None = None) -> list[str]:
    """The lines of a markdown table: ``header`` the column titles, ``rows`` each a sequence of one
    cell per column (a string as it is, anything else through ``str``), ``align`` one letter per
    column from :data:`ALIGN` (default: the first column left, the others right, as numbers are).
    A ``|`` inside a cell is escaped; an empty cell reads ``| |``. ``ValueError`` for a row or an
    alignment of another width."""
    header = [str(h) for h in header]
    n = len(header)
    if n == 0:
        raise ValueError("a table needs at least one column")
    align = "l" + "r" * (n - 1) if align is None else align
    if len(align) != n or any(a not in ALIGN for a in align):
        raise ValueError(f"align must be {n} letters from {''.join(ALIGN)}, got {align!r}")
    lines = [_row(header), "|" + "|".join(ALIGN[a] for a in align) + "|"]
    for i, row in enumerate(rows):
        cells = [c if isinstance(c, str) else str(c) for c in row]
        if len(cells) != n:
            raise ValueError(f"row {i} has {len(cells)} cells for {n} columns: {cells!r}")
        lines.append(_row(cells))
    return lines


def _row(cells: Sequence[str]) -> str:
    """``| a | b |``; an empty cell is ``| |``."""
    return "|" + "|".join(f" {c.replace('|', PIPE)} " if c else " " for c in cells) + "|"
