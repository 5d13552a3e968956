"""Tests of ``jaxuwb.sensing.noise``."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from jaxuwb.sensing.noise import RangeNoise, RealisticNoise
from jaxuwb.sim import config as C
from jaxuwb.sim import dynamics as D
from tests.helpers import FUZZ, mostly, names_one_of


@FUZZ
@given(sigma=mostly(st.floats(0.0, 0.5)), p=mostly(st.floats(0.0, 1.0)), bias=mostly(st.floats(-1.0, 1.0)))
def test_range_noise_validates(sigma, p, bias):
    try:
        n = RangeNoise(sigma, p, bias)
    except ValueError as e:
        names_one_of(e, "sigma", "nlos_prob", "nlos_bias")
        return
    assert all(math.isfinite(v) for v in (n.sigma, n.nlos_prob, n.nlos_bias)) and 0 <= n.nlos_prob <= 1


def test_models_by_name():
    assert C.EnvConfig(noise="realistic").noise == RealisticNoise()
    assert C.EnvConfig(noise="PAPER").noise == RangeNoise() == C.EnvConfig().noise
    with pytest.raises(ValueError, match="paper, realistic"):
        C.EnvConfig(noise="fancy")
    for bad in (
        dict(sigma=-1.0),
        dict(dropout_prob=1.5),
        dict(short_range=0.0),
        dict(sequential=None),
        dict(outlier_mean=np.nan),
    ):
        with pytest.raises(ValueError):
            RealisticNoise(**bad)
    env = C.EnvConfig(noise=RealisticNoise(outlier_prob=0.1))
    assert C.EnvConfig.from_dict(env.to_dict()) == env


@pytest.mark.slow
def test_randomized_noise_draws_numbers_per_episode_within_bounds():
    from jaxuwb.sensing.noise import REALISTIC_FIELDS, RandomizedNoise

    env = C.EnvConfig(noise="randomized")
    model = env.noise
    vecs = np.stack([np.asarray(D.reset(jax.random.PRNGKey(k), env).episode_noise) for k in range(64)])
    lo = np.array([getattr(model.low, f) for f in REALISTIC_FIELDS])
    hi = np.array([getattr(model.high, f) for f in REALISTIC_FIELDS])
    assert np.all(vecs >= lo - 1e-6) and np.all(vecs <= hi + 1e-6)
    varied = hi > lo
    assert np.all(vecs[:, varied].std(0) > 0.2 * (hi - lo)[varied])  # spread over the range, not stuck
    s = D.reset(jax.random.PRNGKey(0), env)
    s2, _, _ = D.step(s, jnp.zeros(2), env)
    np.testing.assert_array_equal(
        np.asarray(s2.episode_noise), np.asarray(s.episode_noise)
    )  # constant within an episode
    assert np.all(np.isfinite(np.asarray(s2.history)))
    with pytest.raises(ValueError, match="low <= high"):
        RandomizedNoise(low=RealisticNoise(sigma=0.2), high=RealisticNoise(sigma=0.1))
    assert C.EnvConfig.from_dict(env.to_dict()) == env


def test_white_is_the_realistic_model_with_every_effect_but_white_noise_off():
    from jaxuwb.sensing.noise import RealisticNoise

    w = RealisticNoise.white(0.04)
    assert w.sigma == 0.04 and w.sequential
    assert (w.sigma_short, w.bias_scale, w.offset_sigma, w.shadow_prob, w.outlier_prob, w.dropout_prob) == (0,) * 6
    assert RealisticNoise.white(0.04, dropout_prob=0.1, sequential=False).dropout_prob == 0.1
    with pytest.raises(ValueError):
        RealisticNoise.white(-0.01)
