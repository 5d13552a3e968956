"""Argument checks shared by the public functions.

Shapes are checked always (they are static under ``jit``); values only when the
argument is concrete, since a traced value cannot raise.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import anchors as _anchors


def is_concrete(x) -> bool:
    """True when ``x`` holds actual values (not a tracer inside ``jit``/``vmap``)."""
    return not isinstance(x, jax.core.Tracer)


def anchor_array(anchors, dtype=jnp.float32) -> jax.Array:
    """Check an ``(N, 2)`` anchor layout; validate its values when concrete."""
    shape = np.shape(anchors)
    if len(shape) != 2 or shape[1] != 2 or shape[0] < 3:
        raise ValueError(f"anchors must have shape (N >= 3, 2), got {shape}")
    if is_concrete(anchors):
        _anchors.layout(np.asarray(anchors))
    return jnp.asarray(anchors, dtype)


def point_array(p, name: str = "p") -> jax.Array:
    """Check a ``(..., 2)`` array of positions in metres; reject non-finite concrete values."""
    shape = np.shape(p)
    if len(shape) < 1 or shape[-1] != 2:
        raise ValueError(f"{name} must have shape (..., 2) (x, y in metres), got {shape}")
    if is_concrete(p) and not np.all(np.isfinite(np.asarray(p))):
        raise ValueError(f"{name} contains NaN or inf")
    return jnp.asarray(p, jnp.result_type(float))
