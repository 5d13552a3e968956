"""Brax SAC training (design §9): :func:`train` runs ``brax.training.agents.sac.train`` on the
UWB env with the asymmetric actor-critic, checkpoints at every evaluation and resumes.

Compile-time seam: Brax builds its evaluator's first state from uncommitted arrays, so its
eval program compiles twice; :func:`_one_eval_program` swaps in an evaluator that commits it
(one of the XLA:CPU compile-time tricks, all guarded by the pinned brax version).
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from typing import Any, Callable, Optional

import jax
import jax.numpy as jnp

from jaxuwb.learning._quiet import import_brax

import_brax()

from brax.training import acting  # noqa: E402
from brax.training.agents.sac import train as sac  # noqa: E402

from jaxuwb.learning.env import UWBEnv, wrap_for_training  # noqa: E402
from jaxuwb.learning.networks import make_networks  # noqa: E402, F401 — the public face of training
from jaxuwb.learning.presets import ROBUST_MOTION, TrainConfig, epoch_steps, prefill_steps, total_steps  # noqa: E402, F401
from jaxuwb.learning.resume import (  # noqa: E402, F401
    SACState,
    capture,
    identity,
    load_state,
    remaining,
    restored,
    save_state,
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
    (committed) output of the eval program, so the program compiled twice.
    Committing the first state makes every call hit one compiled program.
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


#: the context that makes every trainer's evaluator :class:`_CommittedEvaluator` (PPO's and APG's too)
one_eval_program = _one_eval_program


def evaluation_callbacks(
    history: list,
    t0: float,
    progress: Optional[Callable[[int, float, dict], None]],
    checkpoint: Optional[Callable[[int, Any], None]],
    steps: Callable[[int], int] = int,
) -> Callable[[int, dict], None]:
    """A Brax ``progress_fn`` for a trainer without a resumable state (PPO, APG): at each
    evaluation it records ``(env steps, seconds, scalar metrics)`` in ``history`` and calls
    ``checkpoint(env steps, policy params just evaluated)`` then ``progress(env steps, seconds,
    metrics)``. ``steps``: the env steps of Brax's own count (APG counts iterations). Run it
    inside :func:`one_eval_program`."""

    def progress_fn(count: int, metrics: dict) -> None:
        step = int(steps(int(count)))
        m = {k: float(v) for k, v in metrics.items() if jnp.ndim(v) == 0}
        history.append((step, time.perf_counter() - t0, m))
        if checkpoint is not None and _CommittedEvaluator.latest_params is not None:
            checkpoint(step, jax.device_get(_CommittedEvaluator.latest_params[1]))
        if progress is not None:
            progress(step, time.perf_counter() - t0, m)

    return progress_fn


def train(
    config: TrainConfig,
    progress: Optional[Callable[[int, float, dict], None]] = None,
    checkpoint: Optional[Callable[[int, Any], None]] = None,
    resume: Optional[SACState] = None,
    on_state: Optional[Callable[[SACState], None]] = None,
    save_buffer: bool = True,
) -> TrainResult:
    """Train a policy with Brax SAC. At each evaluation, ``checkpoint(step, policy_params)``
    (the parameters just evaluated) and ``on_state(SACState)`` (the whole learner, with the
    replay buffer's filled rows unless ``save_buffer`` is False or there are several devices)
    are called first, then ``progress(step, seconds, metrics)``.

    ``resume``: continue from a saved :class:`SACState` — networks, Adam states, α, counters and,
    if saved, the replay buffer; the run does the epochs left of ``config``. Brax refills
    ``min_replay_size`` transitions with the restored policy before it learns again and draws
    new noise (the seed is folded with the step), so a resumed run goes on statistically, not
    bit for bit, from where it stopped.
    """
    if config.exploration_correlation:
        raise ValueError(
            "correlated exploration (TrainConfig.exploration_correlation) runs in the side-by-side loop of "
            "jaxuwb.learning.seeds.train_seeds, not in Brax's sac.train: train it with train_seeds (one seed is fine)"
        )
    env = UWBEnv(config.env)
    history: list = []
    t0 = time.perf_counter()
    epochs = 0 if resume is None else resume.epochs
    num_timesteps, num_evals, seed = config.num_timesteps, config.num_evals, config.seed
    if resume is not None:
        num_timesteps, num_evals = remaining(config, resume)
        if num_evals < 2:
            raise ValueError(f"nothing left to train: the run already did its {resume.epochs} epochs")
        seed = (config.seed * 2654435761 + resume.step) % 2**32

    def progress_fn(step: int, metrics: dict) -> None:
        nonlocal epochs
        if resume is not None and step <= resume.step:
            return  # Brax's evaluation before the first epoch: the resumed policy, already recorded
        m = {k: float(v) for k, v in metrics.items() if jnp.ndim(v) == 0}
        history.append((int(step), time.perf_counter() - t0, m))
        if step > 0:
            epochs += 1
            if on_state is not None:
                on_state(capture(int(step), epochs, save_buffer))
        if checkpoint is not None and _CommittedEvaluator.latest_params is not None:
            checkpoint(int(step), jax.device_get(_CommittedEvaluator.latest_params[1]))
        if progress is not None:
            progress(int(step), time.perf_counter() - t0, m)

    restoring = restored(resume, config) if resume is not None else contextlib.nullcontext()
    with _one_eval_program(), restoring:
        _, params, _ = sac.train(
            environment=env,
            num_timesteps=num_timesteps,
            episode_length=config.env.episode_steps,
            wrap_env_fn=wrap_for_training,
            num_envs=config.num_envs,
            num_eval_envs=config.num_eval_envs,
            learning_rate=config.learning_rate,
            discounting=config.discounting,
            seed=seed,
            batch_size=config.batch_size,
            num_evals=num_evals,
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
