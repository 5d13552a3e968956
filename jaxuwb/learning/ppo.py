"""Brax PPO on the UWB env: :class:`PPOConfig` and :func:`train`.

``brax.training.agents.ppo.train`` as it is, on the same env, wrapper and asymmetric
actor-critic as SAC: the policy sees the actor slice of the observation, the value network
the privileged state (:func:`jaxuwb.learning.networks.make_ppo_networks`). It evaluates the
deterministic policy, as SAC does, and hands back the same :class:`TrainResult`, so the run
directory, ``policy.npz`` and the numpy and ONNX runtimes are the same (docs/learning.md).

Brax's ``ppo.train`` is one Python loop over pmapped epochs with its state inside: several seeds
run one after another, not vmapped side by side as SAC's are (:mod:`jaxuwb.learning.seeds`
rebuilds SAC's loop for that; PPO's is not rebuilt).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from typing import Any, Callable, Optional

import jax

from jaxuwb.learning._quiet import import_brax

import_brax()

from brax.training.agents.ppo import train as brax_ppo  # noqa: E402

from jaxuwb import configio  # noqa: E402
from jaxuwb.learning.env import UWBEnv, wrap_for_training  # noqa: E402
from jaxuwb.learning.networks import make_ppo_networks  # noqa: E402
from jaxuwb.learning.presets import EnvPresets, check_fields  # noqa: E402
from jaxuwb.learning.training import TrainResult, evaluation_callbacks, one_eval_program  # noqa: E402
from jaxuwb.sim.config import EnvConfig  # noqa: E402


@configio.register()
@dataclasses.dataclass(frozen=True)
class PPOConfig(EnvPresets):
    """One Brax PPO run. ``num_timesteps`` counts env steps over all envs (rounded up to whole
    training steps of ``batch_size · num_minibatches · unroll_length`` env steps per evaluation
    interval, as Brax rounds it); the rest are ``ppo.train``'s own arguments."""

    env: EnvConfig = EnvConfig()
    num_timesteps: int = 2_048_000
    num_envs: int = 64
    unroll_length: int = 20
    batch_size: int = 64
    num_minibatches: int = 4
    num_updates_per_batch: int = 4
    policy_hidden: tuple[int, ...] = (64, 64)
    value_hidden: tuple[int, ...] = (64, 64)
    learning_rate: float = 1e-3
    entropy_cost: float = 1e-3
    discounting: float = 0.99
    gae_lambda: float = 0.95
    clipping_epsilon: float = 0.2
    reward_scaling: float = 1.0
    max_grad_norm: float = 1.0
    num_evals: int = 11
    num_eval_envs: int = 128
    seed: int = 0

    algo = "ppo"

    def __post_init__(self):
        check_fields(
            self,
            counts=(
                "num_timesteps",
                "num_envs",
                "unroll_length",
                "batch_size",
                "num_minibatches",
                "num_updates_per_batch",
                "num_evals",
                "num_eval_envs",
            ),
            positive=("learning_rate", "reward_scaling", "max_grad_norm"),
            fractions=("discounting", "gae_lambda", "clipping_epsilon", "entropy_cost"),
            hidden=("policy_hidden", "value_hidden"),
        )
        if self.batch_size * self.num_minibatches % self.num_envs:
            raise ValueError(
                f"PPOConfig: batch_size · num_minibatches ({self.batch_size}·{self.num_minibatches}) must be a "
                f"multiple of num_envs ({self.num_envs})"
            )

    @classmethod
    def preset(
        cls, name: str = "default", reward: Optional[str] = None, command_history: Optional[int] = None, **overrides
    ) -> "PPOConfig":
        """``default``: sized for a 2-core CPU by a small sweep (``python -m studies.tune_trainers
        --algo ppo``, docs/learning.md, "The presets' sweep"): 64 envs, 20-step unrolls, 4
        minibatches of 64 × 20 steps, 4 passes, Adam 1e-3, γ 0.99, λ 0.95, 2×64 ReLU networks,
        2 048 000 env steps (10 intervals of 40 training steps). ``robust`` and ``drive``: the same
        on SAC's robust and drive envs (:func:`jaxuwb.learning.presets.preset_env`)."""
        return super().preset(name, reward, command_history, **overrides)

    @property
    def step_size(self) -> int:
        """Env steps of one Brax training step."""
        return self.batch_size * self.num_minibatches * self.unroll_length

    def total_steps(self) -> int:
        """Env steps the run does in all (``num_timesteps`` rounded up as Brax rounds it)."""
        intervals = max(self.num_evals - 1, 1)
        return intervals * math.ceil(self.num_timesteps / (intervals * self.step_size)) * self.step_size

    def describe(self) -> str:
        return (
            f"PPO, {self.num_envs} envs, {self.unroll_length}-step unrolls, {self.num_minibatches} minibatches × "
            f"{self.num_updates_per_batch} passes per {self.step_size:,} env steps, networks "
            f"{self.policy_hidden}/{self.value_hidden}"
        )


def train(
    config: PPOConfig,
    progress: Optional[Callable[[int, float, dict], None]] = None,
    checkpoint: Optional[Callable[[int, Any], None]] = None,
) -> TrainResult:
    """Train with Brax PPO. At each evaluation (step 0 included) ``checkpoint(step, policy_params)``
    then ``progress(step, seconds, metrics)`` are called, as :func:`jaxuwb.learning.training.train`
    calls them; ``TrainResult.params`` is Brax's (normalizer, policy, value)."""
    t0 = time.perf_counter()
    history: list = []
    progress_fn = evaluation_callbacks(history, t0, progress, checkpoint)
    factory = functools.partial(
        make_ppo_networks,
        actor_size=config.env.actor_observation_size,
        policy_hidden=tuple(config.policy_hidden),
        value_hidden=tuple(config.value_hidden),
    )
    with one_eval_program():
        _, params, _ = brax_ppo.train(
            environment=UWBEnv(config.env),
            num_timesteps=config.num_timesteps,
            episode_length=config.env.episode_steps,
            wrap_env_fn=wrap_for_training,
            num_envs=config.num_envs,
            learning_rate=config.learning_rate,
            entropy_cost=config.entropy_cost,
            discounting=config.discounting,
            unroll_length=config.unroll_length,
            batch_size=config.batch_size,
            num_minibatches=config.num_minibatches,
            num_updates_per_batch=config.num_updates_per_batch,
            reward_scaling=config.reward_scaling,
            clipping_epsilon=config.clipping_epsilon,
            gae_lambda=config.gae_lambda,
            max_grad_norm=config.max_grad_norm,
            network_factory=factory,
            seed=config.seed,
            num_evals=config.num_evals,
            num_eval_envs=config.num_eval_envs,
            deterministic_eval=True,
            progress_fn=progress_fn,
        )
    return TrainResult(jax.device_get(params), history, time.perf_counter() - t0)
