"""Tests of ``jaxuwb.assessment.tuning``."""

from __future__ import annotations

import numpy as np
import pytest

from jaxuwb.assessment import tuning
from jaxuwb.control import geometric
from jaxuwb.sim import config as C


@pytest.mark.slow
@pytest.mark.parametrize(
    "variant, tuned", [("", geometric.TUNED_TARGET_X), ("filter", geometric.TUNED_TARGET_X_FILTER)]
)
def test_geo_tuning_rule_reproduces_the_tuned_target(variant, tuned):
    """The tuning rule (closest target held ≥ 5 cm clear over training episodes) gives the
    shipped GEO target, and the one of GEO steered by the filter; the candidate just closer
    breaks the margin."""
    x, trials = tuning.tune_target(C.EnvConfig(), targets=(tuned - 0.05, tuned), n_episodes=256, variant=variant)
    assert x == pytest.approx(tuned)
    assert trials[0].closest_m < 0.40 <= trials[1].closest_m
    assert trials[1].collision_fraction == 0.0


@pytest.mark.slow
def test_filter_tuning_rule_reproduces_the_stored_tuning():
    """On the rule's own tracks (training-distribution motions, the evaluation scenarios unused) the
    stored paper tuning beats its neighbours in the grid of ``studies.tune_filter``."""
    import dataclasses

    from jaxuwb.estimation.tracking import TUNED

    tuned = TUNED["paper"]
    neighbours = [
        dataclasses.replace(tuned, motion="cv"),
        dataclasses.replace(tuned, process_sigma=0.05),
        dataclasses.replace(tuned, imm_stay=0.95),
        dataclasses.replace(tuned, motion="imm-ct", turn_sigma=0.01),  # the grid's closest rival
    ]
    tracks = tuning.filter_tracks("paper")
    best, trials = tuning.tune_filter([tuned, *neighbours], tracks)
    assert best == tuned
    assert len(trials) == 5 and all(t.mean_mle_cm >= trials[0].mean_mle_cm for t in trials)
    assert 1.0 < trials[0].nees < 3.0  # χ²(2) has mean 2
    with pytest.raises(ValueError, match="at least one candidate"):
        tuning.tune_filter([], tracks)


@pytest.mark.slow
def test_filter_tuning_rule_reproduces_the_stored_tuning_for_correlated_ranging():
    """Under the ranging fitted to real DW1000 ranges (``miluv``), on the rule's own tracks, the
    stored tuning beats the same filter with constant offsets, without the known bias, without
    the long gate, and the ``realistic`` tuning the filter ran before: each of the three pays."""
    import dataclasses

    from jaxuwb.estimation.tracking import TUNED

    tuned = TUNED["miluv"]
    rivals = [
        dataclasses.replace(tuned, offset_tau=0.0),
        dataclasses.replace(tuned, range_bias=0.0),
        dataclasses.replace(tuned, gate_long=0.0),
        TUNED["realistic"],
    ]
    best, trials = tuning.tune_filter([tuned, *rivals], tuning.filter_tracks("miluv"))
    assert best == tuned
    assert trials[4].mean_mle_cm > 1.2 * trials[0].mean_mle_cm  # the realistic tuning: over 20 % worse


@pytest.mark.slow
@pytest.mark.parametrize("noise", ["paper", "realistic"])
def test_gain_tuning_rule_reproduces_the_stored_gain(noise):
    """On training-distribution episodes under each ranging kind, the rule picks the stored turn
    gain of GEO-<layout>-tracking over its neighbour in :data:`geometric.GAINS`; under realistic
    ranging the higher gain makes the tag's bearing wander more, and that is what pays."""
    from jaxuwb.estimation.tracking import onboard

    env = C.EnvConfig(noise=noise)
    stored = geometric.TUNED_TURN_GAIN[onboard.sensing(env).kind]
    i = geometric.GAINS.index(stored)
    candidates = tuple(sorted({geometric.GAINS[0], stored, geometric.GAINS[min(i + 1, len(geometric.GAINS) - 1)]}))
    candidates = candidates if len(candidates) > 1 else geometric.GAINS[:2]
    k_w, trials = tuning.tune_gain(env, gains=candidates)
    assert k_w == stored, trials
    if noise == "realistic":
        assert trials[-1].bearing_sd_deg > 1.5 * trials[0].bearing_sd_deg and trials[-1].mle_cm < 0.9 * trials[0].mle_cm


@pytest.mark.parametrize("noise", ["paper", "realistic"])
def test_weave_tuning_rule_reproduces_the_stored_gain_and_target(noise):
    """The 2-D rule, on the stored (k_ω, x) of GEO-<layout>-weave and its neighbours in
    :data:`geometric.WEAVE_GAINS` × :data:`geometric.WEAVE_TARGETS`, picks the stored pair; the
    closer target collides more often than GEO's own and is refused, though its error is lower."""
    from jaxuwb.estimation.tracking import onboard

    env = C.EnvConfig(noise=noise)
    k_w, x = geometric.TUNED_WEAVE[onboard.sensing(env).kind]
    gains, targets = geometric.WEAVE_GAINS, geometric.WEAVE_TARGETS
    i, j = gains.index(k_w), targets.index(x)
    near_gains = tuple(gains[max(i - 1, 0) : i + 2])
    near_targets = tuple(targets[max(j - 1, 0) : j + 2])
    best, trials = tuning.tune_weave(env, gains=near_gains, targets=near_targets)
    assert best == (k_w, x), trials
    own = trials[[(t.k_w, t.target_x) for t in trials].index((geometric.GeoConfig.k_w, geometric.TUNED_TARGET_X))]
    closer = [t for t in trials if t.target_x < x]
    assert closer and all(t.collision_fraction > own.collision_fraction for t in closer)
    assert min(t.mle_cm for t in closer) < min(t.mle_cm for t in trials if t.target_x == x)
    # the plain controller runs at the chosen numbers, in the program every candidate shares
    ctrl = geometric.controller(env, geometric.default_params(env, "weave"))
    np.testing.assert_allclose(np.asarray(ctrl.params), [x, 0.0, geometric.GeoConfig.k_v, k_w])
    assert ctrl.act is geometric.controller(env).act
