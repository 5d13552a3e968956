"""The normal matrix HᵀH of range-only positioning, over any array namespace ``xp``.

One implementation serves GDOP (``xp = jax.numpy``) and the trilateration that runs both in
the simulator and, with numpy alone, on the robot. This module imports numpy only.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

#: Squared distance (m²) below which a point counts as *at* an anchor.
AT_ANCHOR_M2 = 1e-20
#: det(HᵀH) below which the geometry counts as singular.
SINGULAR_DET = 1e-12


class NormalMatrix(NamedTuple):
    """HᵀH = [[sxx, sxy], [sxy, syy]] plus per-anchor unit vectors, distances (m) and inverse distances (1/m)."""

    sxx: Any
    sxy: Any
    syy: Any
    ux: tuple
    uy: tuple
    dist: tuple
    rinv: tuple
    at_anchor: Any


def normal_matrix(x, y, anchors, *, min_dist2: float = AT_ANCHOR_M2, xp: Any = np) -> NormalMatrix:
    """HᵀH for tag coordinates ``x``, ``y`` (any equal shapes, metres); ``xp``: ``numpy`` or
    ``jax.numpy``.

    Works component-wise (one array per coordinate), which is how the hot paths keep
    their data laid out. Squared distances are clamped at ``min_dist2`` so the result
    and its gradient stay finite; ``at_anchor`` marks where the clamp was hit.
    """
    sxx = sxy = syy = 0.0
    ux, uy, dist, rinvs = [], [], [], []
    at_anchor = xp.zeros(xp.broadcast_shapes(xp.shape(x), xp.shape(y)), bool)
    for i in range(anchors.shape[0]):
        dx = x - anchors[i, 0]
        dy = y - anchors[i, 1]
        s = dx * dx + dy * dy
        hit = s < min_dist2
        at_anchor = at_anchor | hit
        s = xp.where(hit, min_dist2, s)
        dist_i = xp.sqrt(s)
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
