"""Tests of ``jaxuwb.sensing.ranging``."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxuwb.learning.env import UWBEnv
from jaxuwb.sensing.noise import BIAS_TABLE_M, RangeNoise, RealisticNoise
from jaxuwb.sensing.ranging import line_of_sight_blocked, measure, perturb, perturb_realistic
from jaxuwb.sim import config as C
from jaxuwb.sim import dynamics as D
from jaxuwb.sim import scenarios as S

CFG = C.EnvConfig()


@pytest.mark.slow
def test_nlos_bias_is_positive_with_given_rate():
    noise = RangeNoise(sigma=0.0, nlos_prob=0.2, nlos_bias=0.5)
    d = np.asarray(measure(jax.random.PRNGKey(0), jnp.ones(3), noise, (20000, 3))) - 1.0
    assert d.min() >= 0.0
    assert (d > 0).mean() == pytest.approx(0.2, abs=0.01)
    assert d[d > 0].mean() == pytest.approx(0.5, rel=0.05)
    env = UWBEnv(dataclasses.replace(CFG, noise=noise, motion=S.Scenario("front", 1.0)))
    s = env.reset(jax.random.PRNGKey(0))
    assert np.all(np.isfinite(np.asarray(s.obs)))


def test_perturb_checks_its_draws():
    with pytest.raises(ValueError, match="uniforms per range"):
        perturb(jnp.full((1, 3), 0.5), jnp.ones(3), RangeNoise(nlos_prob=0.1))
    # u = 1/2 is zero noise; the Gaussian part is jax.random.normal's transform
    np.testing.assert_allclose(perturb(jnp.full((1, 3), 0.5), jnp.ones(3), RangeNoise()), np.ones(3), atol=1e-6)
    key = jax.random.PRNGKey(4)
    np.testing.assert_allclose(
        measure(key, jnp.zeros(1000), RangeNoise(sigma=1.0)),
        np.maximum(np.asarray(jax.random.normal(key, (1000,))), 0.0),
        rtol=1e-6,
        atol=1e-7,
    )


def test_paper_model_is_the_published_formula():
    """Under the paper's noise a step's ranges are exactly true + σ·N(u) from that step's uniforms."""
    from jaxuwb.sensing.ranging import gauss

    env = C.EnvConfig()
    s = D.reset(jax.random.PRNGKey(3), env)
    assert not np.any(np.asarray(s.offsets)) and not np.any(np.asarray(s.dropped))
    _, u = D.draw(s.key, 3)
    s2, _, _ = D.step(s, jnp.array([0.2, 0.1]), env)
    true = jnp.linalg.norm(s2.tag - jnp.asarray(env.anchor_array, jnp.float32), axis=-1)
    np.testing.assert_array_equal(np.asarray(s2.history[0]), np.asarray(jnp.maximum(true + 0.05 * gauss(u), 0.0)))


@pytest.mark.slow
def test_bias_and_sigma_follow_distance():
    d = jnp.full((200_000,), 0.5, jnp.float32)
    u = jax.random.uniform(jax.random.PRNGKey(0), (6, d.shape[0]))
    model = RealisticNoise(offset_sigma=0.0, shadow_prob=0.0, outlier_prob=0.0, dropout_prob=0.0)
    out, valid = perturb_realistic(u, d, jnp.zeros(d.shape, bool), jnp.zeros(d.shape), model)
    err = np.asarray(out - d)
    assert err.mean() == pytest.approx(0.3 * BIAS_TABLE_M[1][1], abs=1e-3)
    assert err.std() == pytest.approx(0.05 + 0.10 * np.exp(-0.5 / 0.25), rel=0.02)
    assert bool(np.all(np.asarray(valid)))


def test_outliers_shadowing_and_dropouts():
    n = 200_000
    d = jnp.full((n,), 1.0, jnp.float32)
    u = jax.random.uniform(jax.random.PRNGKey(1), (6, n))
    m = RealisticNoise(
        sigma=0.0,
        sigma_short=0.0,
        bias_scale=0.0,
        shadow_prob=0.5,
        shadow_mean=0.3,
        outlier_prob=0.02,
        dropout_prob=0.005,
    )
    clear, valid = perturb_realistic(u, d, jnp.zeros(n, bool), jnp.zeros(n), m)
    shadow, _ = perturb_realistic(u, d, jnp.ones(n, bool), jnp.zeros(n), m)
    excess_clear = np.asarray(clear - d)
    assert np.all(excess_clear >= 0) and (excess_clear > 0).mean() == pytest.approx(0.02, rel=0.05)
    assert excess_clear[excess_clear > 0].mean() == pytest.approx(1.0, rel=0.05)
    extra = np.asarray(shadow - clear)
    assert (extra > 0).mean() == pytest.approx(0.5, rel=0.02) and extra[extra > 0].mean() == pytest.approx(
        0.3, rel=0.03
    )
    assert 1 - np.asarray(valid).mean() == pytest.approx(0.005, rel=0.1)


def test_line_of_sight_through_the_footprint():
    a = jnp.asarray(C.EnvConfig().anchor_array, jnp.float32)  # front pair at x = 0.14, rear at x = −0.14
    behind = line_of_sight_blocked(jnp.broadcast_to(jnp.array([-1.0, 0.0]), (3, 2)), a)
    ahead = line_of_sight_blocked(jnp.broadcast_to(jnp.array([1.0, 0.0]), (3, 2)), a)
    assert np.asarray(behind).tolist() == [True, True, False]
    assert np.asarray(ahead).tolist() == [False, False, True]
