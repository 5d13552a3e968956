"""Tests of ``jaxuwb.commands.seed_report``: the shipping rule and the seeds' report (the seeds'
training itself: tests/commands/test_train.py)."""

from __future__ import annotations

from jaxuwb.commands.seed_report import RECORD_FIELDS, seeds_report, select_seed
from jaxuwb.sim.scenarios import SCENARIOS


def test_shipping_rule_is_the_median_training_return():
    recs = [
        dict(seed=s, final_eval_return=r, line_cm=m)
        for s, r, m in [(0, 280.0, 9.0), (1, 290.0, 12.0), (2, 285.0, 8.0), (3, 270.0, 7.0), (4, 288.0, 11.0)]
    ]
    assert select_seed(recs) == 2  # median return, whatever the evaluation numbers say
    assert select_seed(recs[:4]) == 0  # even count: the lower median (270, **280**, 285, 290)
    assert select_seed(recs[:1]) == 0


def test_the_report_names_the_selected_seed_and_every_seed_row():
    recs = [
        dict(
            seed=s,
            final_eval_return=r,
            train_seconds=60.0 + s,
            max_collision_fraction=0.0,
            **{f"{name}_cm": m + k for k, name in enumerate(SCENARIOS)},
        )
        for s, r, m in [(0, 280.0, 9.0), (1, 290.0, 12.0), (2, 285.0, 8.0)]
    ]
    csv_text, md = seeds_report(recs, "robust", 200.0)
    first = [line.split(",")[0] for line in csv_text.strip().splitlines()]
    assert first == ["seed", "0", "1", "2", "mean", "std", "min", "max"]
    assert "| 2 (selected) |" in md and "Selected for shipping: seed 2" in md
    assert set(RECORD_FIELDS) >= {"train_seconds", "final_eval_return", "max_collision_fraction"}
