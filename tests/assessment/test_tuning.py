"""Tests of ``jaxuwb.assessment.tuning``."""

from __future__ import annotations

import pytest

from jaxuwb.assessment import tuning
from jaxuwb.control import geometric
from jaxuwb.sim import config as C


def test_geo_tuning_rule_reproduces_the_tuned_target():
    """The tuning rule (closest target held ≥ 5 cm clear over training episodes) gives the
    shipped GEO target; the candidate just closer breaks the margin."""
    x, trials = tuning.tune_target(
        C.EnvConfig(), targets=(geometric.TUNED_TARGET_X - 0.05, geometric.TUNED_TARGET_X), n_episodes=256
    )
    assert x == pytest.approx(geometric.TUNED_TARGET_X)
    assert trials[0].closest_m < 0.40 <= trials[1].closest_m
    assert trials[1].collision_fraction == 0.0


def test_filter_tuning_rule_reproduces_the_stored_tuning():
    """On the rule's own tracks (training-distribution motions, the evaluation scenarios unused) the
    stored paper tuning beats its neighbours in the grid of ``experiments.tune_filter``."""
    import dataclasses

    from jaxuwb.estimation.tracking import TUNED

    tuned = TUNED["paper"]
    neighbours = [
        dataclasses.replace(tuned, motion="cv"),
        dataclasses.replace(tuned, process_sigma=0.05),
        dataclasses.replace(tuned, imm_stay=0.95),
    ]
    tracks = tuning.filter_tracks("paper")
    best, trials = tuning.tune_filter([tuned, *neighbours], tracks)
    assert best == tuned
    assert len(trials) == 4 and all(t.mean_mle_cm >= trials[0].mean_mle_cm for t in trials)
    assert 1.0 < trials[0].nees < 3.0  # χ²(2) has mean 2
    with pytest.raises(ValueError, match="at least one candidate"):
        tuning.tune_filter([], tracks)
