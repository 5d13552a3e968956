"""Brax SAC with an asymmetric actor-critic (design §9).

The flat observation is [actor part (3H ranges) | privileged part (x_t, y_t, θ)]. Brax SAC
has no dict observations, so :func:`make_networks` — a ``network_factory`` for
``brax.training.agents.sac.train`` — splits it inside the networks: the policy reads only
the actor slice, the Q networks only the privileged slice (plus the action).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import time
from typing import Any, Callable, Optional

import jax
import jax.numpy as jnp

from jaxuwb._quiet import import_brax

import_brax()

from brax.training import (  # noqa: E402
    acting,
    networks,
    types,  # noqa: E402
)
from brax.training.acme import running_statistics  # noqa: E402
from brax.training.agents.sac import networks as sac_networks  # noqa: E402
from brax.training.agents.sac import train as sac  # noqa: E402

from jaxuwb import _checks  # noqa: E402
from jaxuwb.dynamics import EnvConfig  # noqa: E402
from jaxuwb.env import UWBEnv, wrap_for_training  # noqa: E402
from jaxuwb.policy import lecun_uniform  # noqa: E402
from jaxuwb.ranging import RandomizedNoise  # noqa: E402
from jaxuwb.scenarios import TrainingMotion  # noqa: E402


def _lecun_uniform_init(net: networks.FeedForwardNetwork) -> Callable[[jax.Array], Any]:
    """``net.init`` as ONE jitted random draw (:func:`jaxuwb.policy.lecun_uniform`): Brax's
    initialisation of its MLPs (LeCun-uniform kernels, zero biases) without flax's per-layer
    key plumbing.

    On XLA:CPU each random draw and key split compiles to a loop of its own; flax's eager
    init of the two Q networks compiled a dozen of them (≈ 1.5 s for both networks, against
    ≈ 0.3 s now). Same tree, same distribution (tested).
    """
    shapes = jax.eval_shape(net.init, jax.random.PRNGKey(0))
    lecun_uniform(jax.random.PRNGKey(0), shapes)  # validates: a plain MLP
    return jax.jit(lambda key: lecun_uniform(key, shapes))


def _sliced(
    net: networks.FeedForwardNetwork, lo: int, hi: Optional[int], with_action: bool
) -> networks.FeedForwardNetwork:
    """``net`` whose ``apply`` sees only ``obs[..., lo:hi]`` (and whose init is one draw)."""
    if with_action:
        apply = lambda proc, params, obs, act: net.apply(proc, params, obs[..., lo:hi], act)  # noqa: E731
    else:
        apply = lambda proc, params, obs: net.apply(proc, params, obs[..., lo:hi])  # noqa: E731
    return networks.FeedForwardNetwork(init=_lecun_uniform_init(net), apply=apply)


def make_networks(
    observation_size: int,
    action_size: int,
    preprocess_observations_fn: types.PreprocessObservationFn = types.identity_observation_preprocessor,
    *,
    actor_size: int,
    policy_hidden: tuple[int, ...] = (64, 64),
    q_hidden: tuple[int, ...] = (64, 64),
) -> sac_networks.SACNetworks:
    """SAC networks with the policy on ``obs[:actor_size]`` and the Q networks on ``obs[actor_size:]``.

    Bind ``actor_size`` (and the hidden sizes) with ``functools.partial`` to get a Brax
    ``network_factory``. ReLU MLPs, tanh-normal policy as in Brax's own SAC networks.
    """
    if not 0 < actor_size < observation_size:
        raise ValueError(f"actor_size must be in (0, {observation_size}), got {actor_size}")
    if preprocess_observations_fn is running_statistics.normalize:
        # Brax's normalizer spans the full observation, but each network sees a slice of it,
        # and a checkpoint stores no normalizer: reject instead of mis-normalising.
        raise ValueError(
            "normalize_observations=True is not supported by the asymmetric (sliced) networks; "
            "train with normalize_observations=False (the observations are ranges and poses in metres)"
        )
    dist = sac_networks.distribution.NormalTanhDistribution(event_size=action_size)
    policy = networks.make_policy_network(
        dist.param_size,
        actor_size,
        preprocess_observations_fn=preprocess_observations_fn,
        hidden_layer_sizes=policy_hidden,
        activation=jax.nn.relu,
    )
    q = networks.make_q_network(
        observation_size - actor_size,
        action_size,
        preprocess_observations_fn=preprocess_observations_fn,
        hidden_layer_sizes=q_hidden,
        activation=jax.nn.relu,
    )
    return sac_networks.SACNetworks(
        policy_network=_sliced(policy, 0, actor_size, with_action=False),
        q_network=_sliced(q, actor_size, None, with_action=True),
        parametric_action_distribution=dist,
    )


#: The robust preset's training TagBot: spawns 0.6–2.5 m away; sinusoids up to 2π·0.02·2.5 =
#: 0.31 m/s per axis (0.44 m/s together) — random smooth paths, none of the evaluation scenarios.
ROBUST_MOTION = TrainingMotion(spawn=(0.6, 2.5), frequency=(0.008, 0.02))


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything one training run needs. Build presets with :meth:`preset`.

    Sizes are counts; ``num_timesteps`` counts env steps (over all envs); learning rate
    and γ as in Brax SAC.
    """

    env: EnvConfig = EnvConfig()
    num_timesteps: int = 400_000
    num_envs: int = 64
    policy_hidden: tuple[int, ...] = (64, 64)
    q_hidden: tuple[int, ...] = (64, 64)
    learning_rate: float = 1e-3
    discounting: float = 0.99
    batch_size: int = 128
    grad_updates_per_step: int = 32
    min_replay_size: int = 2048
    max_replay_size: int = 1_000_000
    reward_scaling: float = 10.0
    tau: float = 0.005
    num_evals: int = 16
    num_eval_envs: int = 128
    seed: int = 0

    PRESETS = ("default", "paper", "robust")
    #: the reward objective (``EnvConfig.with_reward``) each preset trains on unless told otherwise
    PRESET_REWARDS = {"default": "aligned", "paper": "paper", "robust": "aligned"}

    def __post_init__(self):
        for name in ("num_timesteps", "num_envs", "batch_size", "grad_updates_per_step", "num_evals", "num_eval_envs"):
            object.__setattr__(self, name, _checks.integer(f"TrainConfig.{name}", getattr(self, name), minimum=1))
        for name in ("min_replay_size", "max_replay_size", "seed"):
            object.__setattr__(self, name, _checks.integer(f"TrainConfig.{name}", getattr(self, name), minimum=0))
        if self.seed >= 2**32:
            raise ValueError(f"TrainConfig.seed must be < 2**32, got {self.seed}")
        object.__setattr__(
            self,
            "learning_rate",
            _checks.number("TrainConfig.learning_rate", self.learning_rate, minimum=0.0, strict=True),
        )
        object.__setattr__(
            self, "discounting", _checks.number("TrainConfig.discounting", self.discounting, minimum=0.0, maximum=1.0)
        )
        object.__setattr__(
            self,
            "reward_scaling",
            _checks.number("TrainConfig.reward_scaling", self.reward_scaling, minimum=0.0, strict=True),
        )
        object.__setattr__(self, "tau", _checks.number("TrainConfig.tau", self.tau, minimum=0.0, maximum=1.0))
        if self.discounting == 0:
            raise ValueError("TrainConfig needs 0 < discounting <= 1")
        if not isinstance(self.env, EnvConfig):
            raise ValueError(f"TrainConfig.env must be an EnvConfig, got {self.env!r}")
        if not self.policy_hidden or not self.q_hidden:
            raise ValueError("hidden layer sizes must not be empty")

    @classmethod
    def preset(cls, name: str = "default", reward: Optional[str] = None, **overrides: Any) -> "TrainConfig":
        """``default``: sized for a 2-core CPU by measurement — 2×64 ReLU, Adam 1e-3, batch 128,
        rewards scaled ×10, 64 envs, 32 updates per 64 env steps, 400 k env steps
        (benchmarks/train_vs_sb3.py, README), on the ``aligned`` reward. ``paper``: the source
        method's 3×256 ReLU networks, Adam 3e-4, γ 0.99, batch 256, unscaled rewards, on the
        ``paper`` reward.

        ``robust``: the default preset's hyperparameters on an environment that randomises the
        ranging model per episode between the paper's and a harsher-than-realistic one
        (:class:`~jaxuwb.ranging.RandomizedNoise`), with a TagBot spawned 0.6–2.5 m away moving
        up to 0.45 m/s (:data:`ROBUST_MOTION`). The robot's actuation stays ideal: trained with
        the realistic one (lag, limits, slip, latency) the same 400 k steps reached a return of
        69 instead of 241 and an MLE 15–25 % worse (seed 0, measured).

        ``reward`` (``"aligned"`` | ``"paper"``) overrides the preset's objective; it is
        applied to ``overrides["env"]`` when one is given (its layout, noise, … are kept, except
        what the robust preset sets).
        """
        if name not in cls.PRESETS:
            raise ValueError(f"unknown preset {name!r}; valid: {', '.join(cls.PRESETS)}")
        env = overrides.pop("env", EnvConfig())
        if name == "robust":
            env = dataclasses.replace(env, noise=RandomizedNoise(), motion=ROBUST_MOTION)
        overrides["env"] = env.with_reward(reward or cls.PRESET_REWARDS[name])
        if name in ("default", "robust"):
            base = cls()
        elif name == "paper":
            base = cls(
                policy_hidden=(256, 256, 256),
                q_hidden=(256, 256, 256),
                learning_rate=3e-4,
                discounting=0.99,
                batch_size=256,
                num_envs=16,
                grad_updates_per_step=4,
                min_replay_size=8192,
                reward_scaling=1.0,
            )
        return dataclasses.replace(base, **overrides)

    def network_factory(self) -> Callable[..., sac_networks.SACNetworks]:
        return functools.partial(
            make_networks,
            actor_size=self.env.actor_observation_size,
            policy_hidden=tuple(self.policy_hidden),
            q_hidden=tuple(self.q_hidden),
        )


@dataclasses.dataclass(frozen=True)
class TrainResult:
    """``params`` = (normalizer params, policy params) as Brax returns them; ``history`` of
    (env steps, wall seconds, metrics) per evaluation."""

    params: Any
    history: list
    seconds: float


class _CommittedEvaluator(acting.Evaluator):
    """Brax's ``Evaluator`` with its first eval state committed to the device.

    Brax builds the first state from uncommitted arrays, and every later one is the
    (committed) output of the eval program, so the program compiled twice (≈ 1.5 s each
    on this CPU). Committing the first state makes every call hit one compiled program.
    """

    #: the (normalizer, policy) params of the latest evaluation (what :func:`train` checkpoints)
    latest_params: Any = None

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._eval_state_to_donate = jax.device_put(self._eval_state_to_donate, jax.local_devices()[0])

    def run_evaluation(self, policy_params, training_metrics, aggregate_episodes: bool = True):
        type(self).latest_params = policy_params
        return super().run_evaluation(policy_params, training_metrics, aggregate_episodes)


@contextlib.contextmanager
def _one_eval_program():
    """Let ``sac.train`` build :class:`_CommittedEvaluator` instead of Brax's (restored after)."""
    saved = acting.Evaluator
    acting.Evaluator = _CommittedEvaluator
    _CommittedEvaluator.latest_params = None
    try:
        yield
    finally:
        acting.Evaluator = saved
        _CommittedEvaluator.latest_params = None


def train(
    config: TrainConfig,
    progress: Optional[Callable[[int, float, dict], None]] = None,
    checkpoint: Optional[Callable[[int, Any], None]] = None,
) -> TrainResult:
    """Train a policy with Brax SAC. At each evaluation, ``checkpoint(step, policy_params)``
    (the parameters just evaluated) is called first, then ``progress(step, seconds, metrics)``."""
    env = UWBEnv(config.env)
    history: list = []
    t0 = time.perf_counter()

    def progress_fn(step: int, metrics: dict) -> None:
        m = {k: float(v) for k, v in metrics.items() if jnp.ndim(v) == 0}
        history.append((int(step), time.perf_counter() - t0, m))
        if checkpoint is not None and _CommittedEvaluator.latest_params is not None:
            checkpoint(int(step), jax.device_get(_CommittedEvaluator.latest_params[1]))
        if progress is not None:
            progress(int(step), time.perf_counter() - t0, m)

    with _one_eval_program():
        _, params, _ = sac.train(
            environment=env,
            num_timesteps=config.num_timesteps,
            episode_length=config.env.episode_steps,
            wrap_env_fn=wrap_for_training,
            num_envs=config.num_envs,
            num_eval_envs=config.num_eval_envs,
            learning_rate=config.learning_rate,
            discounting=config.discounting,
            seed=config.seed,
            batch_size=config.batch_size,
            num_evals=config.num_evals,
            reward_scaling=config.reward_scaling,
            tau=config.tau,
            min_replay_size=config.min_replay_size,
            max_replay_size=config.max_replay_size,
            grad_updates_per_step=config.grad_updates_per_step,
            deterministic_eval=True,
            network_factory=config.network_factory(),
            progress_fn=progress_fn,
        )
    return TrainResult(jax.device_get(params), history, time.perf_counter() - t0)
