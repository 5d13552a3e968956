"""Tests of ``studies.drive_trains``'s summary (its rollouts are the safety table's, tested there)."""

from __future__ import annotations

import pytest

from jaxuwb.commands import safety
from studies import drive_trains
from tests.commands.test_safety import _rows as safety_rows


def _rows(recipe, seeds, hit_seed):
    """The safety table's cells for each seed: seed ``hit_seed`` collides on the approach (both
    distances) without the layer; seed s has an MLE of 20 + s cm."""
    return [
        dict(
            r,
            recipe=recipe,
            seed=s,
            selected=int(s == seeds[len(seeds) // 2]),
            collision_fraction=0.02 if (s, r["shield"], r["scenario"]) == (hit_seed, "off", "approach") else 0.0,
            mu_cm=20.0 + s,
        )
        for s in seeds
        for r in safety_rows()
    ]


def test_the_summary_gives_each_recipe_its_spread_over_seeds(tmp_path):
    rows = _rows("k3", [0, 1], hit_seed=1) + _rows("baseline", [0], hit_seed=0)
    md = drive_trains.markdown(rows)
    k3_off = next(line for line in md.splitlines() if line.startswith("| k3 | 2 | off"))
    # seed 1 collides in both approach cells (85 and 150 cm) under every condition: 1 ± 1 cells,
    # a largest fraction of 0.01 ± 0.01, and an MLE of 20.5 ± 0.5 cm
    assert k3_off.count("1.0 ± 1.0 · 0.0100 ± 0.0100 · 20.50 ± 0.50") == len(safety.CONDITIONS)
    assert "| baseline | 1 | off | 2.0 · 0.0200 · 20.00 |" in md
    assert "| k3 | 1 | on |" in md  # the shipped seed (the median) alone
    drive_trains.figure(rows, tmp_path / "d.png")
    assert (tmp_path / "d.png").stat().st_size > 10_000


def test_a_directory_without_finished_seeds_is_refused(tmp_path):
    with pytest.raises(OSError):
        drive_trains.seed_policies(tmp_path)
    (tmp_path / "seeds.csv").write_text("seed,selected\n0,1\nmean,0\n")
    with pytest.raises(ValueError, match="not a finished multi-seed run"):
        drive_trains.seed_policies(tmp_path)
    with pytest.raises(SystemExit):
        drive_trains.main(["--runs", str(tmp_path), "--out", str(tmp_path / "out")])
