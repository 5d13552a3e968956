import csv

import numpy as np
import pytest

from experiments import campaign
from jaxuwb.assessment import evaluation


def test_reduced_campaign_writes_schema_and_figures(tmp_path):
    out = campaign.main(["--realizations", "8", "--distances", "70", "150", "--out", str(tmp_path / "c")])
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0].keys()) == campaign.COLUMNS
    assert len(rows) == len(evaluation.METHODS) * 6 * 2
    cells = {(r["method"], r["scenario"], float(r["distance_cm"])) for r in rows}
    assert cells == {(m, s, d) for m in evaluation.METHODS for s in campaign.SCENARIOS for d in (70.0, 150.0)}
    for r in rows:
        assert float(r["mu_cm"]) > 0 and float(r["sigma_cm"]) >= 0 and int(r["n_realizations"]) == 8
        assert 0 <= float(r["collision_fraction"]) <= 1
    md = (out / "results.md").read_text()
    assert "**" in md and "AUL-IS vs SUL-IS" in md and "GEO-IS vs SUL-IS" in md
    for name in ("trajectories.png", "error_over_time.png", "reduction.png"):
        assert (out / name).stat().st_size > 10_000


def test_method_and_scenario_names_round_trip():
    for m in evaluation.METHODS:
        assert evaluation.controller(m).name == m
    rows = campaign.run_cells(["SUL-IS"], [85.0], 2, log=lambda *_: None)
    assert [r["scenario"] for r in rows] == list(campaign.SCENARIOS)


def test_campaign_cell_equals_evaluate():
    rows = campaign.run_cells(["SUL-EQ"], [70.0, 100.0], 16, log=lambda *_: None)
    r = next(r for r in rows if r["scenario"] == "circle" and r["distance_cm"] == 100.0)
    e = evaluation.evaluate("SUL-EQ", "circle", 1.0, n_realizations=16)
    assert r["mu_cm"] == pytest.approx(e.mu_cm, rel=1e-5)


@pytest.mark.parametrize(
    "argv", [["--methods", "AUL-XX"], ["--distances", "-5"], ["--distances", "far"], ["--realizations", "0"]]
)
def test_bad_arguments(argv, tmp_path):
    with pytest.raises(SystemExit):
        campaign.main(argv + ["--out", str(tmp_path / "x")])


def test_geo_is_is_active_and_collision_free():
    geo = evaluation.evaluate("GEO-IS", "line", 0.85, n_realizations=50)
    static = evaluation.evaluate("SUL-IS", "line", 0.85, n_realizations=50)
    assert geo.mu_cm < static.mu_cm
    assert geo.collision_fraction == 0.0
    assert np.isfinite(geo.sigma_cm)


def test_robustness_experiment_writes_its_table_and_figure(tmp_path):
    from experiments import robustness

    out = robustness.main(["--methods", "SUL-IS", "AUL-IS", "--realizations", "4", "--out", str(tmp_path / "r")])
    with open(out / "robustness.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * len(robustness.PERTURBATIONS) * 3
    cell = {(r["method"], r["perturbation"], r["scenario"]): float(r["mu_cm"]) for r in rows}
    # the static robot does not move, so actuation perturbations cannot change its numbers
    assert cell[("SUL-IS", "latency 1 step", "line")] == pytest.approx(cell[("SUL-IS", "nominal", "line")])
    assert cell[("SUL-IS", "σ × 2", "line")] > 1.5 * cell[("SUL-IS", "nominal", "line")]
    assert (out / "robustness.png").stat().st_size > 10_000 and "one perturbation at a time" in (
        out / "robustness.md"
    ).read_text()
