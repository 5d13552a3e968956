"""Geometric dilution of precision (Levanon) for range-only 2-D positioning (design §3).

The rows of H are the unit vectors u_i = (p − a_i)/‖p − a_i‖ and
GDOP(p) = sqrt(trace((HᵀH)⁻¹)). For N anchors in 2-D, GDOP ≥ 2/√N.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxuwb import _checks
from jaxuwb.geometry import anchors as _anchors

#: Squared distance (m²) below which a point counts as *at* an anchor.
AT_ANCHOR_M2 = 1e-20
#: det(HᵀH) below which the geometry counts as singular.
SINGULAR_DET = 1e-12


class NormalMatrix(NamedTuple):
    """HᵀH = [[sxx, sxy], [sxy, syy]] plus per-anchor unit vectors, distances (m) and inverse distances (1/m)."""

    sxx: jax.Array
    sxy: jax.Array
    syy: jax.Array
    ux: tuple[jax.Array, ...]
    uy: tuple[jax.Array, ...]
    dist: tuple[jax.Array, ...]
    rinv: tuple[jax.Array, ...]
    at_anchor: jax.Array


def normal_matrix(x: jax.Array, y: jax.Array, anchors: jax.Array, *, min_dist2: float = AT_ANCHOR_M2) -> NormalMatrix:
    """HᵀH for tag coordinates ``x``, ``y`` (any equal shapes, metres).

    Works component-wise (one array per coordinate), which is how the hot paths keep
    their data laid out. Squared distances are clamped at ``min_dist2`` so the result
    and its gradient stay finite; ``at_anchor`` marks where the clamp was hit.
    """
    sxx = sxy = syy = 0.0
    ux, uy, dist, rinvs = [], [], [], []
    at_anchor = jnp.zeros(jnp.broadcast_shapes(jnp.shape(x), jnp.shape(y)), bool)
    for i in range(anchors.shape[0]):
        dx = x - anchors[i, 0]
        dy = y - anchors[i, 1]
        s = dx * dx + dy * dy
        hit = s < min_dist2
        at_anchor = at_anchor | hit
        s = jnp.where(hit, min_dist2, s)
        dist_i = jnp.sqrt(s)
        rinv = 1.0 / dist_i
        ex, ey = dx * rinv, dy * rinv
        ux.append(ex)
        uy.append(ey)
        dist.append(dist_i)
        rinvs.append(rinv)
        sxx = sxx + ex * ex
        sxy = sxy + ex * ey
        syy = syy + ey * ey
    return NormalMatrix(sxx, sxy, syy, tuple(ux), tuple(uy), tuple(dist), tuple(rinvs), at_anchor)


@jax.jit
def _gdop(p: jax.Array, anchors: jax.Array) -> jax.Array:
    m = normal_matrix(p[..., 0], p[..., 1], anchors)
    det = m.sxx * m.syy - m.sxy * m.sxy
    bad = m.at_anchor | (det < SINGULAR_DET)
    value = jnp.sqrt((m.sxx + m.syy) / jnp.where(bad, 1.0, det))
    return jnp.where(bad, jnp.inf, value)


def gdop(p, anchors) -> jax.Array:
    """GDOP at tag positions ``p`` of shape ``(..., 2)`` (metres) → shape ``(...)``.

    Dimensionless. +inf at an anchor or where HᵀH is singular, never NaN; gradients
    are finite everywhere else. Jittable and vmappable; broadcasts over leading axes.

    >>> import jaxuwb as ju
    >>> float(ju.gdop([0.85, 0.0], ju.anchors.IS))  # doctest: +ELLIPSIS
    3.0...
    """
    return _gdop(_checks.point_array(p), _anchors.checked(anchors))
