"""rejax SAC (pure JAX: its whole training loop is one jitted program) in the race.

rejax trains on gymnax environments: it gets jaxuwb's env through
:class:`jaxuwb.learning.gymnax_view.GymnaxView`. Its actor and critic are flax modules held by
the algorithm, so :func:`asymmetric` puts rejax's own modules behind a slice: the actor reads the
30 ranges, the critics the privileged state. rejax treats every ``done`` as terminal (no
bootstrapping through the episode clock, unlike Brax SAC): that is its library's choice.

The training program cannot be stopped from outside, so its evaluation callback only ships the
actor's parameters to the host with a timestamp; they are scored afterwards by the race's one
scorer (that time is not counted), and a run past its time cap is stopped from the callback.
"""

from __future__ import annotations

import logging
import time

import jax
import numpy as np

from benchmarks.peers.scoring import FinishLine, Scorer, Trace, brax_layout, settings_name
from jaxuwb.learning.gymnax_view import GymnaxView

#: the sweep's candidates (docs/benchmarks.md); ``num_envs`` envs per iteration and
#: ``num_epochs`` updates each (1 and 1: one update per env step, as SB3)
SETTINGS = {
    "2x64-1env": dict(hidden=(64, 64), learning_rate=1e-3, batch_size=256, num_envs=1, num_epochs=1),
    "2x64-16env": dict(hidden=(64, 64), learning_rate=1e-3, batch_size=256, num_envs=16, num_epochs=8),
    "2x64-64env": dict(hidden=(64, 64), learning_rate=1e-3, batch_size=128, num_envs=64, num_epochs=32),
    "2x256-1env": dict(hidden=(256, 256), learning_rate=1e-3, batch_size=256, num_envs=1, num_epochs=1),
}
#: rejax's default buffer: a larger one is copied on every step (its ``lax.cond`` around the
#: updates carries the whole buffer), 1 M rows made one env step cost 26 ms here
BUFFER = 131_072
#: env steps a run is given (its loop has a fixed length); a time cap stops it earlier
MAX_STEPS = {"early": 20_000, "converged": 800_000}


class _TimeUp(Exception):
    pass


def asymmetric(algo, actor_size: int):
    """``algo`` (a rejax ``SAC``) with its actor reading ``obs[..., :actor_size]`` and its critic the rest."""
    import flax.linen as nn

    class RangesPolicy(nn.Module):
        inner: nn.Module

        def __call__(self, obs, rng):
            return self.inner(obs[..., :actor_size], rng)

        def act(self, obs, rng):
            return self.inner.act(obs[..., :actor_size], rng)

        def action_log_prob(self, obs, rng):
            return self.inner.action_log_prob(obs[..., :actor_size], rng)

    class PrivilegedCritic(nn.Module):
        inner: nn.Module

        def __call__(self, obs, action):
            return self.inner(obs[..., actor_size:], action)

    return algo.replace(actor=RangesPolicy(algo.actor), critic=PrivilegedCritic(algo.critic))


def actor_params(params: dict, n_hidden: int) -> dict:
    """rejax's actor parameters (``features`` MLP, ``action_mean``, ``action_log_std``) in jaxuwb's layout."""
    p = params["params"]["inner"]

    def kb(layer):
        return np.asarray(layer["kernel"]), np.asarray(layer["bias"])

    hidden = [kb(p["features"][f"Dense_{i}"]) for i in range(n_hidden)]
    return brax_layout(hidden, (kb(p["action_mean"]), kb(p["action_log_std"])))


def make(settings: dict, env_config, total_timesteps: int, eval_freq: int, eval_callback):
    """A rejax ``SAC`` with ``settings`` on the gymnax view of ``env_config``, split asymmetrically."""
    from rejax import SAC

    env = GymnaxView(env_config)
    algo = SAC.create(
        env=env,
        env_params=env.default_params,
        total_timesteps=total_timesteps,
        eval_freq=eval_freq,
        skip_initial_evaluation=True,
        learning_rate=settings["learning_rate"],
        batch_size=settings["batch_size"],
        num_envs=settings["num_envs"],
        num_epochs=settings["num_epochs"],
        hidden_layer_sizes=settings["hidden"],
        buffer_size=settings.get("buffer_size", BUFFER),
        fill_buffer=1000,
        gamma=0.99,
        polyak=0.995,  # Brax's and jaxuwb's tau 0.005
    )
    return asymmetric(algo.replace(eval_callback=eval_callback), env_config.actor_observation_size)


def run(settings: dict, line: FinishLine, seed: int, max_seconds: float) -> Trace:
    import rejax  # noqa: F401 — the library is imported before the clock starts, as every peer's

    trace = Trace("rejax", settings_name(SETTINGS, settings), seed, line.name)
    t0 = time.perf_counter()
    records: list[tuple[int, float, dict]] = []

    def record(step, params):
        seconds = time.perf_counter() - t0
        records.append((int(step), seconds, jax.tree.map(np.asarray, params)))
        print(f"    rejax step {int(step):>8,}  {seconds:7.1f} s", flush=True)
        if seconds > max_seconds:
            raise _TimeUp

    def eval_callback(algo, ts, rng):
        jax.debug.callback(record, ts.global_step, ts.actor_ts.params, ordered=True)
        return ()

    algo = make(settings, line.env, MAX_STEPS[line.name], line.eval_every, eval_callback)
    logging.getLogger("jax._src.debugging").setLevel(logging.CRITICAL)  # the time cap is not a failure
    try:
        jax.block_until_ready(jax.jit(algo.train)(jax.random.PRNGKey(seed)))
    except Exception as e:  # the time cap, raised in the callback, comes back wrapped by XLA
        if not records or records[-1][1] <= max_seconds:
            raise
        del e
    trace.total_seconds = records[-1][1] if records else time.perf_counter() - t0
    scorer = Scorer(line, seed, settings["hidden"])
    n_hidden = len(settings["hidden"])
    for step, seconds, params in records:  # scored afterwards: this time is not the run's
        p = actor_params(params, n_hidden)
        ret = scorer.score(p)
        mle = scorer.mle(p) if line.mle_at_most is not None else None
        trace.points.append((step, seconds, ret, mle))
        print(f"    rejax step {step:>8,}  {seconds:7.1f} s  return {ret:6.1f}", flush=True)
        if trace.hit is None and line.reached(ret, mle):
            trace.hit = (step, seconds)
            break
    return trace
