"""Tests of ``python -m experiments.campaign``."""

from __future__ import annotations

import csv

import pytest

from jaxuwb.assessment import evaluation
from jaxuwb.commands import campaign


@pytest.mark.slow
def test_reduced_campaign_writes_schema_and_figures(tmp_path):
    methods = ["SUL-IS", "AUL-IS", "GEO-IS"]
    argv = ["--realizations", "8", "--distances", "70", "150", "--methods", *methods]
    out = campaign.main(argv + ["--out", str(tmp_path / "c")])
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0].keys()) == campaign.COLUMNS
    assert len(rows) == len(methods) * 6 * 2 * 2  # two estimators on the same runs
    cells = {(r["method"], r["estimator"], r["scenario"], float(r["distance_cm"])) for r in rows}
    assert cells == {
        (m, e, s, d) for m in methods for e in ("nlls", "ekf") for s in campaign.SCENARIOS for d in (70.0, 150.0)
    }
    mu = {(r["method"], r["estimator"], r["scenario"], float(r["distance_cm"])): float(r["mu_cm"]) for r in rows}
    assert mu[("AUL-IS", "ekf", "line", 70.0)] < mu[("AUL-IS", "nlls", "line", 70.0)]
    for r in rows:
        assert float(r["mu_cm"]) > 0 and float(r["sigma_cm"]) >= 0 and int(r["n_realizations"]) == 8
        assert 0 <= float(r["collision_fraction"]) <= 1
    md = (out / "results.md").read_text()
    assert "**" in md and "AUL-IS vs SUL-IS" in md and "GEO-IS vs SUL-IS" in md
    assert "by estimator: nlls → ekf" in md and "## Estimator: ekf" in md
    for name in (
        "trajectories.png",
        "error_over_time.png",
        "reduction.png",
        "estimators_over_time.png",
        "filter_trajectory.png",
    ):
        assert (out / name).stat().st_size > 10_000


@pytest.mark.slow
def test_campaign_cell_equals_evaluate():
    rows = campaign.run_cells(["SUL-EQ"], [70.0, 100.0], 16, log=lambda *_: None, estimators=("nlls", "ekf"))
    for est in ("nlls", "ekf"):
        r = next(r for r in rows if r["scenario"] == "circle" and r["distance_cm"] == 100.0 and r["estimator"] == est)
        e = evaluation.evaluate("SUL-EQ", "circle", 1.0, n_realizations=16, estimator=est)
        assert r["mu_cm"] == pytest.approx(e.mu_cm, rel=1e-4)


@pytest.mark.parametrize(
    "argv",
    [
        ["--methods", "AUL-XX"],
        ["--distances", "-5"],
        ["--distances", "far"],
        ["--realizations", "0"],
        ["--estimators", "kalman"],
    ],
)
def test_bad_arguments(argv, tmp_path):
    with pytest.raises(SystemExit):
        campaign.main(argv + ["--out", str(tmp_path / "x")])


@pytest.mark.parametrize("distance", ["0.85", "1e30", "35", "nan"])
def test_campaign_rejects_distances_outside_the_valid_range(distance, tmp_path, capsys):
    from jaxuwb.commands import campaign

    with pytest.raises(SystemExit) as e:
        campaign.main(["--distances", distance, "--out", str(tmp_path / "c"), "--realizations", "2"])
    assert e.value.code == 2 and "collision" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_seeds_dir_reports_a_run_over_its_seeds(tmp_path):
    """A multi-seed run's seeds are run as methods and summarised as mean ± std [min–max], with
    the ratio to each named method; here the run's two "seeds" are the shipped AUL-IS and AUL-EQ."""
    import shutil

    import numpy as np

    from jaxuwb.deploy import checkpoint

    run = tmp_path / "two-seeds"
    for s, shipped in ((0, "aul-is"), (1, "aul-eq")):
        (run / f"s{s}").mkdir(parents=True)
        with checkpoint.locate(shipped) as path:
            shutil.copy(path, run / f"s{s}" / "policy.npz")
    (run / "seeds.csv").write_text("seed,selected\n0,0\n1,1\nmean,\n")
    other = tmp_path / "one-seed"
    (other / "s3").mkdir(parents=True)
    shutil.copy(run / "s0" / "policy.npz", other / "s3" / "policy.npz")
    argv = ["--realizations", "8", "--distances", "85", "--scenarios", "line", "circle", "--estimators", "nlls"]
    out = campaign.main(
        argv
        + ["--methods", "AUL-IS", "AUL-EQ", "--seeds-dir", str(run), str(other), "--no-figures"]
        + ["--out", str(tmp_path / "c")]
    )
    with open(out / "results.csv") as f:
        mu = {(r["method"], r["scenario"]): float(r["mu_cm"]) for r in csv.DictReader(f)}
    for s in ("line", "circle"):  # the same policy, the same noise seed: the same numbers
        assert mu[str(run / "s0" / "policy.npz"), s] == mu["AUL-IS", s]
        assert mu[str(run / "s1" / "policy.npz"), s] == mu["AUL-EQ", s]
    md = (out / "seeds.md").read_text()
    v = np.array([mu["AUL-IS", "line"], mu["AUL-EQ", "line"]])
    assert f"| 85 | two-seeds (2 seeds) | {v.mean():.2f} ± {v.std():.2f} [{v.min():.2f}–{v.max():.2f}] |" in md
    assert f"| 85 | … ÷ AUL-IS | {v.mean() / v[0]:.3f} |" in md
    assert f"| 85 | … ÷ one-seed's mean | {v.mean() / v[0]:.3f} |" in md
    assert (out / "seeds.png").stat().st_size > 10_000  # drawn from the table, even with --no-figures
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(SystemExit):
        campaign.main(["--seeds-dir", str(empty), "--out", str(tmp_path / "x")])
