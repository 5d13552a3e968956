"""Several processes — hosts, or processes on one host — as one JAX program (``jax.distributed``).

After :func:`initialize` in every process, ``jax.devices()`` lists every process's devices;
a program whose inputs are sharded over them (``jax.make_array_from_callback``) runs each
shard where it lives, and :func:`gather` hands every process the whole result. jaxuwb's sharded
work (:func:`jaxuwb.estimation.montecarlo.monte_carlo_gdop`'s map,
:func:`jaxuwb.learning.seeds.train_seeds`'s seeds) uses ``jax.devices()``, so it spreads over
every host without a change. On CPU the processes' collectives go through gloo.

Launch (one command per process; the same on a cluster, with the first host's address):

    python -m experiments.train --seeds 0 1 2 3 --coordinator HOST:PORT --num-processes 2 --process-id 0
    python -m experiments.train --seeds 0 1 2 3 --coordinator HOST:PORT --num-processes 2 --process-id 1

This module imports no other jaxuwb module (plumbing).
"""

from __future__ import annotations

from typing import Any

import numpy as np


class _LazyJax:
    """``jax``, imported on first use: a command that imports this module but never runs several
    processes (``jaxuwb realtime``, which runs on a robot without JAX) imports no JAX."""

    def __getattr__(self, name: str) -> Any:
        import jax as _jax

        return getattr(_jax, name)


jax = _LazyJax()


def initialize(coordinator: str, num_processes: int, process_id: int) -> None:
    """Join ``num_processes`` processes into one JAX runtime; call it first in each, before any
    other JAX work. ``coordinator``: ``host:port`` of process 0 (every process passes the same).
    ``ValueError`` for a malformed address or ids; JAX's own error if the coordinator is unreachable."""
    host, sep, port = str(coordinator).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"coordinator must be host:port (a port in 1..65535), got {coordinator!r}")
    if isinstance(num_processes, bool) or not isinstance(num_processes, int) or num_processes < 1:
        raise ValueError(f"num_processes must be an integer >= 1, got {num_processes!r}")
    if isinstance(process_id, bool) or not isinstance(process_id, int) or not 0 <= process_id < num_processes:
        raise ValueError(f"process_id must be an integer in [0, {num_processes}), got {process_id!r}")
    if num_processes == 1:
        return
    # XLA:CPU has no cross-process collectives of its own; gloo is jax's CPU implementation
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator, num_processes=num_processes, process_id=process_id)


def count() -> int:
    """How many processes make up this JAX runtime (1 unless :func:`initialize` joined several)."""
    return jax.process_count()


def index() -> int:
    """This process's index (0 for the main process, which writes shared outputs)."""
    return jax.process_index()


def is_main() -> bool:
    """Whether this is process 0."""
    return jax.process_index() == 0


def gather(tree: Any) -> Any:
    """Every leaf of ``tree`` (global arrays, sharded over any processes' devices) whole, as numpy, in every process."""
    if jax.process_count() == 1:
        return jax.tree_util.tree_map(np.asarray, jax.device_get(tree))
    from jax.experimental import multihost_utils

    return jax.tree_util.tree_map(np.asarray, multihost_utils.process_allgather(tree, tiled=True))


def stack(rows: np.ndarray) -> np.ndarray:
    """``rows`` (the same shape in every process) of every process, stacked: ``(count(), *rows.shape)``."""
    rows = np.asarray(rows)
    if jax.process_count() == 1:
        return rows[None]
    from jax.experimental import multihost_utils

    return np.asarray(multihost_utils.process_allgather(rows, tiled=False))


def barrier(name: str) -> None:
    """Wait until every process reaches the barrier ``name``."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)
