"""Tests of ``jaxuwb.estimation.tracking.belief``: what a policy sees of the tracking filter."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxuwb.estimation import tracking
from jaxuwb.estimation.tracking import belief
from jaxuwb.geometry import anchors as _anchors

ANCHORS = _anchors.get("IS").astype(np.float64)


def _state(tuning: str, tag=(0.8, 0.1)):
    t = tracking.TUNED[tuning]
    z = np.linalg.norm(np.asarray(tag) - ANCHORS, axis=1)
    return tracking.begin(z, ANCHORS, tracking.TrackerParams(*(float(v) for v in t.params())), **t.shape, xp=np)


@pytest.mark.parametrize("tuning", ["paper", "realistic", "miluv"])
def test_features_are_the_filters_belief_in_numpy_and_jax_alike(tuning):
    """Position and velocity from the combined mean, log₁₀ stds and the correlation from its
    covariance, each anchor's offset std where the tuning has offset states (the floor where it
    has none); numpy and jax.numpy give the same numbers."""
    state = _state(tuning)
    f = belief.features(state, 3)
    assert f.shape == (belief.size(3),) == (10,) and f.dtype == np.float32
    mean, cov = tracking.combine(state)
    np.testing.assert_allclose(f[:4], mean[:4], atol=1e-6)
    np.testing.assert_allclose(f[4:6], np.log10(np.sqrt(np.diagonal(cov)[:2])), rtol=1e-5)
    np.testing.assert_allclose(f[6], cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1]), atol=1e-5)
    sigma = tracking.TUNED[tuning].offset_sigma
    want = np.log10(sigma) if sigma > 0 else np.log10(belief.SD_FLOOR)
    np.testing.assert_allclose(f[7:], want, rtol=1e-5)
    j = belief.features(type(state)(*(None if x is None else jnp.asarray(x, jnp.float32) for x in state)), 3, jnp)
    np.testing.assert_allclose(np.asarray(j), f, atol=1e-5)


@settings(max_examples=40, deadline=None)
@given(
    far=st.floats(-1e6, 1e6, allow_nan=False),
    var=st.one_of(st.just(0.0), st.floats(1e-30, 1e12)),
    rho=st.floats(-1.0, 1.0),
)
def test_features_stay_bounded_and_finite(far, var, rho):
    """Whatever the filter holds — a far or diverged estimate, a collapsed or exploded covariance
    — the features are finite and within their documented bounds."""
    state = _state("realistic")
    mean = state.mean.copy()
    mean[..., :4] = far
    cov = state.cov.copy()
    cov[..., 0, 0] = cov[..., 1, 1] = var
    cov[..., 0, 1] = cov[..., 1, 0] = rho * var
    f = belief.features(state._replace(mean=mean, cov=cov), 3)
    assert np.all(np.isfinite(f))
    assert np.all(np.abs(f[:2]) <= belief.POSITION_LIMIT) and np.all(np.abs(f[2:4]) <= belief.SPEED_LIMIT)
    assert np.all((f[4:6] >= -4.0 - 1e-6) & (f[4:6] <= 1e-6)) and -1.0 <= f[6] <= 1.0


def test_phase_clock():
    """(sin, cos) of 2π·step/P: one turn every P steps, in numpy and jax alike."""
    np.testing.assert_allclose(belief.phase(0, 20), [0.0, 1.0], atol=1e-7)
    np.testing.assert_allclose(belief.phase(5, 20), [1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(belief.phase(45, 20), belief.phase(5, 20), atol=1e-6)
    np.testing.assert_allclose(np.asarray(belief.phase(jnp.int32(13), 20, jnp)), belief.phase(13, 20), atol=1e-6)
    assert belief.extra_inputs(3, "ranges", 0) == 0 and belief.extra_inputs(3, "filter", 20) == 12
