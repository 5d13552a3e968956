"""Where the AnchorBot's own body blocks an anchor's line of sight to the tag, over any array
namespace ``xp``: the simulator draws body-shadowing NLOS with it (``jax.numpy``), and a
tracking filter — which knows its robot's body, never the truth — asks it of its estimate.
This module imports numpy only."""

from __future__ import annotations

from typing import Any

import numpy as np

#: How far inside the footprint's outline the body that shadows a range begins (m).
SHADOW_MARGIN = 0.03


def line_of_sight_blocked(p, anchors, footprint: tuple[float, float], margin: float = SHADOW_MARGIN, xp: Any = np):
    """True where the segment anchor i → tag ``p`` (B, metres; ``p`` (..., N, 2) or (..., 2))
    passes through the AnchorBot's body: its ``footprint`` (length, width m, centred on B's
    origin) shrunk by ``margin`` on every side, so a line that only grazes the outline (an anchor
    mounted on the edge looking past a corner) is not blocked. Slab test on the axis-aligned box."""
    lo = -np.asarray(footprint, np.float32) / 2 + margin
    hi = -lo
    d = p - anchors  # (..., N, 2)
    safe = xp.where(xp.abs(d) > 1e-9, d, 1e-9)
    t1, t2 = (lo - anchors) / safe, (hi - anchors) / safe
    inside = (anchors >= lo) & (anchors <= hi)
    tmin = xp.where(xp.abs(d) > 1e-9, xp.minimum(t1, t2), xp.where(inside, -np.inf, np.inf))
    tmax = xp.where(xp.abs(d) > 1e-9, xp.maximum(t1, t2), xp.where(inside, np.inf, -np.inf))
    enter = xp.maximum(xp.max(tmin, axis=-1), 0.0)
    leave = xp.minimum(xp.min(tmax, axis=-1), 1.0)
    return enter < leave


#: Width (m) of the smooth shadow indicator's transition: :func:`shadow_weight` is 0.5 where the
#: line of sight just touches the body and 0.88 / 0.12 two widths inside / outside.
SHADOW_WIDTH = 0.005


def penetration_depth(p, anchors, footprint: tuple[float, float], margin: float = SHADOW_MARGIN, xp: Any = np):
    """How deep the segment anchor i → tag ``p`` (B, metres; shapes as in
    :func:`line_of_sight_blocked`) reaches into the AnchorBot's body (the same box): the largest,
    over the segment, of the distance inside the box, m; negative (how far it passes outside)
    where the line of sight is clear. Positive exactly where :func:`line_of_sight_blocked` is
    True (up to ties on the box's edge), and continuous in the anchors and the tag, so a layout
    optimiser can differentiate it.

    Along the segment q(t) = a + t (p − a), t ∈ [0, 1], the depth inside the box is the smallest
    of four linear functions of t (one per side), a concave function whose largest value lies at
    an end of the segment or where two of the four cross; all eight candidates are evaluated."""
    half = np.asarray(footprint, np.float32) / 2 - margin
    d = p - anchors  # (..., N, 2)
    anchors = xp.broadcast_to(anchors, d.shape)
    # side k's depth c_k + m_k t: (hx − x, hx + x, hy − y, hy + y)
    c = xp.stack(
        [half[0] - anchors[..., 0], half[0] + anchors[..., 0], half[1] - anchors[..., 1], half[1] + anchors[..., 1]],
        axis=-1,
    )
    m = xp.stack([-d[..., 0], d[..., 0], -d[..., 1], d[..., 1]], axis=-1)
    i, j = np.triu_indices(4, 1)
    dm = m[..., j] - m[..., i]
    cross = (c[..., i] - c[..., j]) / xp.where(xp.abs(dm) > 1e-12, dm, 1.0)
    t = xp.concatenate([xp.zeros_like(c[..., :1]), xp.ones_like(c[..., :1]), xp.clip(cross, 0.0, 1.0)], axis=-1)
    depth = xp.min(c[..., None, :] + m[..., None, :] * t[..., :, None], axis=-1)
    return xp.max(depth, axis=-1)


def shadow_weight(
    p, anchors, footprint: tuple[float, float], margin: float = SHADOW_MARGIN, width: float = SHADOW_WIDTH, xp: Any = np
):
    """A smooth stand-in for :func:`line_of_sight_blocked`, in [0, 1]: the logistic of
    :func:`penetration_depth` / ``width`` (m). It tends to the hard test as ``width`` → 0 and
    has a gradient in the anchor positions, which the hard test has not (a layout optimiser's
    body shadowing, :mod:`jaxuwb.estimation.layout_objectives`)."""
    z = penetration_depth(p, anchors, footprint, margin, xp) / width
    return 0.5 * (1.0 + xp.tanh(0.5 * z))
