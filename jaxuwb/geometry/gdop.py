"""Geometric dilution of precision (Levanon) for range-only 2-D positioning (design §3).

The rows of H are the unit vectors u_i = (p − a_i)/‖p − a_i‖ and
GDOP(p) = sqrt(trace((HᵀH)⁻¹)). For N anchors in 2-D, GDOP ≥ 2/√N.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxuwb import _checks
from jaxuwb.geometry import anchors as _anchors
from jaxuwb.geometry.normal import SINGULAR_DET, normal_matrix


@jax.jit
def _gdop(p: jax.Array, anchors: jax.Array) -> jax.Array:
    m = normal_matrix(p[..., 0], p[..., 1], anchors, xp=jnp)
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
