"""Tests of ``python -m studies.filter_policy``."""

from __future__ import annotations

import pytest

from jaxuwb.commands.campaign import seed_policies
from studies import filter_policy as fp


def _rows(seeds, trained_mu, other=(), heldout=False, collides=0.0):
    """Fake cells: every baseline, the ``seeds`` at ``trained_mu`` + 0.1·i and the ``other`` runs at
    2.0 cm, under every ranging model, on the three scenarios (and, ``heldout``, the held-out
    motions under realistic ranging, where the ``other`` runs collide ``collides`` of the steps)."""
    rows = []
    for noise in fp.NOISES:
        scenarios = fp.SCENARIOS + (fp.HELDOUT_SCENARIOS if heldout and noise == fp.HELDOUT_NOISE else ())
        for m, mu, col in (
            [
                ("AUL-IS", 3.0, 0.0),
                ("AUL-IS-robust", 2.9, 0.001),
                ("GEO-IS", 3.2, 0.0),
                ("GEO-IS-filter", 3.1, 0.0),
                ("GEO-IS-tracking", 3.3, 0.0),
                ("GEO-IS-weave", 3.25, 0.0),
            ]
            + [(str(p), trained_mu + 0.1 * i, 0.0) for i, p in enumerate(seeds)]
            + [(str(p), 2.0, collides) for p in other]
        ):
            for s in scenarios:
                c = col if s in fp.HELDOUT_SCENARIOS else 0.0
                for est, scale in (("ekf", 1.0), ("nlls", 3.0)):
                    rows.append(
                        dict(noise=noise, method=m, estimator=est, scenario=s, mu_cm=scale * mu, collision_fraction=c)
                    )
    return rows


def test_summary_reports_the_seeds_and_the_verdict(tmp_path):
    for s in (0, 1, 2):
        (tmp_path / f"s{s}").mkdir()
        (tmp_path / f"s{s}" / "policy.npz").write_bytes(b"")
    (tmp_path / "seeds.csv").write_text("seed,selected\n0,0\n1,1\n2,0\nmean,\n")
    seeds, chosen = seed_policies(tmp_path)
    assert [p.parent.name for p in seeds] == ["s0", "s1", "s2"] and chosen == 1
    group = fp.Group("filter-seeds", seeds, chosen)
    md, wins = fp.summarize(_rows(seeds, 3.5), [group])
    assert not wins and "**filter-seeds**: fails a target; it is not shipped." in md
    assert "| paper | filter-seeds (3 seeds) | 3.60 ± 0.08" in md
    assert "3.60 ± 0.08 [3.50–3.70] (10.8)" in md  # mean ± std [min–max] (NLLS mean) over the seeds
    assert "| paper | … seed 1 | 3.60 | 3.60 | 3.60 |" in md
    assert "| miluv | … mean ÷ GEO-IS-tracking + filter | 1.09 | 1.09 | 1.09 |" in md
    assert "| realistic, seed mean: ≤ 0.9× GEO-IS-tracking on each cell | 1.09 / 1.09 / 1.09 | **no** |" in md
    assert "| paper: seed mean ≤ 1.03× AUL-IS-robust on each cell | 1.24 / 1.24 / 1.24 | **no** |" in md
    better = [tmp_path / "b" / "s0" / "policy.npz"]
    md, wins = fp.summarize(_rows(seeds, 3.5, better, heldout=True), [group, fp.Group("b", better, None)])
    assert wins and "**b**: passes every target; it qualifies for shipping." in md
    assert "| held-out (5 motions): mean ≤ 0.95× GEO-IS-tracking's | 2.00 vs 3.30 cm (0.61×) | yes |" in md
    assert "| b (1 seeds) | 2.00 (0.000) |" in md and "**filter-seeds**: fails" in md
    md, wins = fp.summarize(_rows(seeds, 3.5, better, heldout=True, collides=0.01), [fp.Group("b", better, None)])
    assert not wins and "| held-out: collisions (worst seed) ≤ AUL-IS-robust's on each motion |" in md


def test_targets_judge_only_what_was_scored(tmp_path):
    """Without the held-out motions or MILUV's ranging, their targets are left out, not passed."""
    better = [tmp_path / "b" / "s0" / "policy.npz"]
    rows = [r for r in _rows([], 0.0, better) if r["noise"] != "miluv"]
    checks = fp.targets(rows, fp.Group("b", better, None))
    assert checks and all(ok for _, _, ok in checks)
    assert not any(what.startswith(("held-out", "miluv")) for what, _, _ in checks)


def test_fit_recovers_a_linear_law():
    import numpy as np

    rng = np.random.default_rng(0)
    x = np.c_[np.ones(20), rng.uniform(0.5, 0.8, 20), rng.uniform(5, 20, 20)]
    coef, r2 = fp.fit(x, x @ np.array([2.0, 20.0, -0.4]))
    np.testing.assert_allclose(coef, [2.0, 20.0, -0.4], atol=1e-9)
    assert r2 == pytest.approx(1.0)


def test_cli_errors(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        fp.main(["--seeds-dir", str(tmp_path), "--out", str(tmp_path / "o")])
    assert e.value.code == 2 and "holds no s<seed>/policy.npz" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        fp.main(["--seeds-dir", str(tmp_path), "--realizations", "0"])
    assert e.value.code == 2 and "--realizations: must be in" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        fp.main(["--seeds-dir", str(tmp_path), "--noises", "lab"])
    assert e.value.code == 2 and "invalid choice" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:  # a ranging model in any case: refused for the empty run, not the name
        fp.main(["--seeds-dir", str(tmp_path), "--noises", "MILUV", "--out", str(tmp_path / "o")])
    assert e.value.code == 2 and "holds no s<seed>/policy.npz" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_figure_draws_every_method_and_run(tmp_path):
    seeds = [tmp_path / f"s{s}" / "policy.npz" for s in (0, 1, 2)]
    path = fp.figure(_rows(seeds, 3.5), [fp.Group("filter-seeds", seeds, 1)], tmp_path)
    assert path == tmp_path / "filter_policy.png" and path.stat().st_size > 10_000


def test_bad_seed_runs_are_refused_before_out_is_claimed(tmp_path, capsys):
    """A corrupt seed checkpoint, or a seeds.csv whose selected row names no seed, is a one-line
    exit 2 that names it, and ``--out`` is never created."""
    run = tmp_path / "run"
    (run / "s0").mkdir(parents=True)
    (run / "s0" / "policy.npz").write_bytes(b"not a checkpoint")
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as e:
        fp.main(["--seeds-dir", str(run), "--out", str(out)])
    assert e.value.code == 2 and "not a valid jaxuwb policy checkpoint" in capsys.readouterr().err
    assert not out.exists()
    (run / "seeds.csv").write_text("id,selected\n0,1\n")
    with pytest.raises(SystemExit) as e:
        fp.main(["--seeds-dir", str(run), "--out", str(out)])
    assert e.value.code == 2 and "names its selected seed as None" in capsys.readouterr().err
    assert not out.exists()
