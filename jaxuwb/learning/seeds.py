"""Several seeds of Brax SAC in one vmapped program: :func:`train_seeds`.

Brax's ``sac.train`` trains one seed: its state lives in a Python loop, replicated over the
local devices it splits the envs across. Here the same learner
(:class:`jaxuwb.learning.learner.Learner`: Brax's pieces, composed as ``sac.train`` composes
them, with the same random keys) is ``jax.vmap``-ed over a seed axis. Each epoch is then one
program for all seeds, and the seed axis is sharded over every device JAX sees (``jax.devices()``:
the local ones, or every process's after :func:`jaxuwb.hosts.initialize`), so seeds train side
by side on one CPU's cores, on several accelerators, or across hosts, without communicating.

Determinism: a seed's run here is the run :func:`jaxuwb.learning.training.train` gives that
seed, to float32 rounding — the same first evaluation, the same parameters to 1e-4 after a short
epoch (tested) — but the batched program rounds differently (also with the number of seeds a
device holds), and SAC amplifies rounding as a change of machine does: after a full run the two
are the same distribution, not the same numbers. A rerun of the same seeds on the same machine
and devices is bit-identical (tested).

The replay queue's insert and sample positions are the same for every seed (every seed inserts
the same number of transitions per step), so they stay outside the vmap: the queue's
``lax.cond`` on a full buffer stays a branch rather than a select that would roll the whole
buffer every step.
"""

from __future__ import annotations

import functools
import time
from typing import Any, Callable, Optional, Sequence

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from jaxuwb import _checks
from jaxuwb.learning._quiet import import_brax

import_brax()

from brax.training import replay_buffers  # noqa: E402

from jaxuwb.learning.learner import Learner, eval_metrics  # noqa: E402
from jaxuwb.learning.presets import TrainConfig, epoch_steps, prefill_steps  # noqa: E402
from jaxuwb.learning.resume import SACState, _named  # noqa: E402
from jaxuwb.learning.training import TrainResult  # noqa: E402

#: the mesh axis the seeds are sharded along
AXIS = "seeds"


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


def _padded(seeds: Sequence[int], mesh: Mesh) -> tuple[list[int], list[int]]:
    """``seeds`` checked (distinct, each a valid seed), and padded to a multiple of the mesh's
    size with repeats of the last seed (whose duplicate rows are dropped)."""
    seeds = [_checks.seed(s, "seeds") for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct integers in [0, 2**32), got {seeds}")
    return seeds, seeds + [seeds[-1]] * (-len(seeds) % mesh.devices.size)


def held_seeds(seeds: Sequence[int], mesh: Optional[Mesh] = None) -> list[int]:
    """The seeds of ``seeds`` whose results :func:`train_seeds` returns in this process (all of
    them with one process), in the order given."""
    mesh = mesh if mesh is not None else seed_mesh()
    seeds, padded = _padded(seeds, mesh)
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
    mesh = mesh if mesh is not None else seed_mesh()
    seeds, padded = _padded(seeds, mesh)
    if config.min_replay_size >= config.num_timesteps:
        raise ValueError("No training will happen because min_replay_size >= num_timesteps")
    sharded = NamedSharding(mesh, PartitionSpec(AXIS))
    learner = Learner(config)
    c = config
    intervals = max(c.num_evals - 1, 1)
    steps = epoch_steps(c) // c.num_envs  # env batches per epoch, as Brax SAC rounds them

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
            metrics = eval_metrics(m[i], seconds, c.env.episode_steps * c.num_eval_envs, tm)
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
    step = prefill_steps(c)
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
