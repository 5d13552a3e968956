"""NLLS trilateration (design §5) over an array namespace ``xp``: one implementation for the
simulator (``jax.numpy``, in :mod:`~jaxuwb.estimation.nlls`) and the robot (``numpy``, in
:mod:`jaxuwb.deploy.inference`). This module imports numpy only.

Minimise Σ_i (‖p − a_i‖ − d_i)²: the closed-form linear least-squares start (each anchor's
squared-range equation minus the first one's), then a fixed number of damped Newton steps —
the Gauss–Newton matrix HᵀH plus the second-order term Σ r_i ∇²‖p − a_i‖ where that sum is
positive definite, plain damped Gauss–Newton where it is not. Plain Gauss–Newton converges
only linearly when the residual is not zero (three ranges, two unknowns) and the small array
makes the far field ill-conditioned; the second-order step fixes both (the NLLS tests measure
it against scipy). The step count is fixed, so the solver has no data-dependent loop.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from jaxuwb.geometry.normal import SINGULAR_DET, normal_matrix

#: Gauss–Newton steps after the linear initialisation.
DEFAULT_ITERATIONS = 8
#: Levenberg–Marquardt damping λ added to HᵀH (dimensionless: H has unit rows).
DEFAULT_DAMPING = 1e-4
#: A solve counts as converged when its last step is shorter than this (metres).
STEP_TOL = 1e-4
#: Squared-distance clamp (m²) that keeps the Jacobian finite at an anchor.
MIN_DIST2 = 1e-12

#: loop(n, body, carry) → carry: ``carry = body(k, carry)`` for k = 0 … n − 1 (``fori_loop``'s signature)
Loop = Callable[[int, Callable[[int, Any], Any], Any], Any]


def python_loop(n: int, body, carry):
    """The plain loop (numpy): the step counts are small and fixed, the arrays are whole batches.
    JAX passes a ``fori_loop`` of the same signature instead."""
    for k in range(n):
        carry = body(k, carry)
    return carry


def linear_init_weights(anchors, xp: Any = np):
    """``(W, c)`` with the linear-LS initial estimate p₀ = c + W·d² (W: (2, N), c: (2,)).

    From ‖p − a_i‖² − ‖p − a_0‖² = d_i² − d_0²:  2(a_i − a_0)ᵀp = ‖a_i‖² − ‖a_0‖² + d_0² − d_i².
    """
    a = xp.asarray(anchors)
    m = xp.linalg.pinv(2.0 * (a[1:] - a[0]))  # (2, N-1)
    c = m @ (xp.sum(a[1:] ** 2, -1) - xp.sum(a[0] ** 2))
    w = xp.concatenate([m.sum(1, keepdims=True), -m], axis=1)
    return w, c


def newton_step(x, y, d: tuple, anchors, damping: float, xp: Any = np):
    """The damped Newton step ``(sx, sy, det)`` at (x, y) for ranges ``d`` (one array per anchor)."""
    m = normal_matrix(x, y, anchors, min_dist2=MIN_DIST2, xp=xp)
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
    sxx = xp.where(pd, nxx, m.sxx) + damping
    sxy = xp.where(pd, nxy, m.sxy)
    syy = xp.where(pd, nyy, m.syy) + damping
    det = sxx * syy - sxy * sxy
    inv = 1.0 / det
    return (syy * gx - sxy * gy) * inv, (sxx * gy - sxy * gx) * inv, det


def solve_components(
    d: tuple,
    anchors,
    iterations: int = DEFAULT_ITERATIONS,
    damping: float = DEFAULT_DAMPING,
    *,
    xp: Any = np,
    loop: Loop = python_loop,
):
    """The solver on one array per anchor (structure of arrays): ``d[i]`` are ranges (m) to anchor i.

    Returns ``(x, y, converged)``. Ranges must already be valid (finite, ≥ 0). ``loop`` runs the
    Newton steps (JAX passes a fused ``fori_loop``); ``converged`` is judged by the step the
    solver would take next, from the final estimate.
    """
    w, c = linear_init_weights(anchors, xp)
    d2 = [di * di for di in d]
    x = c[0] + sum(w[0, i] * d2[i] for i in range(len(d)))
    y = c[1] + sum(w[1, i] * d2[i] for i in range(len(d)))

    def step(_, xy):
        sx, sy, _ = newton_step(*xy, d, anchors, damping, xp)
        return xy[0] - sx, xy[1] - sy

    x, y = loop(iterations, step, (x, y))
    sx, sy, det = newton_step(x, y, d, anchors, damping, xp)
    step2 = sx * sx + sy * sy
    ok = xp.isfinite(x) & xp.isfinite(y) & (step2 <= STEP_TOL**2) & (det > SINGULAR_DET)
    return x, y, ok
