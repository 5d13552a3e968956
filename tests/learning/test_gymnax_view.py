"""The gymnax view of ``UWBEnv``: the env's own dynamics, gymnax's clock and automatic reset."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxuwb.learning.env import UWBEnv
from jaxuwb.learning.gymnax_view import GymnaxView
from jaxuwb.sim.config import EnvConfig

SHORT = dataclasses.replace(EnvConfig(), episode_steps=4, terminate_on_collision=False)


@pytest.mark.slow
def test_reset_and_step_are_the_envs_own():
    view, env = GymnaxView(SHORT), UWBEnv(SHORT)
    key = jax.random.PRNGKey(3)
    obs, state = jax.jit(view.reset)(key, view.default_params)
    s = jax.jit(env.reset)(key)
    np.testing.assert_array_equal(obs, s.obs)
    assert int(state.time) == 0 and view.default_params.max_steps_in_episode == 4
    action = jnp.array([0.4, -0.2])
    obs, state, reward, done, info = jax.jit(view.step)(jax.random.PRNGKey(9), state, action, view.default_params)
    s = jax.jit(env.step)(s, action)
    np.testing.assert_array_equal(obs, s.obs)
    np.testing.assert_array_equal(reward, s.reward)
    assert not bool(done) and int(state.time) == 1 and float(info["truncation"]) == 0.0


def test_the_clock_ends_an_episode_and_step_starts_a_fresh_one():
    view = GymnaxView(SHORT)
    step = jax.jit(view.step)
    _, state = jax.jit(view.reset)(jax.random.PRNGKey(0))
    dones = []
    for i in range(4):
        key = jax.random.PRNGKey(100 + i)
        obs, state, _, done, info = step(key, state, jnp.zeros(2))
        dones.append(bool(done))
    assert dones == [False, False, False, True]
    assert float(info["truncation"]) == 1.0 and int(state.time) == 0
    # the fresh episode is the one reset draws from the step key's second half
    fresh_obs, _ = jax.jit(view.reset)(jax.random.split(jax.random.PRNGKey(103))[1])
    np.testing.assert_array_equal(obs, fresh_obs)


@pytest.mark.slow
def test_vmaps_over_envs():
    view = GymnaxView(SHORT)
    keys = jax.random.split(jax.random.PRNGKey(1), 8)
    reset = jax.jit(jax.vmap(view.reset, in_axes=(0, None)))
    step = jax.jit(jax.vmap(view.step, in_axes=(0, 0, 0, None)))
    obs, state = reset(keys, view.default_params)
    obs, state, reward, done, _ = step(keys, state, jnp.zeros((8, 2)), view.default_params)
    assert obs.shape == (8, UWBEnv(SHORT).observation_size) and reward.shape == done.shape == (8,)
    assert np.all(np.isfinite(np.asarray(obs)))


def test_a_config_or_an_env_not_both():
    with pytest.raises(ValueError, match="not both"):
        GymnaxView(SHORT, UWBEnv(SHORT))


def test_spaces_are_gymnaxs():
    pytest.importorskip("gymnax", reason="gymnax comes with the [bench] extra")
    from gymnax.environments import spaces

    view = GymnaxView(SHORT)
    assert isinstance(view.action_space(), spaces.Box) and view.action_space().shape == (2,)
    assert view.observation_space().shape == (UWBEnv(SHORT).observation_size,)
