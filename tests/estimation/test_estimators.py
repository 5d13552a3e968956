"""Tests of ``jaxuwb.estimation.estimators``: estimators by name, over whole tracks."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

import jaxuwb as ju
from jaxuwb.estimation import estimators


def test_nlls_is_registered_and_fixes_every_step():
    name, est = estimators.get("NLLS")
    assert name == "nlls"
    rng = np.random.default_rng(0)
    tag = rng.uniform(0.5, 1.5, (4, 7, 2))
    ranges = np.linalg.norm(tag[..., None, :] - ju.anchors.IS, axis=-1)
    track = estimators.Track(
        jnp.asarray(ranges, jnp.float32), jnp.ones((4, 7, 3), bool), jnp.zeros((4, 7, 2)), jnp.full((4,), 0.1)
    )
    out = est(track, jnp.asarray(ju.anchors.IS, jnp.float32), estimators.Sensing())
    assert out.position.shape == (4, 7, 2) and out.converged.shape == (4, 7)
    np.testing.assert_allclose(np.asarray(out.position), tag, atol=1e-4)


def test_unknown_estimator_lists_the_valid_ones():
    assert estimators.ESTIMATORS.names() == ("ekf", "nlls")
    with pytest.raises(ValueError, match=r"unknown estimator 'kalman'; valid: ekf, nlls$"):
        estimators.get("kalman")


def test_sensing_and_tunings_are_named_in_any_case():
    """``Sensing.kind`` and a filter tuning's name are read in any case; an unknown kind, or a
    flag that is not a bool, is a ValueError naming the field."""
    from jaxuwb.deploy.inference import TagTracker
    from jaxuwb.estimation import tracking
    from jaxuwb.geometry import anchors

    assert estimators.Sensing("Realistic").kind == "realistic"
    assert tracking.tuning_of("Realistic") == tracking.TUNED["realistic"] == tracking.tuning_of("REALISTIC")
    assert TagTracker(anchors.IS, "MILUV").config == tracking.TUNED["miluv"]
    with pytest.raises(ValueError, match="Sensing.kind"):
        estimators.Sensing("bogus")
    with pytest.raises(ValueError, match="Sensing.sequential"):
        estimators.Sensing("paper", sequential="no")
    with pytest.raises(ValueError, match="valid: paper, realistic, miluv"):
        tracking.tuning_of("lab")
