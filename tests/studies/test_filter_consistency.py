"""``python -m studies.filter_consistency --sweep``: its table counts the cells inside the bounds."""

from __future__ import annotations

from jaxuwb.assessment import consistency
from jaxuwb.estimation.tracking import Tracker
from studies import filter_consistency as fc


def test_sweep_table_counts_the_cells_inside_the_bounds():
    lo, hi = consistency.bounds(100, 2)
    rows = [
        dict(tuning=t, scenario=s, runs=100, nees=v, nees_inside=0.0, nees_low=lo, nees_high=hi, mle_cm=2.0)
        for t, values in (("a", (lo - 0.01, 2.0, hi + 0.01)), ("b", (lo, hi, 2.0)))
        for s, v in zip(("front", "line", "circle"), values)
    ]
    md = fc.sweep_markdown(rows)
    assert "| a | " in md and "| 1 of 3 |" in md and "| 3 of 3 |" in md
    assert md.count("\n| ") == 3  # header and one row per tuning


def test_sweep_tunings_are_trackers_and_the_shipped_one_is_first():
    first, *rest = fc.SWEEP.items()
    assert first[1] is None and "shipped" in first[0]
    assert all(isinstance(t, Tracker) for _, t in rest)
