"""Training configs: :class:`TrainConfig` and its presets (design §9)."""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable, Optional

from jaxuwb.learning._quiet import import_brax

import_brax()

from brax.training.agents.sac import networks as sac_networks  # noqa: E402

from jaxuwb import _checks, configio  # noqa: E402
from jaxuwb.learning.networks import make_networks  # noqa: E402
from jaxuwb.sensing.noise import RandomizedNoise  # noqa: E402
from jaxuwb.sim.actuation import Actuation  # noqa: E402
from jaxuwb.sim.config import EnvConfig  # noqa: E402
from jaxuwb.sim.scenarios import ROBUST_MOTION  # noqa: E402

#: The ``drive`` preset's drive trains: every episode draws its actuation between these two ends
#: (``EnvConfig.vary``) — lag 0–0.3 s (2× the realistic 0.15 s), slip 0–5 %, acceleration limits
#: 4 → 0.5 m/s² and 16 → 2 rad/s² (the realistic 1 m/s², 4 rad/s² inside), and one period of
#: latency in half the episodes.
DRIVE_TRAINS = (
    Actuation(accel_max=4.0, alpha_max=16.0),
    Actuation(lag=0.3, accel_max=0.5, alpha_max=2.0, slip=0.05, latency=1),
)
#: K: how many of its last commands the ``drive`` preset's actor sees (docs/training.md, "Drive trains")
DRIVE_COMMANDS = 3


#: The ``massive`` preset's sizes (the rest as ``default``)
MASSIVE = dict(
    num_envs=2048,
    batch_size=512,
    grad_updates_per_step=128,
    min_replay_size=16_384,
    num_timesteps=2_000_000,
    # the whole run fits: once full, Brax's queue rolls its whole buffer on every insert
    max_replay_size=2_100_000,
    learning_rate=1e-3,
)


def check_fields(
    config: Any,
    *,
    counts: tuple[str, ...] = (),
    positive: tuple[str, ...] = (),
    fractions: tuple[str, ...] = (),
    hidden: tuple[str, ...] = (),
) -> None:
    """A trainer config's checks (each field normalised in place): ``counts`` integers ≥ 1,
    ``positive`` numbers > 0, ``fractions`` in [0, 1], ``hidden`` non-empty tuples of layer sizes
    ≥ 1; ``seed`` in [0, 2³²) and ``env`` an :class:`EnvConfig`."""
    owner = type(config).__name__
    put = functools.partial(object.__setattr__, config)
    for name in counts:
        put(name, _checks.integer(f"{owner}.{name}", getattr(config, name), minimum=1))
    for name in positive:
        put(name, _checks.number(f"{owner}.{name}", getattr(config, name), minimum=0.0, strict=True))
    for name in fractions:
        put(name, _checks.number(f"{owner}.{name}", getattr(config, name), minimum=0.0, maximum=1.0))
    for name in hidden:
        sizes = tuple(getattr(config, name))
        if not sizes:
            raise ValueError(f"{owner}.{name}: hidden layer sizes must not be empty")
        put(name, tuple(_checks.integer(f"{owner}.{name}", n, minimum=1) for n in sizes))
    put("seed", _checks.integer(f"{owner}.seed", config.seed, minimum=0, maximum=2**32 - 1))
    if not isinstance(config.env, EnvConfig):
        raise ValueError(f"{owner}.env must be an EnvConfig, got {config.env!r}")


def preset_env(name: str, env: EnvConfig, reward: str, command_history: Optional[int] = None) -> EnvConfig:
    """The training env of preset ``name`` built on ``env`` (every trainer's presets share it):
    ``robust`` and ``drive`` randomise the ranging (:class:`~jaxuwb.sensing.noise.RandomizedNoise`)
    and the TagBot's motion (:data:`ROBUST_MOTION`); ``drive`` also randomises the drive train
    between :data:`DRIVE_TRAINS` with an actor that sees its last :data:`DRIVE_COMMANDS` commands;
    the others keep ``env``. Then ``reward`` (``EnvConfig.with_reward``) and ``command_history``
    (K ≥ 0, ``None``: the preset's)."""
    if name in ("robust", "drive"):
        env = dataclasses.replace(env, noise=RandomizedNoise(), motion=ROBUST_MOTION)
    if name == "drive":
        env = dataclasses.replace(env, actuation=DRIVE_TRAINS[0], command_history=DRIVE_COMMANDS)
    if command_history is not None:
        env = dataclasses.replace(env, command_history=command_history)
    env = env.with_reward(reward)
    if name == "drive":  # after the reward, so that only the actuation varies
        env = dataclasses.replace(env, vary=dataclasses.replace(env, actuation=DRIVE_TRAINS[1]))
    return env


class EnvPresets:
    """The ``preset`` classmethod of PPO's and APG's configs: the trainer's own defaults on the
    env of preset ``name`` (:func:`preset_env`; the class names its ``PRESETS`` and their
    ``PRESET_REWARDS``, and ``algo``)."""

    PRESETS: tuple[str, ...] = ("default", "robust", "drive")
    PRESET_REWARDS = {"default": "aligned", "robust": "aligned", "drive": "aligned"}
    algo = ""

    @classmethod
    def preset(
        cls, name: str = "default", reward: Optional[str] = None, command_history: Optional[int] = None, **overrides
    ):
        """The trainer's defaults on preset ``name``'s env (:func:`preset_env`) with ``overrides``
        (config fields; ``env``: the env to build on)."""
        if name not in cls.PRESETS:
            raise ValueError(f"unknown {cls.algo.upper()} preset {name!r}; valid: {', '.join(cls.PRESETS)}")
        env = overrides.pop("env", EnvConfig())
        overrides["env"] = preset_env(name, env, reward or cls.PRESET_REWARDS[name], command_history)
        return dataclasses.replace(cls(), **overrides)


@configio.register()
@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything one training run needs. Build presets with :meth:`preset`.

    Sizes are counts; ``num_timesteps`` counts env steps (over all envs); learning rate
    and γ as in Brax SAC. ``exploration_correlation`` β in [0, 1): the acting policy's Gaussian
    noise (before the tanh) is an AR(1) process per env, ε_t = β·ε_{t−1} + √(1 − β²)·ξ_t, so that
    exploration persists for about 1/(1 − β) steps (0: Brax's white noise, bit for bit).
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
    exploration_correlation: float = 0.0

    PRESETS = ("default", "paper", "robust", "drive", "massive")
    #: the reward objective (``EnvConfig.with_reward``) each preset trains on unless told otherwise
    PRESET_REWARDS = {
        "default": "aligned",
        "paper": "paper",
        "robust": "aligned",
        "drive": "aligned",
        "massive": "aligned",
    }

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
        object.__setattr__(
            self,
            "exploration_correlation",
            _checks.number("TrainConfig.exploration_correlation", self.exploration_correlation, minimum=0.0),
        )
        if self.exploration_correlation >= 1:
            raise ValueError(f"TrainConfig.exploration_correlation must be < 1, got {self.exploration_correlation}")
        if self.discounting == 0:
            raise ValueError("TrainConfig needs 0 < discounting <= 1")
        if not isinstance(self.env, EnvConfig):
            raise ValueError(f"TrainConfig.env must be an EnvConfig, got {self.env!r}")
        if not self.policy_hidden or not self.q_hidden:
            raise ValueError("hidden layer sizes must not be empty")

    @classmethod
    def preset(
        cls,
        name: str = "default",
        reward: Optional[str] = None,
        command_history: Optional[int] = None,
        **overrides: Any,
    ) -> "TrainConfig":
        """``default``: sized for a 2-core CPU by measurement — 2×64 ReLU, Adam 1e-3, batch 128,
        rewards scaled ×10, 64 envs, 32 updates per 64 env steps, 400 k env steps
        (benchmarks/train_race.py, docs/training.md), on the ``aligned`` reward. ``paper``: the source
        method's 3×256 ReLU networks, Adam 3e-4, γ 0.99, batch 256, unscaled rewards, on the
        ``paper`` reward.

        ``robust``: the default preset's hyperparameters on an environment that randomises the
        ranging model per episode between the paper's and a harsher-than-realistic one
        (:class:`~jaxuwb.sensing.noise.RandomizedNoise`), with a TagBot spawned 0.6–2.5 m away moving
        up to 0.45 m/s (:data:`ROBUST_MOTION`). The robot's actuation stays ideal: trained with
        the realistic one (lag, limits, slip, latency) the same 400 k steps learned far less
        (docs/training.md).

        ``drive``: the robust preset over randomised drive trains — every episode draws its
        actuation between the two ends of :data:`DRIVE_TRAINS` (lag, latency, acceleration
        limits, slip) — with an actor that also sees its last :data:`DRIVE_COMMANDS` commands
        (``EnvConfig.command_history``), so that a lagging, late drive train is predictable to it.

        ``massive``: the default preset's env and networks with thousands of parallel episodes,
        sized for an accelerator (:data:`MASSIVE`): 2048 envs, batch 512, 128 updates per 2048 env
        steps, Adam 1e-3, 2 M env steps, a replay buffer that holds them all. It does fewer,
        larger updates per env step, which an accelerator runs in the time of small ones
        (docs/training.md, "Scale").

        ``reward`` (``"aligned"`` | ``"paper"``) overrides the preset's objective; it is
        applied to ``overrides["env"]`` when one is given (its layout, noise, … are kept, except
        what the robust and drive presets set). ``command_history`` (K ≥ 0) overrides how many
        commands the actor sees (the preset's: 0, or :data:`DRIVE_COMMANDS` for ``drive``).
        """
        if name not in cls.PRESETS:
            raise ValueError(f"unknown preset {name!r}; valid: {', '.join(cls.PRESETS)}")
        env = overrides.pop("env", EnvConfig())
        overrides["env"] = preset_env(name, env, reward or cls.PRESET_REWARDS[name], command_history)
        if name in ("default", "robust", "drive"):
            base = cls()
        elif name == "massive":
            base = cls(**MASSIVE)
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


def prefill_steps(config: TrainConfig) -> int:
    """Env steps Brax SAC spends filling the replay buffer before it learns."""
    return -(-config.min_replay_size // config.num_envs) * config.num_envs


def epoch_steps(config: TrainConfig) -> int:
    """Env steps per training epoch (between two evaluations), as Brax SAC computes it."""
    intervals = max(config.num_evals - 1, 1)
    batches = -(-(config.num_timesteps - prefill_steps(config)) // (intervals * config.num_envs))
    return batches * config.num_envs


def total_steps(config: TrainConfig) -> int:
    """Env steps the run does in all: the warm-up plus whole epochs, so ``config.num_timesteps``
    rounded up as Brax SAC rounds it."""
    return prefill_steps(config) + max(config.num_evals - 1, 1) * epoch_steps(config)


#: ``--smoke`` (``jaxuwb train --smoke``): SAC's smallest run that exercises every stage
SMOKE = dict(
    num_timesteps=600,
    num_envs=4,
    batch_size=16,
    min_replay_size=64,
    max_replay_size=2000,
    grad_updates_per_step=2,
    num_evals=2,
    num_eval_envs=4,
)
#: ``--smoke`` for each trainer (``--algo``)
SMOKES = {
    "sac": SMOKE,
    "ppo": dict(
        num_timesteps=400, num_envs=4, batch_size=4, num_minibatches=2, unroll_length=10, num_evals=2, num_eval_envs=4
    ),
    "apg": dict(num_timesteps=400, num_envs=4, horizon_length=8, num_evals=2, num_eval_envs=4),
}
