"""Several seeds of Brax SAC in one vmapped program: :func:`train_seeds`.

Brax's ``sac.train`` trains one seed: its state lives in a Python loop, replicated over the
local devices it splits the envs across. Here the same learner — Brax's networks, losses,
gradient updates, replay queue, acting and evaluation unroll, composed in the order
``brax.training.agents.sac.train`` (brax 0.14.2) composes them, with the same random keys — is
written as pure functions of one seed's state and ``jax.vmap``-ed over a seed axis. Each epoch
is then one program for all seeds, and the seed axis is sharded over every device JAX sees
(``jax.devices()``: the local ones, or every process's after ``jax.distributed.initialize``),
so seeds train side by side on one CPU's cores, on several accelerators, or across hosts,
without communicating.

Determinism: a seed's policy here is the policy :func:`jaxuwb.learning.training.train` gives
that seed, to float32 rounding (XLA may fuse the batched program differently; the test holds
the two to 1e-4 after a short run, and training then amplifies such differences as any change
of machine does). On one machine and device count, a seed's result does not depend on which
other seeds share the program (tested bit for bit).

The replay queue's insert and sample positions are the same for every seed (every seed inserts
the same number of transitions per step), so they stay outside the vmap: the queue's
``lax.cond`` on a full buffer stays a branch rather than a select that would roll the whole
buffer every step.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import Any, Callable, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from jaxuwb.learning._quiet import import_brax

import_brax()

from brax.envs.wrappers.training import EvalWrapper  # noqa: E402
from brax.training import acting, gradients, replay_buffers  # noqa: E402
from brax.training import types as brax_types  # noqa: E402
from brax.training.acme import running_statistics, specs  # noqa: E402
from brax.training.agents.sac import losses as sac_losses  # noqa: E402
from brax.training.agents.sac import networks as sac_networks  # noqa: E402
from brax.training.agents.sac import train as sac  # noqa: E402

from jaxuwb.learning.env import UWBEnv, wrap_for_training  # noqa: E402
from jaxuwb.learning.presets import TrainConfig  # noqa: E402
from jaxuwb.learning.resume import SACState, _named  # noqa: E402
from jaxuwb.learning.training import TrainResult  # noqa: E402

#: the mesh axis the seeds are sharded along
AXIS = "seeds"


@dataclasses.dataclass(frozen=True)
class _Learner:
    """Brax SAC's pieces for one config, as ``sac.train`` builds them (one device)."""

    config: TrainConfig

    def __post_init__(self):
        c = self.config
        env = wrap_for_training(UWBEnv(c.env), episode_length=c.env.episode_steps, action_repeat=1)
        eval_env = EvalWrapper(wrap_for_training(UWBEnv(c.env), episode_length=c.env.episode_steps, action_repeat=1))
        net = c.network_factory()(
            observation_size=env.observation_size,
            action_size=env.action_size,
            preprocess_observations_fn=lambda x, y: x,
        )
        obs, act = jnp.zeros((env.observation_size,)), jnp.zeros((env.action_size,))
        dummy = brax_types.Transition(
            observation=obs,
            action=act,
            reward=0.0,
            discount=0.0,
            next_observation=obs,
            extras={"state_extras": {"truncation": 0.0}, "policy_extras": {}},
        )
        buffer = replay_buffers.UniformSamplingQueue(
            max_replay_size=c.max_replay_size,
            dummy_data_sample=dummy,
            sample_batch_size=c.batch_size * c.grad_updates_per_step,
        )
        alpha_loss, critic_loss, actor_loss = sac_losses.make_losses(
            sac_network=net, reward_scaling=c.reward_scaling, discounting=c.discounting, action_size=env.action_size
        )
        # the optimisers Brax SAC builds, from its own optax (jaxuwb uses flax and optax only through brax)
        adam = sac.optax.adam
        alpha_opt, policy_opt, q_opt = (
            adam(learning_rate=3e-4),
            adam(learning_rate=c.learning_rate),
            adam(learning_rate=c.learning_rate),
        )
        parts = dict(
            env=env,
            eval_env=eval_env,
            net=net,
            make_policy=sac_networks.make_inference_fn(net),
            buffer=buffer,
            opts=(alpha_opt, policy_opt, q_opt),
            alpha_update=gradients.gradient_update_fn(alpha_loss, alpha_opt, pmap_axis_name=None),
            critic_update=gradients.gradient_update_fn(critic_loss, q_opt, pmap_axis_name=None),
            actor_update=gradients.gradient_update_fn(actor_loss, policy_opt, pmap_axis_name=None),
        )
        for k, v in parts.items():
            object.__setattr__(self, k, v)

    # --- one seed's functions, as in brax/training/agents/sac/train.py -------------------------

    def init(self, seed_key: jax.Array):
        """``sac.train``'s set-up for ``PRNGKey(seed)``: learner, envs, queue and the loop's keys."""
        rng, _ = jax.random.split(seed_key)  # the second key would seed a domain randomisation
        global_key, local_key = jax.random.split(rng)
        local_key = jax.random.fold_in(local_key, 0)  # Brax folds in the process index; a seed is one process's
        key_policy, key_q = jax.random.split(global_key)
        alpha_opt, policy_opt, q_opt = self.opts
        log_alpha = jnp.asarray(0.0, dtype=jnp.float32)
        policy_params = self.net.policy_network.init(key_policy)
        q_params = self.net.q_network.init(key_q)
        ts = sac.TrainingState(
            policy_optimizer_state=policy_opt.init(policy_params),
            policy_params=policy_params,
            q_optimizer_state=q_opt.init(q_params),
            q_params=q_params,
            target_q_params=q_params,
            gradient_steps=brax_types.UInt64(hi=0, lo=0),
            env_steps=brax_types.UInt64(hi=0, lo=0),
            alpha_optimizer_state=alpha_opt.init(log_alpha),
            alpha_params=log_alpha,
            normalizer_params=running_statistics.init_state(
                specs.Array((self.env.observation_size,), jnp.dtype("float32"))
            ),
        )
        local_key, rb_key, env_key, eval_key = jax.random.split(local_key, 4)
        env_state = self.env.reset(jax.random.split(env_key, self.config.num_envs))
        buffer_state = self.buffer.init(jax.random.split(rb_key, 1)[0])
        prefill_key, local_key = jax.random.split(local_key)
        return ts, env_state, buffer_state, jax.random.split(prefill_key, 1)[0], local_key, eval_key

    def _sgd_step(self, carry, transitions):
        ts, key = carry
        tau = self.config.tau
        key, key_alpha, key_critic, key_actor = jax.random.split(key, 4)
        alpha_loss, alpha_params, alpha_opt_state = self.alpha_update(
            ts.alpha_params,
            ts.policy_params,
            ts.normalizer_params,
            transitions,
            key_alpha,
            optimizer_state=ts.alpha_optimizer_state,
        )
        alpha = jnp.exp(ts.alpha_params)
        critic_loss, q_params, q_opt_state = self.critic_update(
            ts.q_params,
            ts.policy_params,
            ts.normalizer_params,
            ts.target_q_params,
            alpha,
            transitions,
            key_critic,
            optimizer_state=ts.q_optimizer_state,
        )
        actor_loss, policy_params, policy_opt_state = self.actor_update(
            ts.policy_params,
            ts.normalizer_params,
            ts.q_params,
            alpha,
            transitions,
            key_actor,
            optimizer_state=ts.policy_optimizer_state,
        )
        target = jax.tree_util.tree_map(lambda x, y: x * (1 - tau) + y * tau, ts.target_q_params, q_params)
        metrics = {
            "critic_loss": critic_loss,
            "actor_loss": actor_loss,
            "alpha_loss": alpha_loss,
            "alpha": jnp.exp(alpha_params),
        }
        ts = sac.TrainingState(
            policy_optimizer_state=policy_opt_state,
            policy_params=policy_params,
            q_optimizer_state=q_opt_state,
            q_params=q_params,
            target_q_params=target,
            gradient_steps=ts.gradient_steps + 1,
            env_steps=ts.env_steps,
            alpha_optimizer_state=alpha_opt_state,
            alpha_params=alpha_params,
            normalizer_params=ts.normalizer_params,
        )
        return (ts, key), metrics

    def _experience(self, ts, env_state, buffer_state, key):
        policy = self.make_policy((ts.normalizer_params, ts.policy_params))
        env_state, transitions = acting.actor_step(self.env, env_state, policy, key, extra_fields=("truncation",))
        normalizer = running_statistics.update(ts.normalizer_params, transitions.observation, pmap_axis_name=None)
        buffer_state = self.buffer.insert(buffer_state, transitions)
        ts = ts.replace(normalizer_params=normalizer, env_steps=ts.env_steps + self.config.num_envs)
        return ts, env_state, buffer_state

    def prefill(self, ts, env_state, buffer_state, key):
        """Fill the queue with ``min_replay_size`` transitions of the initial policy."""

        def f(carry, _):
            ts, es, bs, k = carry
            k, new_key = jax.random.split(k)
            ts, es, bs = self._experience(ts, es, bs, k)
            return (ts, es, bs, new_key), ()

        n = -(-self.config.min_replay_size // self.config.num_envs)
        return jax.lax.scan(f, (ts, env_state, buffer_state, key), (), length=n)[0][:3]

    def epoch(self, ts, env_state, buffer_state, local_key, steps: int):
        """One training epoch (``steps`` env batches, each followed by its gradient updates)."""
        epoch_key, local_key = jax.random.split(local_key)
        g = self.config.grad_updates_per_step

        def training_step(ts, es, bs, key):
            experience_key, training_key = jax.random.split(key)
            ts, es, bs = self._experience(ts, es, bs, experience_key)
            bs, transitions = self.buffer.sample(bs)
            transitions = jax.tree_util.tree_map(lambda x: jnp.reshape(x, (g, -1) + x.shape[1:]), transitions)
            (ts, _), metrics = jax.lax.scan(self._sgd_step, (ts, training_key), transitions)
            metrics["buffer_current_size"] = self.buffer.size(bs)
            return ts, es, bs, metrics

        def f(carry, _):
            ts, es, bs, k = carry
            k, new_key = jax.random.split(k)
            ts, es, bs, metrics = training_step(ts, es, bs, k)
            return (ts, es, bs, new_key), metrics

        key = jax.random.split(epoch_key, 1)[0]
        (ts, env_state, buffer_state, _), metrics = jax.lax.scan(
            f, (ts, env_state, buffer_state, key), (), length=steps
        )
        return ts, env_state, buffer_state, local_key, jax.tree_util.tree_map(jnp.mean, metrics)

    def evaluate(self, normalizer, policy_params, eval_key):
        """Brax's ``Evaluator.run_evaluation`` for one seed: its next key and the eval metrics."""
        eval_key, unroll_key = jax.random.split(eval_key)
        c = self.config
        first = self.eval_env.reset(jax.random.split(unroll_key, c.num_eval_envs))
        policy = self.make_policy((normalizer, policy_params), deterministic=True)
        final, _ = acting.generate_unroll(self.eval_env, first, policy, unroll_key, unroll_length=c.env.episode_steps)
        return eval_key, final.info["eval_metrics"]


def _eval_metrics(m, seconds: float, steps_per_unroll: int, training: dict) -> dict:
    """One seed's evaluation metrics as Brax's ``Evaluator`` reports them (numpy ``m``)."""
    lengths = np.maximum(m.episode_steps, 1.0).astype(float)
    out = {}
    for fn, suffix in ((np.mean, ""), (np.std, "_std")):
        for name, value in m.episode_metrics.items():
            out[f"eval/episode_{name}{suffix}"] = fn(value / lengths if name.endswith("per_step") else value)
    out["eval/avg_episode_length"] = np.mean(m.episode_steps)
    out["eval/std_episode_length"] = np.std(m.episode_steps)
    out["eval/epoch_eval_time"] = seconds
    out["eval/sps"] = steps_per_unroll / max(seconds, 1e-9)
    return {**training, **out}


def _owned(x: jax.Array) -> dict[int, np.ndarray]:
    """Row index → this process's rows of a seed-sharded array (each row once)."""
    rows: dict[int, np.ndarray] = {}
    for shard in x.addressable_shards:
        start = shard.index[0].start or 0
        data = np.asarray(shard.data)
        for i in range(data.shape[0]):
            rows.setdefault(start + i, data[i])
    return rows


def _rows(tree: Any) -> dict[int, Any]:
    """Row index → that row of every leaf of a seed-sharded tree, for the rows this process holds."""
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    per_leaf = [_owned(leaf) for leaf in leaves]
    return {i: jax.tree_util.tree_unflatten(treedef, [p[i] for p in per_leaf]) for i in per_leaf[0]}


def _held_rows(padded: list[int], sharded: NamedSharding) -> dict[int, int]:
    """Row → seed for the rows of the seed axis that this process holds, each seed at its first row."""
    held = set()
    for device, index in sharded.devices_indices_map((len(padded),)).items():
        if device.process_index == jax.process_index():
            held.update(range(len(padded))[index[0]])
    first: dict[int, int] = {}
    for i, s in enumerate(padded):
        first.setdefault(s, i)
    return {i: s for s, i in first.items() if i in held}


def held_seeds(seeds: Sequence[int], mesh: Optional[Mesh] = None) -> list[int]:
    """The seeds of ``seeds`` whose results :func:`train_seeds` returns in this process (all of
    them with one process), in the order given."""
    mesh = mesh if mesh is not None else seed_mesh()
    seeds = [int(s) for s in seeds]
    padded = seeds + [seeds[-1]] * (-len(seeds) % mesh.devices.size)
    rows = _held_rows(padded, NamedSharding(mesh, PartitionSpec(AXIS)))
    return [s for s in seeds if s in rows.values()]


def seed_mesh(devices: Optional[Sequence[jax.Device]] = None) -> Mesh:
    """A one-axis mesh (``"seeds"``) over ``devices`` (default: every device of every process)."""
    return Mesh(np.array(list(devices if devices is not None else jax.devices())), (AXIS,))


def train_seeds(
    config: TrainConfig,
    seeds: Sequence[int],
    progress: Optional[Callable[[int, int, float, dict], None]] = None,
    checkpoint: Optional[Callable[[int, int, Any], None]] = None,
    on_state: Optional[Callable[[int, SACState], None]] = None,
    mesh: Optional[Mesh] = None,
) -> dict[int, TrainResult]:
    """Train ``config`` once per seed of ``seeds`` (``config.seed`` is ignored), all in one program.

    The callbacks are :func:`jaxuwb.learning.training.train`'s with the seed first:
    ``checkpoint(seed, step, policy_params)`` and ``on_state(seed, SACState)`` (learner only, no
    replay buffer) at each evaluation, then ``progress(seed, step, seconds, metrics)``. They are
    called, and results returned, for the seeds this process holds (all of them in a single
    process). The seed axis is padded to a multiple of the mesh's size with repeats of the last
    seed, whose results are dropped.
    """
    seeds = [int(s) for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds) or any(not 0 <= s < 2**32 for s in seeds):
        raise ValueError(f"seeds must be distinct integers in [0, 2**32), got {seeds}")
    if config.min_replay_size >= config.num_timesteps:
        raise ValueError("No training will happen because min_replay_size >= num_timesteps")
    mesh = mesh if mesh is not None else seed_mesh()
    n_dev = mesh.devices.size
    padded = seeds + [seeds[-1]] * (-len(seeds) % n_dev)
    sharded = NamedSharding(mesh, PartitionSpec(AXIS))
    learner = _Learner(config)
    c = config
    intervals = max(c.num_evals - 1, 1)
    prefill_env = -(-c.min_replay_size // c.num_envs) * c.num_envs
    steps = -(-(c.num_timesteps - prefill_env) // (intervals * c.num_envs))

    keys = np.stack([np.asarray(jax.random.PRNGKey(s)) for s in padded])
    seed_keys = jax.make_array_from_callback(keys.shape, sharded, lambda idx: keys[idx])

    def constrain(tree):
        return jax.tree_util.tree_map(lambda x: jax.lax.with_sharding_constraint(x, sharded), tree)

    # the queue's positions are shared by all seeds (see the module docstring): not vmapped
    buf_axes = replay_buffers.ReplayBufferState(data=0, insert_position=None, sample_position=None, key=0)

    @jax.jit
    def init(k):
        ts, es, bs, pk, lk, ek = jax.vmap(learner.init, out_axes=(0, 0, buf_axes, 0, 0, 0))(k)
        ts, es, bs = jax.vmap(learner.prefill, in_axes=(0, 0, buf_axes, 0), out_axes=(0, 0, buf_axes))(ts, es, bs, pk)
        return constrain((ts, es)), bs.replace(data=constrain(bs.data), key=constrain(bs.key)), constrain((lk, ek))

    @functools.partial(jax.jit, donate_argnums=(0, 1, 2, 3))
    def epoch(ts, es, bs, lk):
        out = jax.vmap(
            functools.partial(learner.epoch, steps=steps),
            in_axes=(0, 0, buf_axes, 0),
            out_axes=(0, 0, buf_axes, 0, 0),
        )(ts, es, bs, lk)
        ts, es, bs, lk, metrics = out
        return constrain(ts), constrain(es), bs.replace(data=constrain(bs.data), key=constrain(bs.key)), lk, metrics

    @jax.jit
    def evaluate(ts, ek):
        return jax.vmap(learner.evaluate)(ts.normalizer_params, ts.policy_params, ek)

    t0 = time.perf_counter()
    history: dict[int, list] = {s: [] for s in seeds}
    row_seed = _held_rows(padded, sharded)

    walltime = {"train": 0.0, "eval": 0.0}

    def report(ts, ek, step: int, epochs: int, training: dict):
        t = time.perf_counter()
        ek, m = evaluate(ts, ek)
        m = _rows(m)
        seconds = time.perf_counter() - t
        walltime["eval"] += seconds
        params = _rows((ts.normalizer_params, ts.policy_params))
        train_rows = _rows(training) if training else {}
        state_rows = _rows(ts) if on_state is not None and step > 0 else {}
        for i, seed in row_seed.items():
            if i not in m:
                continue
            tm = {f"training/{k}": float(v) for k, v in train_rows.get(i, {}).items()}
            if training:
                tm.update({"training/sps": c.num_envs * steps / max(walltime["last"], 1e-9)})
                tm["training/walltime"] = walltime["train"]
            metrics = _eval_metrics(m[i], seconds, c.env.episode_steps * c.num_eval_envs, tm)
            metrics["eval/walltime"] = walltime["eval"]
            scalar = {k: float(v) for k, v in metrics.items() if np.ndim(v) == 0}
            elapsed = time.perf_counter() - t0
            history[seed].append((step, elapsed, scalar))
            if step > 0 and on_state is not None:
                arrays = _named("ts", jax.tree_util.tree_map(lambda v: v[None], state_rows[i]))
                on_state(seed, SACState(step, epochs, arrays, 0))
            if checkpoint is not None:
                checkpoint(seed, step, params[i][1])
            if progress is not None:
                progress(seed, step, elapsed, scalar)
        return ek

    ts_es, bs, (lk, ek) = init(seed_keys)
    ts, es = ts_es
    if c.num_evals > 1:
        ek = report(ts, ek, 0, 0, {})
    step = prefill_env
    for done in range(1, intervals + 1):
        t = time.perf_counter()
        ts, es, bs, lk, metrics = epoch(ts, es, bs, lk)
        jax.block_until_ready(metrics)
        walltime["last"] = time.perf_counter() - t
        walltime["train"] += walltime["last"]
        step += steps * c.num_envs
        ek = report(ts, ek, step, done, metrics)
    params = _rows((ts.normalizer_params, ts.policy_params))
    seconds = time.perf_counter() - t0
    return {seed: TrainResult(params[i], history[seed], seconds) for i, seed in row_seed.items() if i in params}
