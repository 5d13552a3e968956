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
