"""Stable-Baselines3 SAC (PyTorch, the source method's stack) in the race.

``UWBEnv`` is exposed as one gymnasium env (:class:`UWBGymEnv`, a jitted step); the policy gets
slicing feature extractors, so its actor reads only the 30 ranges and its critics only the
privileged (x_t, y_t, θ), as the source method did. SBX (:mod:`benchmarks.peers.sbx`) reuses
the gymnasium env.
"""

from __future__ import annotations

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.peers.scoring import Clock, FinishLine, Scorer, Trace, brax_layout, settings_name
from jaxuwb.learning.env import UWBEnv

#: the paper's settings, and the sweep's other candidates (docs/benchmarks.md)
SETTINGS = {
    "paper": dict(hidden=(256, 256, 256), learning_rate=3e-4, batch_size=256),
    "2x64": dict(hidden=(64, 64), learning_rate=1e-3, batch_size=256),
    "2x256": dict(hidden=(256, 256), learning_rate=1e-3, batch_size=256),
}


class UWBGymEnv(gym.Env):
    """``UWBEnv`` as a single gymnasium env (numpy in and out), episodes of ``episode_steps``;
    an episode ending on a collision is ``terminated``, one ending on the clock ``truncated``."""

    metadata: dict = {"render_modes": []}

    def __init__(self, env: UWBEnv, seed: int = 0):
        self.env = env
        n = self.env.observation_size
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._reset = jax.jit(self.env.reset)
        self._step = jax.jit(self.env.step)
        self._key = jax.random.PRNGKey(seed)
        self._state = None
        self._t = 0

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._key = jax.random.PRNGKey(seed)
        self._key, k = jax.random.split(self._key)
        self._state = self._reset(k)
        self._t = 0
        return np.asarray(self._state.obs), {}

    def step(self, action):
        self._state = self._step(self._state, jnp.asarray(action, jnp.float32))
        self._t += 1
        terminated = bool(self._state.done)
        truncated = self._t >= self.env.config.episode_steps
        return np.asarray(self._state.obs), float(self._state.reward), terminated, truncated, {}


def asymmetric_sac_policy(actor_size: int):
    """An SB3 ``SACPolicy`` whose actor sees ``obs[:, :actor_size]`` and critics ``obs[:, actor_size:]``."""
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    from stable_baselines3.sac.policies import SACPolicy

    class Slice(BaseFeaturesExtractor):
        def __init__(self, observation_space, lo: int, hi: int):
            super().__init__(observation_space, hi - lo)
            self.lo, self.hi = lo, hi

        def forward(self, obs):
            return obs[:, self.lo : self.hi]

    class AsymmetricSACPolicy(SACPolicy):
        def make_actor(self, features_extractor=None):
            return super().make_actor(Slice(self.observation_space, 0, actor_size))

        def make_critic(self, features_extractor=None):
            return super().make_critic(Slice(self.observation_space, actor_size, self.observation_space.shape[0]))

    return AsymmetricSACPolicy


def actor_params(actor) -> dict:
    """An SB3 SAC actor's network in jaxuwb's policy layout (torch Linear weights are (out, in))."""

    def kb(linear):
        return linear.weight.detach().cpu().numpy().T, linear.bias.detach().cpu().numpy()

    hidden = [kb(m) for m in actor.latent_pi if hasattr(m, "weight")]
    return brax_layout(hidden, (kb(actor.mu), kb(actor.log_std)))


def stopper(clock: Clock, line: FinishLine, max_seconds: float, actor_of):
    """An SB3 callback (SBX's too) that scores ``actor_of(model)`` every ``line.eval_every`` env
    steps and stops at the line or past ``max_seconds``."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Stop(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % line.eval_every:
                return True
            done = clock.evaluate(self.num_timesteps, actor_of(self.model))
            return not done and clock.seconds() < max_seconds

    return Stop()


def start(trainer: str, table: dict, settings: dict, line: FinishLine, seed: int) -> tuple[Clock, UWBGymEnv, dict]:
    """What an SB3-API run (SB3's, SBX's) begins with: its clock (started), its gymnasium env,
    and the SAC arguments both libraries share."""
    clock = Clock(
        Trace(trainer, settings_name(table, settings), seed, line.name), line, Scorer(line, seed, settings["hidden"])
    )
    shared = dict(
        learning_rate=settings["learning_rate"],
        gamma=0.99,
        batch_size=settings["batch_size"],
        buffer_size=1_000_000,
        learning_starts=1000,
        seed=seed,
        verbose=0,
    )
    return clock, UWBGymEnv(UWBEnv(line.env), seed=seed), shared


def run(settings: dict, line: FinishLine, seed: int, max_seconds: float) -> Trace:
    from stable_baselines3 import SAC

    clock, env, shared = start("SB3", SETTINGS, settings, line, seed)
    model = SAC(
        asymmetric_sac_policy(env.env.config.actor_observation_size),
        env,
        policy_kwargs=dict(net_arch=list(settings["hidden"]), share_features_extractor=False),
        **shared,
    )
    assert model.actor.features_extractor.hi == env.env.config.actor_observation_size  # the split is in place
    model.learn(total_timesteps=10**9, callback=stopper(clock, line, max_seconds, lambda m: actor_params(m.actor)))
    return clock.finish()
