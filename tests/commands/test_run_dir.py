"""Tests of ``jaxuwb.commands.run_dir``: the run directory's pieces that need no training (a
run writing one end to end: tests/commands/test_train.py)."""

from __future__ import annotations

import json

import pytest

from jaxuwb.commands import run_dir
from jaxuwb.learning.presets import SMOKE
from jaxuwb.learning.training import TrainConfig


def test_times_read_as_minutes_and_seconds():
    assert [run_dir.fmt_time(s) for s in (0, 59.4, 60, 3599.6, -3)] == ["0:00", "0:59", "1:00", "60:00", "0:00"]


def test_metrics_rows_are_read_and_damage_is_named(tmp_path):
    path = tmp_path / "metrics.jsonl"
    assert run_dir.read_rows(path) == []
    rows = [dict(step=0, seconds=0.0, eval_return=1.0), dict(step=600, seconds=2.5, eval_return=3.0)]
    path.write_text("\n".join(json.dumps(r) for r in rows) + "\n\n")
    assert run_dir.read_rows(path) == rows
    for bad in (
        '{"step": 0, "seconds": NaN}',
        '{"step": 600, "seconds": 1}\n{"step": 600, "seconds": 2}',
        "[1, 2]",
        "{",
    ):
        path.write_text(bad + "\n")
        with pytest.raises(ValueError, match="is not a metrics row"):
            run_dir.read_rows(path)


def test_a_run_the_trainer_would_not_run_as_asked_is_named():
    assert run_dir.run_length_problem(TrainConfig(**SMOKE)) is None
    assert "must exceed the replay warm-up" in run_dir.run_length_problem(TrainConfig(**{**SMOKE, "num_timesteps": 32}))
    assert "too many" in run_dir.run_length_problem(TrainConfig(**{**SMOKE, "num_evals": 500}))
