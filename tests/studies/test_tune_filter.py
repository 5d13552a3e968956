"""Tests of ``studies.tune_filter``'s grid (the rule itself is tested in tests/assessment)."""

from __future__ import annotations

from collections import Counter

from studies import tune_filter


def test_grid_varies_each_axis_only_where_it_is_read():
    for kind in tune_filter.GRIDS:
        cands = tune_filter.candidates(kind)
        assert len(set(cands)) == len(cands)  # no candidate twice
        for c in cands:
            if c.models == 1:
                assert (c.maneuver_sigma, c.imm_stay) == tuple(
                    tune_filter.GRIDS[kind][k][0] for k in tune_filter.IMM_ONLY
                )
            if not c.turn and "turn_sigma" in tune_filter.GRIDS[kind]:
                assert c.turn_sigma == tune_filter.GRIDS[kind]["turn_sigma"][0]
            if not c.offsets and "offset_tau" in tune_filter.GRIDS[kind]:
                assert c.offset_tau == tune_filter.GRIDS[kind]["offset_tau"][0]
    drifting = Counter((c.offset_tau, c.range_bias) for c in tune_filter.candidates("miluv") if c.offsets)
    assert len(drifting) == 6 and len(set(drifting.values())) == 1  # every τ with and without the bias
    miluv = tune_filter.candidates("miluv")
    assert {c.offset_tau for c in miluv if not c.offsets} == {0.0} and len(miluv) == 360
    motions = Counter(c.motion for c in tune_filter.candidates("paper"))
    assert set(motions) == {"cv", "ca", "imm", "ct", "imm-ct"}
    assert motions["imm-ct"] == 2 * motions["imm"]  # σ_ω's two values
