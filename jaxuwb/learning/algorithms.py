"""The trainers by name: Brax SAC (the default), PPO and APG (:data:`ALGORITHMS`).

Each has a frozen config with presets (``Config.preset(name, reward, command_history, **overrides)``)
and a ``train(config, progress, checkpoint)`` that calls back at every evaluation with the env
steps done and returns a :class:`~jaxuwb.learning.training.TrainResult` whose ``params[1]`` is
the policy, in the one format :func:`jaxuwb.control.policy.save` writes.
"""

from __future__ import annotations

from typing import Any, Callable

from jaxuwb.learning import apg, ppo, training
from jaxuwb.learning.presets import TrainConfig
from jaxuwb.learning.presets import total_steps as sac_total_steps

#: name → (config class, train function)
ALGORITHMS: dict[str, tuple[type, Callable[..., training.TrainResult]]] = {
    "sac": (TrainConfig, training.train),
    "ppo": (ppo.PPOConfig, ppo.train),
    "apg": (apg.APGConfig, apg.train),
}


def config_class(algo: str) -> type:
    """The config class of trainer ``algo`` (``ValueError`` naming the valid ones)."""
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algo!r}; valid: {', '.join(ALGORITHMS)}")
    return ALGORITHMS[algo][0]


def name_of(config: Any) -> str:
    """The trainer a config belongs to."""
    for algo, (cls, _) in ALGORITHMS.items():
        if type(config) is cls:
            return algo
    raise ValueError(f"not a trainer config: {type(config).__name__}")


def train(config: Any, progress=None, checkpoint=None) -> training.TrainResult:
    """Train ``config`` with its trainer (SAC without resume; see :func:`jaxuwb.learning.training.train`)."""
    return ALGORITHMS[name_of(config)][1](config, progress, checkpoint)


def total_steps(config: Any) -> int:
    """Env steps the run of ``config`` does in all (its trainer's rounding)."""
    return sac_total_steps(config) if isinstance(config, TrainConfig) else config.total_steps()
