"""Tests of ``jaxuwb.learning.env``."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxuwb.learning.env import FreshAutoResetWrapper, UWBEnv, wrap_for_training
from jaxuwb.sensing.noise import RangeNoise
from jaxuwb.sim import config as C
from jaxuwb.sim import scenarios as S
from tests.helpers import brax_rollout

CFG = C.EnvConfig()


@pytest.mark.slow
def test_no_termination_in_evaluation_mode():
    env = UWBEnv(dataclasses.replace(CFG, motion=S.Scenario("front", 0.36), terminate_on_collision=False))
    s = env.step(env.reset(jax.random.PRNGKey(0)), jnp.array([1.0, 0.0]))
    assert float(s.done) == 0.0 and float(s.metrics["collision"]) == 1.0


@pytest.mark.slow
@pytest.mark.parametrize("n", [64, 256])  # ≤ GATHER_ABOVE: reset-all-and-select; above: gather in a loop
def test_fresh_auto_resets(n):
    env = wrap_for_training(UWBEnv(dataclasses.replace(CFG, episode_steps=20)))
    k_reset = jax.random.split(jax.random.PRNGKey(0))[0]  # as rollout() draws it
    first = np.asarray(env.reset(jax.random.split(k_reset, n)).pipeline_state.motion.origin)
    _, (_, _, done, origin) = brax_rollout(env, jax.random.PRNGKey(0), n, 45)
    done, origin = np.asarray(done).astype(bool), np.asarray(origin)
    # synchronised ends (step 20, 40): every env gets a new spawn (for n = 256: 16 gathers of 16)
    assert done[19].all() and done[39].all()
    # the state returned with done = 1 already holds the next episode
    assert np.all(np.linalg.norm(origin[19] - first, axis=1) > 1e-4)
    assert np.all(np.linalg.norm(origin[39] - origin[19], axis=1) > 1e-4)
    # envs that do not end keep their spawn
    alive = ~done[:19].any(0)
    np.testing.assert_allclose(origin[18][alive], first[alive], atol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("n", [64, 256])
def test_fresh_auto_resets_few_at_a_time(n):
    """Collisions end single envs: exactly those are reset, on both paths."""
    assert 64 <= FreshAutoResetWrapper.GATHER_ABOVE < 256
    cfg = dataclasses.replace(CFG, motion=S.TrainingMotion(spawn=(0.36, 0.6)))
    env = wrap_for_training(UWBEnv(cfg))
    _, (_, reward, done, origin) = brax_rollout(env, jax.random.PRNGKey(3), n, 60)
    done, origin = np.asarray(done).astype(bool), np.asarray(origin)
    counts = done.sum(1)
    assert counts.sum() > 0 and 0 < counts.max() < n
    steps, envs = np.nonzero(done[1:])
    moved = np.linalg.norm(origin[steps + 1, envs] - origin[steps, envs], axis=1)
    assert np.all(moved > 1e-4)
    quiet = ~done[1:]
    np.testing.assert_array_equal(origin[1:][quiet], origin[:-1][quiet])


def test_wrapper_arguments():
    with pytest.raises(ValueError):
        wrap_for_training(UWBEnv(), episode_length=0)
    with pytest.raises(ValueError, match="randomize"):
        wrap_for_training(UWBEnv(), randomization_fn=lambda sys: sys)


@pytest.mark.slow
def test_vary_trains_through_the_brax_wrapper():
    from jaxuwb.learning.env import UWBEnv, wrap_for_training

    cfg = C.EnvConfig(episode_steps=5, vary=C.EnvConfig(episode_steps=5, v_max=0.9, noise=RangeNoise(sigma=0.1)))
    env = wrap_for_training(UWBEnv(cfg))
    state = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(0), 8))
    step = jax.jit(env.step)
    for _ in range(12):  # through two auto-resets: fresh episodes draw fresh numbers
        state = step(state, jnp.ones((8, 2)) * 0.5)
    assert np.all(np.isfinite(np.asarray(state.obs)))
    assert np.unique(np.asarray(state.pipeline_state.params.v_max)).size == 8
