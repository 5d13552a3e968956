"""Tests of ``python -m studies.placement_bound``."""

from __future__ import annotations

import csv

import pytest

from studies import placement_bound


@pytest.mark.slow
def test_floor_table_has_both_estimators(tmp_path):
    out = placement_bound.main(["--noise", "paper", "--realizations", "3", "--out", str(tmp_path / "b")])
    with open(out / "bound.csv") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == placement_bound.COLUMNS
    by = {(r["estimator"], r["x_m"], r["y_m"]): float(r["mu_cm"]) for r in rows}
    assert {e for e, _, _ in by} == {"nlls", "ekf"}
    # a still tag: the filter averages over the episode and beats the per-step fix everywhere
    assert all(by[("ekf", x, y)] < by[("nlls", x, y)] for _, x, y in by)
    md = (out / "bound.md").read_text()
    assert "| paper | nlls |" in md and "| paper | ekf |" in md
    assert (out / "bound.png").stat().st_size > 10_000


def test_bad_arguments(tmp_path):
    with pytest.raises(SystemExit):
        placement_bound.main(["--realizations", "0", "--out", str(tmp_path / "x")])
