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
