"""Tests of ``jaxuwb.tables``: the one markdown table writer."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from jaxuwb import tables


def test_a_table_reads_as_markdown():
    lines = tables.markdown(["method", "line", "circle"], [["GEO", 8.06, "8.93"], ["AUL", 10.5, 10.8]])
    assert lines == [
        "| method | line | circle |",
        "|---|---:|---:|",
        "| GEO | 8.06 | 8.93 |",
        "| AUL | 10.5 | 10.8 |",
    ]
    assert tables.markdown(["a", "b"], [], align="lc")[1] == "|---|:---:|"
    assert tables.markdown(["a", "b", "c"], [["x", "", "y"]])[2] == "| x | | y |"


@given(st.lists(st.lists(st.text(max_size=5), min_size=3, max_size=3), max_size=5))
def test_every_row_has_the_headers_columns_and_pipes_are_escaped(rows):
    lines = tables.markdown(["a", "b", "c"], rows)
    assert len(lines) == len(rows) + 2
    for line, row in zip(lines[2:], rows):
        assert line.replace("\\|", "").count("|") == 4
        assert line == "|" + "|".join(f" {c.replace('|', tables.PIPE)} " if c else " " for c in row) + "|"


def test_bad_tables_are_clear_errors():
    with pytest.raises(ValueError, match="row 1 has 1 cells for 2 columns"):
        tables.markdown(["a", "b"], [[1, 2], [3]])
    with pytest.raises(ValueError, match="align must be 2 letters"):
        tables.markdown(["a", "b"], [], align="lrr")
    with pytest.raises(ValueError, match="align must be 2 letters"):
        tables.markdown(["a", "b"], [], align="lx")
    with pytest.raises(ValueError, match="at least one column"):
        tables.markdown([], [])
