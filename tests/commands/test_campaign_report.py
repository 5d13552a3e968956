"""Tests of ``jaxuwb.commands.campaign_report``: the campaign's tables from rows (the campaign
writing them end to end: tests/commands/test_campaign.py)."""

from __future__ import annotations

import csv

from jaxuwb.commands import campaign_report


def _row(method, scenario, mu, estimator="nlls"):
    return dict(
        method=method,
        scenario=scenario,
        distance_cm=85,
        estimator=estimator,
        mu_cm=mu,
        sigma_cm=1.0,
        median_cm=mu,
        p95_cm=2 * mu,
        collision_fraction=0.0,
        nonconverged_fraction=0.0,
        n_realizations=4,
    )


def test_the_csv_has_the_campaign_columns(tmp_path):
    rows = [_row("AUL-IS", "line", 9.0), _row("SUL-IS", "line", 12.0)]
    campaign_report.write_csv(rows, tmp_path / "results.csv")
    read = list(csv.DictReader(open(tmp_path / "results.csv")))
    assert list(read[0]) == list(campaign_report.COLUMNS) and float(read[1]["mu_cm"]) == 12.0


def test_the_markdown_pairs_an_active_method_with_its_static_twin():
    rows = [_row("AUL-IS", s, 9.0) for s in ("line", "circle")] + [_row("SUL-IS", s, 12.0) for s in ("line", "circle")]
    assert campaign_report.twin_pairs(["AUL-IS", "SUL-IS"]) == [("AUL-IS", "SUL-IS")]
    md = campaign_report.markdown(rows, ["AUL-IS", "SUL-IS"], [85])
    assert "AUL-IS" in md and "SUL-IS" in md and "25" in md  # (12 − 9) / 12: a 25 % reduction
