"""Batched NLLS trilateration (design §5): minimise Σ_i (‖p − a_i‖ − d_i)².

Closed-form linear least-squares initialisation (each anchor's squared-range equation
minus the first one's), then a fixed number of damped Newton steps on the NLLS cost: the
Gauss–Newton matrix HᵀH plus the second-order term Σ r_i ∇²‖p − a_i‖ where that sum is
positive definite, plain (damped) Gauss–Newton where it is not. Plain Gauss–Newton
converges only linearly when the residual is not zero (three ranges, two unknowns) and
the small array makes the far field ill-conditioned: at 3 m it needed > 12 steps where
the second-order step needs 8 (measured against scipy, see tests/test_nlls.py).
The iteration count is fixed, so the solver is jittable and vmappable and has no
data-dependent loop.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks
from jaxuwb.geometry import anchors as _anchors
from jaxuwb.geometry.gdop import SINGULAR_DET, normal_matrix

#: Gauss–Newton steps after the linear initialisation.
DEFAULT_ITERATIONS = 8
#: Levenberg–Marquardt damping λ added to HᵀH (dimensionless: H has unit rows).
DEFAULT_DAMPING = 1e-4
#: A solve counts as converged when its last step is shorter than this (metres).
STEP_TOL = 1e-4
#: Squared-distance clamp (m²) that keeps the Jacobian finite at an anchor.
_MIN_DIST2 = 1e-12


class NLLSResult(NamedTuple):
    """``position`` (..., 2) in metres; ``converged`` (...) bool.

    ``converged`` is False where the ranges were invalid (negative or non-finite; they
    are then replaced by 0 so the estimate stays finite), the geometry was singular, or
    the last Gauss–Newton step was still longer than ``STEP_TOL``.
    """

    position: jax.Array
    converged: jax.Array


def linear_init_weights(anchors: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(W, c)`` with the linear-LS initial estimate p₀ = c + W·d² (W: (2, N), c: (2,)).

    From ‖p − a_i‖² − ‖p − a_0‖² = d_i² − d_0²:  2(a_i − a_0)ᵀp = ‖a_i‖² − ‖a_0‖² + d_0² − d_i².
    """
    a = jnp.asarray(anchors)
    m = jnp.linalg.pinv(2.0 * (a[1:] - a[0]))  # (2, N-1)
    c = m @ (jnp.sum(a[1:] ** 2, -1) - jnp.sum(a[0] ** 2))
    w = jnp.concatenate([m.sum(1, keepdims=True), -m], axis=1)
    return w, c


def solve_components(
    d: tuple[jax.Array, ...],
    anchors: jax.Array,
    iterations: int = DEFAULT_ITERATIONS,
    damping: float = DEFAULT_DAMPING,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """The solver on one array per anchor (structure of arrays): ``d[i]`` are ranges to anchor i.

    Returns ``(x, y, converged)``. Ranges must already be valid (finite, ≥ 0). This is the
    hot path shared by :func:`nlls` and the Monte-Carlo. Layout matters for speed on XLA:CPU
    (measured in benchmarks/gdop_mc.py): one array per coordinate, and the estimate carried
    through the ``fori_loop`` as a single complex array, so each Newton step is one fused
    kernel instead of separate x and y kernels that each recompute the whole step (3× faster).
    ``converged`` is judged by the step the solver would take next, from the final estimate.
    """
    w, c = linear_init_weights(anchors)
    d2 = [di * di for di in d]
    x = c[0] + sum(w[0, i] * d2[i] for i in range(len(d)))
    y = c[1] + sum(w[1, i] * d2[i] for i in range(len(d)))

    def newton_step(x, y):
        m = normal_matrix(x, y, anchors, min_dist2=_MIN_DIST2)
        gx = gy = 0.0
        hxx = hxy = hyy = 0.0
        for ux, uy, dist, rinv, di in zip(m.ux, m.uy, m.dist, m.rinv, d):
            r = dist - di
            gx = gx + ux * r
            gy = gy + uy * r
            # second-order term r·∇²‖p − a‖ = (r/‖p − a‖)·(I − uuᵀ)
            q = r * rinv
            hxx = hxx + q * uy * uy
            hxy = hxy - q * ux * uy
            hyy = hyy + q * ux * ux
        nxx, nxy, nyy = m.sxx + hxx, m.sxy + hxy, m.syy + hyy
        pd = (nxx > 0) & (nxx * nyy - nxy * nxy > SINGULAR_DET)
        sxx = jnp.where(pd, nxx, m.sxx) + damping
        sxy = jnp.where(pd, nxy, m.sxy)
        syy = jnp.where(pd, nyy, m.syy) + damping
        det = sxx * syy - sxy * sxy
        inv = 1.0 / det
        return (syy * gx - sxy * gy) * inv, (sxx * gy - sxy * gx) * inv, det

    def body(_, z):
        # (x, y) travel as one complex array so XLA emits one fused kernel per step
        x, y = jnp.real(z), jnp.imag(z)
        sx, sy, _ = newton_step(x, y)
        return jax.lax.complex(x - sx, y - sy)

    z = jax.lax.fori_loop(0, iterations, body, jax.lax.complex(x, y))
    x, y = jnp.real(z), jnp.imag(z)
    sx, sy, det = newton_step(x, y)
    step2 = sx * sx + sy * sy
    ok = jnp.isfinite(x) & jnp.isfinite(y) & (step2 <= STEP_TOL**2) & (det > SINGULAR_DET)
    return x, y, ok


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
