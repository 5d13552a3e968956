"""One scoring for every trainer in the race: the finish lines, the deterministic return, the
hold accuracy, and the trace of a run.

A peer's trained actor (an MLP from the 30 ranges to the tanh-normal's mean and log-std) is
written as a jaxuwb policy checkpoint (:func:`checkpoint`), so the return is the same jitted
rollout and the MLE the same :func:`jaxuwb.assessment.evaluation.evaluate` for everyone.
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path
from typing import Callable, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb.assessment import evaluation
from jaxuwb.control import policy
from jaxuwb.deploy.inference import mode_action
from jaxuwb.learning.env import UWBEnv
from jaxuwb.learning.presets import TrainConfig
from jaxuwb.sim.config import EnvConfig


@dataclasses.dataclass(frozen=True)
class FinishLine:
    """What a run trains on and when it has finished: ``reward`` (the env's objective), the
    evaluation interval ``eval_every`` (env steps), and either an evaluation ``return_at_least``
    (the early threshold) or an ``mle_at_most`` (m) on the 85 cm line (the converged policy)."""

    name: str
    reward: str
    eval_every: int
    return_at_least: Optional[float] = None
    mle_at_most: Optional[float] = None

    @property
    def env(self) -> EnvConfig:
        """The env every trainer trains on for this line (the default preset's, with ``reward``)."""
        return TrainConfig.preset("default", reward=self.reward).env

    def reached(self, ret: float, mle: Optional[float]) -> bool:
        if self.return_at_least is not None:
            return ret >= self.return_at_least
        return mle is not None and mle <= self.mle_at_most

    def describe(self) -> str:
        if self.return_at_least is not None:
            return f"evaluation return ≥ {self.return_at_least:g} ({self.reward} reward)"
        return f"MLE ≤ {100 * self.mle_at_most:.1f} cm on the 85 cm line ({self.reward} reward)"


#: the two finish lines: the early threshold on the paper reward, and a converged policy
LINES = {
    "early": FinishLine("early", "paper", 1000, return_at_least=270.0),
    "converged": FinishLine("converged", "aligned", 25_000, mle_at_most=0.095),
}
#: evaluation episodes per return (as Brax SAC's in-loop evaluation) and realizations per MLE
EVAL_EPISODES = 128
MLE_REALIZATIONS = 200


class Scorer:
    """Deterministic-policy return over ``EVAL_EPISODES`` fresh episodes (a new draw each call,
    from ``seed``), and the MLE on the 85 cm line, of policy parameters in jaxuwb's layout, in the
    line's env (or ``env_config``)."""

    def __init__(self, line: FinishLine, seed: int, hidden: Sequence[int], env_config: EnvConfig | None = None):
        self.line = line
        self.env_config = line.env if env_config is None else env_config
        self.spec = policy.PolicySpec.from_env(self.env_config, tuple(hidden))
        env = UWBEnv(self.env_config)
        n_actor, steps = self.env_config.actor_observation_size, self.env_config.episode_steps

        def episode_returns(params, key):
            s = jax.vmap(env.reset)(jax.random.split(key, EVAL_EPISODES))

            def step(carry, _):
                s, alive, total = carry
                s = jax.vmap(env.step)(s, mode_action(params, s.obs[:, :n_actor], jnp))
                total = total + alive * s.reward
                return (s, alive * (1.0 - s.done), total), None

            zeros = jnp.zeros(EVAL_EPISODES)
            (_, _, total), _ = jax.lax.scan(step, (s, zeros + 1.0, zeros), None, steps)
            return jnp.mean(total)

        self._returns = jax.jit(episode_returns)
        self._key = jax.random.PRNGKey(seed + 10_000)
        self._dir = tempfile.TemporaryDirectory(prefix="race-")
        self._count = 0

    def score(self, params) -> float:
        """Mean evaluation return of ``params`` (``{"params": {"hidden_i": …}}``)."""
        self._key, k = jax.random.split(self._key)
        return float(self._returns(jax.tree.map(jnp.asarray, params), k))

    def checkpoint(self, params) -> Path:
        """``params`` written as a policy checkpoint (a new file each call)."""
        self._count += 1
        return policy.save(Path(self._dir.name) / f"p{self._count}.npz", self.spec, params)

    def mle(self, params) -> float:
        """MLE (m) of ``params`` on the 85 cm line, paper ranging, ``MLE_REALIZATIONS`` realizations."""
        r = evaluation.evaluate(str(self.checkpoint(params)), "line", 0.85, n_realizations=MLE_REALIZATIONS, seed=0)
        return r.mu_cm / 100


def brax_layout(layers: Sequence[tuple[np.ndarray, np.ndarray]], mean_and_log_std) -> dict:
    """jaxuwb's policy tree from a peer's hidden ``layers`` ((in, out) kernel, bias) and its
    output heads ``mean_and_log_std`` = ((kernel, bias) of the mean, (kernel, bias) of the
    log-std): the last layer is the two heads side by side, as Brax's (loc, scale) output."""
    (mk, mb), (sk, sb) = mean_and_log_std
    last = (np.concatenate([mk, sk], axis=1), np.concatenate([mb, sb]))
    return {
        "params": {
            f"hidden_{i}": {"kernel": np.asarray(k, np.float32), "bias": np.asarray(b, np.float32)}
            for i, (k, b) in enumerate([*layers, last])
        }
    }


@dataclasses.dataclass
class Trace:
    """One run's evaluations: (env step, seconds since the run began with evaluation time
    taken out, return, MLE in m or None), its total seconds, and where it crossed the line."""

    trainer: str
    settings: str
    seed: int
    line: str
    points: list = dataclasses.field(default_factory=list)
    total_seconds: float = 0.0
    hit: Optional[tuple[int, float]] = None


class Clock:
    """A run's wall-clock with the evaluations' time taken out (for trainers whose evaluation
    is not part of their training loop), and the trace it fills."""

    def __init__(self, trace: Trace, line: FinishLine, scorer: Scorer):
        self.trace, self.line, self.scorer = trace, line, scorer
        self.t0 = time.perf_counter()
        self.excluded = 0.0

    def seconds(self) -> float:
        return time.perf_counter() - self.t0 - self.excluded

    def evaluate(self, step: int, params, ret: Optional[float] = None, at: Optional[float] = None) -> bool:
        """Score ``params`` at env ``step`` (the return too unless given), log it at ``at``
        seconds (now unless given), and say whether the line is crossed."""
        seconds = self.seconds() if at is None else at
        t = time.perf_counter()
        if ret is None:
            ret = self.scorer.score(params)
        mle = self.scorer.mle(params) if self.line.mle_at_most is not None else None
        self.excluded += time.perf_counter() - t
        self.trace.points.append((int(step), float(seconds), float(ret), mle))
        mle_text = "" if mle is None else f"  MLE {100 * mle:5.2f} cm"
        print(f"  {self.trace.trainer:>7} step {step:>8,}  {seconds:7.1f} s  return {ret:6.1f}{mle_text}", flush=True)
        if self.trace.hit is None and self.line.reached(ret, mle):
            self.trace.hit = (int(step), float(seconds))
        return self.trace.hit is not None

    def finish(self) -> Trace:
        self.trace.total_seconds = self.seconds()
        return self.trace


Run = Callable[[dict, FinishLine, int, float], Trace]


def settings_name(table: dict, settings: dict) -> str:
    """The name ``settings`` has in a peer's ``SETTINGS`` table (itself, as text, if none)."""
    return next((k for k, v in table.items() if v == settings), str(settings))
