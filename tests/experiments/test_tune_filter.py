"""Tests of ``experiments.tune_filter``'s grid (the rule itself is tested in tests/assessment)."""

from __future__ import annotations

from collections import Counter

from experiments import tune_filter


def test_grid_varies_each_axis_only_where_it_is_read():
    for kind in tune_filter.GRIDS:
        cands = tune_filter.candidates(kind)
        assert len(set(cands)) == len(cands)  # no candidate twice
        for c in cands:
            if c.models == 1:
                assert (c.maneuver_sigma, c.imm_stay) == tuple(
                    tune_filter.GRIDS[kind][k][0] for k in tune_filter.IMM_ONLY
                )
            if not c.turn:
                assert c.turn_sigma == tune_filter.GRIDS[kind]["turn_sigma"][0]
    motions = Counter(c.motion for c in tune_filter.candidates("paper"))
    assert set(motions) == {"cv", "ca", "imm", "ct", "imm-ct"}
    assert motions["imm-ct"] == 2 * motions["imm"]  # σ_ω's two values
