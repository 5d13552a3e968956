"""Brax interface to the UWB environment: ``UWBEnv`` and its training wrapper.

The dynamics, reward and observation are the pure functions of :mod:`jaxuwb.sim.dynamics`
(whose docstring tables every observation and action entry); this module only adapts
them to ``brax.envs.base.Env`` so Brax SAC can train on them.
"""

from __future__ import annotations

from typing import Any, Callable, Optional

import jax
import jax.numpy as jnp

from jaxuwb.learning._quiet import import_brax

import_brax()

from brax.envs.base import Env, State, Wrapper  # noqa: E402
from brax.envs.wrappers.training import EpisodeWrapper, VmapWrapper  # noqa: E402

from jaxuwb.estimation.tracking import onboard  # noqa: E402
from jaxuwb.sim import dynamics  # noqa: E402
from jaxuwb.sim.config import EnvConfig  # noqa: E402


class UWBEnv(Env):
    """Active UWB relative localization (design §7) as a Brax ``Env``.

    ``reset(rng)`` takes a raw ``PRNGKey`` (uint32 ``(2,)``, as Brax passes them);
    ``step(state, action)`` takes an action of shape ``(2,)``. ``state.pipeline_state`` is a
    :class:`jaxuwb.sim.dynamics.EnvState`; ``state.metrics`` holds ``collision`` (0/1) and
    ``tag_distance`` (m), ``nan_action`` (1 where the action had a NaN, which the robot
    executes as 0, see :func:`jaxuwb.sim.actuation.clean_action`), ``dropped_ranges`` (ranges
    lost this step, held at their last valid value) and, with ``config.onboard_filter``,
    ``filter_error`` (m: the onboard tracking filter's). Episodes end early on collision when
    ``config.terminate_on_collision``; their length is set by the episode wrapper.
    """

    def __init__(self, config: EnvConfig | None = None):
        config = EnvConfig() if config is None else config
        self.config = config
        self.params = config.params()

    def _state(self, es: dynamics.EnvState, reward, done, collision, metrics=None, nan_action=None) -> State:
        # keep metrics that wrappers added (Brax's EvalWrapper adds "reward")
        metrics = dict(metrics or {})
        nan_action = jnp.float32(0.0) if nan_action is None else nan_action.astype(jnp.float32)
        metrics.update(
            collision=collision.astype(jnp.float32),
            tag_distance=jnp.linalg.norm(es.tag),
            nan_action=nan_action,
            dropped_ranges=jnp.sum(es.dropped).astype(jnp.float32),
        )
        if es.track is not None:
            metrics["filter_error"] = jnp.linalg.norm(onboard.estimate(es.track)[0] - es.tag)
        return State(
            pipeline_state=es, obs=dynamics.observe(es, self.config), reward=reward, done=done, metrics=metrics
        )

    def reset(self, rng: jax.Array) -> State:
        es = dynamics.reset(rng, self.config, self.params)
        zero = jnp.float32(0.0)
        return self._state(es, zero, zero, jnp.bool_(False))

    def step(self, state: State, action: jax.Array) -> State:
        es, r, collision = dynamics.step(state.pipeline_state, action, self.config, self.params)
        done = collision.astype(jnp.float32) if self.config.terminate_on_collision else jnp.float32(0.0)
        nan_action = jnp.any(jnp.isnan(action))
        return self._state(es, r, done, collision, state.metrics, nan_action).replace(info=state.info)

    @property
    def observation_size(self) -> int:
        return self.config.observation_size

    @property
    def action_size(self) -> int:
        return 2

    @property
    def backend(self) -> str:
        return "jax"


class FreshAutoResetWrapper(Wrapper):
    """Auto-reset to a *fresh* random episode on ``done``.

    Brax's stock ``AutoResetWrapper`` restores the batch's cached first state, so every
    episode of an env replays the same spawn and TagBot path (design §7). This wrapper, where
    ``done``, swaps in the ``pipeline_state`` and ``obs`` of a new ``reset`` drawn with the
    episode's own next key (``pipeline_state.key``, which the finished episode will not use).
    Steps where no env is done skip the reset (a ``lax.cond``). Batches of up to
    ``GATHER_ABOVE`` envs then reset the whole batch and keep the done ones (the least to
    compile); larger ones reset only the done envs, ``n // 16`` at a time through a
    static-size gather/scatter in a ``while_loop`` (the least to run). ``info`` (step
    counts, episode metrics) is left to the episode wrapper, as with Brax's.
    """

    #: batch size above which only the done envs are reset (measured: benchmarks/env_step.py)
    GATHER_ABOVE = 128

    def step(self, state: State, action: jax.Array) -> State:
        if "steps" in state.info:
            state.info["steps"] = jnp.where(state.done, jnp.zeros_like(state.info["steps"]), state.info["steps"])
        state = state.replace(done=jnp.zeros_like(state.done))
        state = self.env.step(state, action)
        done = state.done.astype(bool)
        n = done.shape[0]
        reset = jax.vmap(self.env.unwrapped.reset)

        def reset_all(ps, obs):
            new = reset(ps.key)

            def where_done(a, b):
                return jnp.where(done.reshape(done.shape + (1,) * (b.ndim - 1)), a, b)

            return jax.tree.map(where_done, new.pipeline_state, ps), where_done(new.obs, obs)

        def reset_done(ps, obs):
            k = max(1, n // 16)

            def some(carry):
                # up to k of the still-pending envs; padding indices fall outside and are dropped
                pending, ps, obs = carry
                idx = jnp.nonzero(pending, size=k, fill_value=n)[0]
                new = reset(ps.key[jnp.minimum(idx, n - 1)])

                def scatter(a, b):
                    return b.at[idx].set(a, mode="drop")

                return (
                    pending.at[idx].set(False, mode="drop"),
                    jax.tree.map(scatter, new.pipeline_state, ps),
                    scatter(new.obs, obs),
                )

            return jax.lax.while_loop(lambda c: jnp.any(c[0]), some, (done, ps, obs))[1:]

        fresh = reset_all if n <= self.GATHER_ABOVE else reset_done
        ps, obs = jax.lax.cond(jnp.any(done), fresh, lambda ps, obs: (ps, obs), state.pipeline_state, state.obs)
        return state.replace(pipeline_state=ps, obs=obs)


def wrap_for_training(
    env: Env,
    episode_length: Optional[int] = None,
    action_repeat: int = 1,
    randomization_fn: Optional[Callable[..., Any]] = None,
) -> Wrapper:
    """Vmapped, episode-limited, fresh-auto-resetting env; usable as Brax SAC's ``wrap_env_fn``.

    ``reset`` takes a batch of raw keys ``(B, 2)``; ``episode_length`` defaults to
    ``env.config.episode_steps``.
    """
    if randomization_fn is not None:
        raise ValueError("UWBEnv has no physics System to randomize; vary EnvConfig instead")
    if episode_length is None:
        episode_length = env.unwrapped.config.episode_steps
    if episode_length < 1 or action_repeat < 1:
        raise ValueError(f"episode_length and action_repeat must be >= 1, got {episode_length}, {action_repeat}")
    return FreshAutoResetWrapper(EpisodeWrapper(VmapWrapper(env), episode_length, action_repeat))
