"""``UWBEnv`` seen through gymnax's ``Environment`` API, for gymnax-based trainers (rejax).

gymnax's API is functional: ``reset(key, params) -> (obs, state)`` and
``step(key, state, action, params) -> (obs, state, reward, done, info)``, with automatic
reset inside ``step`` (the five values of gymnax 0.0.x, which rejax expects). The dynamics are
``UWBEnv``'s own; this view adds only the episode clock, which a Brax ``State`` does not
carry (Brax's episode wrapper keeps it), and gymnax's spaces.

    from jaxuwb.learning.gymnax_view import GymnaxView
    env = GymnaxView()                      # the default EnvConfig
    obs, state = env.reset(key, env.default_params)
    obs, state, reward, done, info = env.step(key, state, action, env.default_params)

``info["truncation"]`` is 1 where an episode ended on its clock rather than on a collision;
a trainer that bootstraps through truncation (Brax SAC does) should use it, one that
treats every ``done`` as terminal (rejax) does not. Only the spaces need gymnax installed.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp

from jaxuwb.learning.env import State, UWBEnv
from jaxuwb.sim.config import EnvConfig


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class EnvParams:
    """gymnax's per-call params: the episode length in steps (the rest is the env's ``EnvConfig``)."""

    max_steps_in_episode: int


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class GymnaxState:
    """The Brax state of the episode and its clock ``time`` (steps taken)."""

    env_state: State
    time: jax.Array


class GymnaxView:
    """``UWBEnv`` (built from ``config``, or ``env`` itself) as a gymnax ``Environment``.

    The observation is the env's full one (the actor's ranges, then the critic's privileged
    state, see :class:`~jaxuwb.learning.env.UWBEnv`); actions are in [−1, 1]²."""

    def __init__(self, config: EnvConfig | None = None, env: UWBEnv | None = None):
        if config is not None and env is not None:
            raise ValueError("give an EnvConfig or a UWBEnv, not both")
        self.env = env if env is not None else UWBEnv(config)

    @property
    def name(self) -> str:
        return "jaxuwb-UWB"

    @property
    def num_actions(self) -> int:
        return self.env.action_size

    @property
    def default_params(self) -> EnvParams:
        return EnvParams(max_steps_in_episode=self.env.config.episode_steps)

    def reset_env(self, key: jax.Array, params: EnvParams) -> tuple[jax.Array, GymnaxState]:
        s = self.env.reset(key)
        return s.obs, GymnaxState(s, jnp.int32(0))

    def step_env(
        self, key: jax.Array, state: GymnaxState, action: jax.Array, params: EnvParams
    ) -> tuple[jax.Array, GymnaxState, jax.Array, jax.Array, dict[str, Any]]:
        del key  # the env's own noise key travels in its state
        s = self.env.step(state.env_state, action)
        time = state.time + 1
        truncated = time >= params.max_steps_in_episode
        terminated = s.done > 0
        done = terminated | truncated
        info = {"truncation": (truncated & ~terminated).astype(jnp.float32), "discount": 1.0 - s.done}
        return s.obs, GymnaxState(s, time), s.reward, done, info

    def reset(self, key: jax.Array, params: EnvParams | None = None) -> tuple[jax.Array, GymnaxState]:
        return self.reset_env(key, self.default_params if params is None else params)

    def step(
        self, key: jax.Array, state: GymnaxState, action: jax.Array, params: EnvParams | None = None
    ) -> tuple[jax.Array, GymnaxState, jax.Array, jax.Array, dict[str, Any]]:
        """One step; where the episode ends, the returned ``obs`` and ``state`` are a fresh
        episode's (drawn from ``key``), and ``reward``/``done``/``info`` the ending step's."""
        params = self.default_params if params is None else params
        key_step, key_reset = jax.random.split(key)
        obs_st, state_st, reward, done, info = self.step_env(key_step, state, action, params)
        obs_re, state_re = self.reset_env(key_reset, params)
        state = jax.tree.map(lambda a, b: jnp.where(done, a, b), state_re, state_st)
        return jnp.where(done, obs_re, obs_st), state, reward, done, info

    def observation_space(self, params: EnvParams | None = None):
        return _spaces().Box(-jnp.inf, jnp.inf, (self.env.observation_size,), jnp.float32)

    def action_space(self, params: EnvParams | None = None):
        return _spaces().Box(-1.0, 1.0, (self.env.action_size,), jnp.float32)


def _spaces():
    try:
        from gymnax.environments import spaces
    except ImportError as e:  # pragma: no cover — depends on the install
        raise ImportError("GymnaxView's spaces need gymnax: pip install -e '.[bench]'") from e
    return spaces
