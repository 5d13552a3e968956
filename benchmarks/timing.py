"""Timing shared by the benchmarks."""

from __future__ import annotations

import time

import jax
import numpy as np


def best_time(fn, *args, repeats: int = 3, warmup: bool = False) -> float:
    """Best wall-clock of ``repeats`` calls of ``fn(*args)``, each waited on (JAX is async)."""
    if warmup:
        jax.block_until_ready(fn(*args))
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t)
    return best
