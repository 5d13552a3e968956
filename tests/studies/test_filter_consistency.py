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


def test_the_consistency_table_has_a_row_per_ranging_and_method():
    lo, hi = consistency.bounds(10, 2)
    rows = [
        dict(noise=n, method=m, scenario=s, runs=10, nees=2.0, nees_inside=0.9, nees_low=lo, nees_high=hi)
        | dict(nis_per_range=1.0)
        for n in ("paper", "realistic")
        for m in fc.METHODS
        for s in (*fc.SCENARIOS, "training motions")
    ]
    lines = [line for line in fc.markdown(rows).splitlines() if line.startswith("| ")]
    assert len(lines) == 1 + 2 * len(fc.METHODS)
    assert lines[1] == "| paper | SUL-IS | " + " | ".join(["2.00 (90 %) · NIS 1.00"] * (len(fc.SCENARIOS) + 1)) + " |"


def test_the_manoeuvring_motions_get_their_own_table():
    lo, hi = consistency.bounds(10, 2)
    rows = [
        dict(noise="paper", method=m, scenario=s, runs=10, nees=2.0, nees_inside=0.9, nees_low=lo, nees_high=hi)
        | dict(nis_per_range=1.0)
        for m in fc.METHODS
        for s in (*fc.SCENARIOS, "training motions", "figure8")
    ]
    md = fc.markdown(rows)
    assert "### The manoeuvring motions" in md and "| noise | method | figure8 |" in md
    assert sum(line.startswith("| paper |") for line in md.splitlines()) == 2 * len(fc.METHODS)
