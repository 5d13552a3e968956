"""Threefry-2x32 random bits as plain, unrolled ``jnp`` integer ops.

Bit-identical to ``jax.random.bits(key, (n,))`` for a raw threefry key (uint32 ``(2,)``,
as ``jax.random.PRNGKey`` makes and Brax passes), tested against it. Why a second lowering
of the same hash: on XLA:CPU jax lowers threefry as a rolled ``fori_loop``, and every
``jax.random`` call then compiles to a loop of its own. The
environment draws a few bits per env per step, so unrolled — 20 rounds of add, rotate and
xor that XLA fuses into one kernel — it compiles in a fraction of that time and runs as
fast (docs/benchmarks.md).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))
_PARITY = np.uint32(0x1BD11BDA)


def _rotl(v: jax.Array, r: int) -> jax.Array:
    return (v << np.uint32(r)) | (v >> np.uint32(32 - r))


def threefry2x32(key: jax.Array, x0: jax.Array, x1: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The Threefry-2x32 block function (20 rounds) of counters ``(x0, x1)`` under ``key``."""
    k0, k1 = key[0], key[1]
    ks = (k0, k1, k0 ^ k1 ^ _PARITY)
    x0, x1 = x0 + ks[0], x1 + ks[1]
    for i in range(5):
        for r in _ROTATIONS[i % 2]:
            x0 = x0 + x1
            x1 = _rotl(x1, r) ^ x0
        x0 = x0 + ks[(i + 1) % 3]
        x1 = x1 + ks[(i + 2) % 3] + np.uint32(i + 1)
    return x0, x1


def bits(key: jax.Array, n: int) -> jax.Array:
    """``n`` random uint32 words, equal to ``jax.random.bits(key, (n,))`` (n < 2**32)."""
    key = jnp.asarray(key)
    if key.shape != (2,) or key.dtype != jnp.uint32:
        raise ValueError(f"bits needs a raw threefry key (uint32 of shape (2,)), got {key.dtype}{list(key.shape)}")
    b0, b1 = threefry2x32(key, jnp.zeros((n,), jnp.uint32), jnp.arange(n, dtype=jnp.uint32))
    return b0 ^ b1
