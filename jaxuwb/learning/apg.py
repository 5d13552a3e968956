"""Brax APG (analytic policy gradients) on the UWB env: :class:`APGConfig` and :func:`train`.

``brax.training.agents.apg.train`` as it is: it rolls the policy ``horizon_length`` steps
through ``env.step`` and follows the gradient of the mean reward straight back through them
— the unicycle and drive train, the reparameterised ranging draws, NLLS and the onboard
filter. It trains on the env's smooth surrogate (``EnvConfig.smooth``: the collision penalty,
the front cone, shadowing and the filter's gate as sigmoids, docs/learning.md, "A
differentiable step") and evaluates, checkpoints and reports on the env as designed, so its
numbers compare with SAC's and PPO's. The gradient is cut at every horizon (Brax's design).

The auto-reset stays a ``lax.cond`` (``num_envs`` ≤ :attr:`FreshAutoResetWrapper.GATHER_ABOVE`):
reverse-mode differentiation cannot pass the ``while_loop`` of the larger batches' reset.
Brax's ``apg.train`` is one Python loop over pmapped epochs: several seeds run one after
another, as with PPO.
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

from brax.training.agents.apg import train as brax_apg  # noqa: E402

from jaxuwb import configio  # noqa: E402
from jaxuwb.learning.env import FreshAutoResetWrapper, UWBEnv, wrap_for_training  # noqa: E402
from jaxuwb.learning.networks import make_apg_networks  # noqa: E402
from jaxuwb.learning.presets import EnvPresets, check_fields  # noqa: E402
from jaxuwb.learning.training import TrainResult, evaluation_callbacks, one_eval_program  # noqa: E402
from jaxuwb.sim.config import EnvConfig  # noqa: E402


@configio.register()
@dataclasses.dataclass(frozen=True)
class APGConfig(EnvPresets):
    """One Brax APG run. ``env``: the env as designed (APG trains on its smooth surrogate);
    ``num_timesteps``: env steps over all envs, done as policy updates of ``num_envs`` ×
    ``horizon_length`` steps (rounded up to whole updates per evaluation interval);
    ``learning_rate`` (Adam, decayed by ``schedule_decay`` per update), ``max_gradient_norm``,
    ``var_scale`` (the sampling noise, × Brax's tanh-normal scale) as ``apg.train`` takes them."""

    env: EnvConfig = EnvConfig()
    num_timesteps: int = 1_996_800
    num_envs: int = 64
    horizon_length: int = 32
    policy_hidden: tuple[int, ...] = (64, 64)
    learning_rate: float = 3e-3
    schedule_decay: float = 0.999
    max_gradient_norm: float = 1.0
    var_scale: float = 0.1
    num_evals: int = 16
    num_eval_envs: int = 128
    seed: int = 0

    algo = "apg"

    def __post_init__(self):
        check_fields(
            self,
            counts=("num_timesteps", "num_envs", "horizon_length", "num_evals", "num_eval_envs"),
            positive=("learning_rate", "max_gradient_norm", "var_scale"),
            fractions=("schedule_decay",),
            hidden=("policy_hidden",),
        )
        if self.num_envs > FreshAutoResetWrapper.GATHER_ABOVE:
            raise ValueError(
                f"APGConfig.num_envs must be <= {FreshAutoResetWrapper.GATHER_ABOVE} (larger batches reset through a "
                f"while_loop, which reverse-mode gradients cannot pass), got {self.num_envs}"
            )
        if self.env.smooth:
            raise ValueError("APGConfig.env is the env as designed (smooth=False); APG trains on its smooth surrogate")

    @classmethod
    def preset(
        cls, name: str = "default", reward: Optional[str] = None, command_history: Optional[int] = None, **overrides
    ) -> "APGConfig":
        """``default``: sized for a 2-core CPU by a small sweep (``python -m studies.tune_trainers
        --algo apg``, docs/learning.md, "The presets' sweep"): 64 envs, 32-step horizons (3.2 s),
        Adam 3e-3 decayed 0.999 per update, gradients clipped to norm 1, 2×64 ReLU, 1 996 800 env
        steps (15 intervals of 65 updates). ``robust`` and ``drive``: the same on SAC's robust and
        drive envs (:func:`jaxuwb.learning.presets.preset_env`)."""
        return super().preset(name, reward, command_history, **overrides)

    @property
    def step_size(self) -> int:
        """Env steps of one policy update."""
        return self.num_envs * self.horizon_length

    @property
    def policy_updates(self) -> int:
        return math.ceil(self.num_timesteps / self.step_size)

    @property
    def updates_per_epoch(self) -> int:
        """Updates between two evaluations, as ``apg.train`` rounds them."""
        return max(1, round(self.policy_updates / max(self.num_evals - 1, 1)))

    def total_steps(self) -> int:
        return max(self.num_evals - 1, 1) * self.updates_per_epoch * self.step_size

    def describe(self) -> str:
        return (
            f"APG, {self.num_envs} envs, {self.horizon_length}-step horizons "
            f"({self.horizon_length * self.env.t_s:g} s), "
            f"one update per {self.step_size:,} env steps, policy {self.policy_hidden}"
        )


def train(
    config: APGConfig,
    progress: Optional[Callable[[int, float, dict], None]] = None,
    checkpoint: Optional[Callable[[int, Any], None]] = None,
    *,
    make_env: Callable[[EnvConfig], UWBEnv] = UWBEnv,
    networks: Optional[Callable] = None,
) -> TrainResult:
    """Train with Brax APG on ``config.env``'s smooth surrogate, evaluated on ``config.env``. The
    callbacks are :func:`jaxuwb.learning.ppo.train`'s (steps in env steps); ``TrainResult.params``
    is Brax's (normalizer, policy). ``make_env`` builds the env from an :class:`EnvConfig` (a
    study's variant of :class:`UWBEnv`); ``networks`` wraps the network factory (``factory →
    factory``: a study's own initialisation)."""
    if config.updates_per_epoch < 1:
        raise ValueError("APGConfig: no policy update per evaluation interval")
    t0 = time.perf_counter()
    history: list = []
    progress_fn = evaluation_callbacks(
        history, t0, progress, checkpoint, steps=lambda it: it * config.updates_per_epoch * config.step_size
    )
    factory = functools.partial(
        make_apg_networks,
        actor_size=config.env.actor_observation_size,
        policy_hidden=tuple(config.policy_hidden),
        var_scale=config.var_scale,
    )
    if networks is not None:
        factory = networks(factory)
    smooth = dataclasses.replace(config.env, smooth=True)
    with one_eval_program():
        _, params, _ = brax_apg.train(
            environment=make_env(smooth),
            eval_env=make_env(config.env),
            episode_length=config.env.episode_steps,
            policy_updates=config.updates_per_epoch * max(config.num_evals - 1, 1),
            wrap_env_fn=wrap_for_training,
            horizon_length=config.horizon_length,
            num_envs=config.num_envs,
            num_evals=config.num_evals,
            num_eval_envs=config.num_eval_envs,
            learning_rate=config.learning_rate,
            schedule_decay=config.schedule_decay,
            max_gradient_norm=config.max_gradient_norm,
            seed=config.seed,
            deterministic_eval=True,
            network_factory=factory,
            progress_fn=progress_fn,
        )
    return TrainResult(jax.device_get(params), history, time.perf_counter() - t0)
