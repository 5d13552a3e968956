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
