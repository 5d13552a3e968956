"""Tests of ``python -m studies.robustness``."""

from __future__ import annotations

import csv

import pytest


@pytest.mark.slow
def test_robustness_experiment_writes_its_table_and_figure(tmp_path):
    from studies import robustness

    chosen = ["nominal", "σ × 2", "latency 1 step", "realistic (all)"]
    argv = ["--methods", "SUL-IS", "AUL-IS", "--realizations", "4", "--perturbations", *chosen]
    out = robustness.main(argv + ["--out", str(tmp_path / "r")])
    with open(out / "robustness.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * len(chosen) * 3 * 2  # two estimators on the same runs
    cell = {
        (r["method"], r["perturbation"], r["scenario"]): float(r["mu_cm"]) for r in rows if r["estimator"] == "nlls"
    }
    filt = {(r["method"], r["perturbation"], r["scenario"]): float(r["mu_cm"]) for r in rows if r["estimator"] == "ekf"}
    assert filt[("AUL-IS", "nominal", "line")] < cell[("AUL-IS", "nominal", "line")]
    # the static robot does not move, so actuation perturbations cannot change its numbers
    assert cell[("SUL-IS", "latency 1 step", "line")] == pytest.approx(cell[("SUL-IS", "nominal", "line")])
    assert cell[("SUL-IS", "σ × 2", "line")] > 1.5 * cell[("SUL-IS", "nominal", "line")]
    assert (
        (out / "robustness.png").stat().st_size > 10_000
        and "one perturbation at a time" in (out / "robustness.md").read_text()
        and "estimator: ekf" in (out / "robustness.md").read_text()
    )


@pytest.mark.parametrize("argv", [["--realizations", "0"], ["--methods", "no-such-method"], ["--seed", "-1"]])
def test_bad_arguments_are_usage_errors_before_anything_is_written(tmp_path, argv):
    from studies import robustness

    with pytest.raises(SystemExit) as e:
        robustness.main([*argv, "--out", str(tmp_path / "o")])
    assert e.value.code == 2 and not (tmp_path / "o").exists()
