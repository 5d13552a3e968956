"""Batched NLLS trilateration in JAX (design §5): the per-step estimator, jittable and vmappable.

The algorithm is :mod:`jaxuwb.estimation.trilateration` (written once over an array namespace,
so the robot's numpy path runs the same arithmetic); this module validates the input, runs it
on device and registers it as the estimator ``"nlls"``.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks
from jaxuwb.estimation import estimators, trilateration
from jaxuwb.estimation.trilateration import DEFAULT_DAMPING, DEFAULT_ITERATIONS
from jaxuwb.geometry import anchors as _anchors


class NLLSResult(NamedTuple):
    """``position`` (..., 2) in metres; ``converged`` (...) bool.

    ``converged`` is False where the ranges were invalid (negative or non-finite; they
    are then replaced by 0 so the estimate stays finite), the geometry was singular, or
    the last Gauss–Newton step was still longer than ``STEP_TOL``.
    """

    position: jax.Array
    converged: jax.Array


def _fused_loop(iterations: int, step, xy):
    """The Newton steps as one ``fori_loop`` whose carry ``(x, y)`` travels as a single complex
    array: on XLA:CPU each step is then one fused kernel instead of separate x and y kernels that
    each recompute the whole step (benchmarks/gdop_mc.py measures it)."""

    def body(k, z):
        return jax.lax.complex(*step(k, (jnp.real(z), jnp.imag(z))))

    z = jax.lax.fori_loop(0, iterations, body, jax.lax.complex(*xy))
    return jnp.real(z), jnp.imag(z)


def solve_components(
    d: tuple[jax.Array, ...],
    anchors: jax.Array,
    iterations: int = DEFAULT_ITERATIONS,
    damping: float = DEFAULT_DAMPING,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """:func:`jaxuwb.estimation.trilateration.solve_components` in JAX: the hot path shared by
    :func:`nlls` and the Monte-Carlo. Returns ``(x, y, converged)``."""
    return trilateration.solve_components(d, anchors, iterations, damping, xp=jnp, loop=_fused_loop)


@functools.partial(jax.jit, static_argnames=("iterations",))
def _nlls(ranges: jax.Array, anchors: jax.Array, iterations: int, damping: float) -> NLLSResult:
    valid = jnp.all(jnp.isfinite(ranges) & (ranges >= 0), axis=-1)
    clean = jnp.where(jnp.isfinite(ranges), jnp.maximum(ranges, 0.0), 0.0)
    d = tuple(clean[..., i] for i in range(anchors.shape[0]))
    x, y, ok = solve_components(d, anchors, iterations, damping)
    finite = jnp.isfinite(x) & jnp.isfinite(y)
    position = jnp.stack([jnp.where(finite, x, 0.0), jnp.where(finite, y, 0.0)], axis=-1)
    return NLLSResult(position, ok & valid & _anchors.nondegenerate(anchors))


def nlls(
    ranges,
    anchors,
    *,
    iterations: int = DEFAULT_ITERATIONS,
    damping: float = DEFAULT_DAMPING,
) -> NLLSResult:
    """Estimate tag positions from ranges of shape ``(..., N)`` (metres) to the N anchors.

    Returns :class:`NLLSResult` with ``position`` ``(..., 2)`` metres and ``converged``.
    Concrete invalid ranges (negative, NaN, inf) raise ``ValueError``; inside ``jit`` they
    give a finite estimate with ``converged=False``. Never returns NaN.
    """
    a = _anchors.checked(anchors)
    shape = np.shape(ranges)
    if len(shape) < 1 or shape[-1] != a.shape[0]:
        raise ValueError(f"ranges must have shape (..., {a.shape[0]}) for {a.shape[0]} anchors, got {shape}")
    iterations = _checks.integer("iterations", iterations, minimum=1)
    damping = _checks.number("damping", damping, minimum=0.0)
    if _checks.is_concrete(ranges):
        r = np.asarray(ranges, np.float64)
        if not np.all(np.isfinite(r)):
            raise ValueError("ranges contain NaN or inf")
        if np.any(r < 0):
            raise ValueError(f"ranges must be >= 0 m, got min {r.min():.4g}")
        if r.size and r.max() > _checks.MAX_COORDINATE:
            raise ValueError(
                f"ranges beyond {_checks.MAX_COORDINATE:g} m overflow float32 geometry, got max {r.max():.4g}"
            )
    return _nlls(jnp.asarray(ranges, jnp.result_type(float)), a, int(iterations), float(damping))


def _per_step(track: estimators.Track, anchors: jax.Array, sensing: estimators.Sensing) -> estimators.Estimate:
    """The paper's estimator: each step's fix from that step's ranges alone (a dropped range holds
    its last valid value, as the robot's range history does; odometry unused)."""
    del sensing
    est = nlls(track.ranges, anchors)
    return estimators.Estimate(est.position, est.converged)


estimators.register("nlls", _per_step)
