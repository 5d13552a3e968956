"""Anchor layouts on the AnchorBot, in its body frame B (x forward, y left), metres.

Named layouts (each an ``(N, 2)`` float array):

========  ====  ==============================================================
name      N     description
========  ====  ==============================================================
``IS``    3     isosceles, the source method's layout (design §2)
``EQ``    3     equilateral, side 0.35 m, centroid at origin, vertex backwards
``RT``    3     right triangle: two front corners and the rear-left corner of
                the 0.28 m × 0.35 m footprint (an asymmetric mounting)
``SQ``    4     one anchor on each corner of the 0.28 m × 0.35 m footprint
========  ====  ==============================================================

``layout(points)`` validates any other layout of N ≥ 3 anchors.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from jaxuwb import _checks

if TYPE_CHECKING:
    import jax

#: The paper's AnchorBot footprint (length along x, width along y), metres, centred on B's
#: origin: the box whose corners carry ``RT`` and ``SQ`` (a robot file may give its own).
FOOTPRINT = (0.28, 0.35)

#: Relative tolerance for collinearity, scaled by the layout's size.
COLLINEAR_RTOL = 1e-6
#: The closest two anchors may sit (m): two UWB modules are never nearer than this, and a layout
#: whose anchors are has no geometry to fix a tag by (its GDOP is astronomical).
MIN_ANCHOR_GAP = 1e-3


def layout(points, *, name: str = "layout") -> np.ndarray:
    """Validate an anchor layout and return it as a read-only ``(N, 2)`` float64 array.

    Args:
      points: ``(N, 2)`` anchor positions in metres, 3 ≤ N ≤ :data:`jaxuwb._checks.MAX_ANCHORS`.
      name: used in error messages.

    Raises:
      ValueError: wrong shape, fewer than 3 or more than ``MAX_ANCHORS`` anchors (what one robot
        carries; every cost in the library grows with N), non-finite values, duplicate
        anchors or two closer than :data:`MIN_ANCHOR_GAP`, or all anchors on one line (no 2-D
        fix is possible).
    """
    try:
        a = np.array(points, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name}: anchors must be (x, y) numbers in metres, got {points!r:.80}") from None
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{name}: anchors must have shape (N, 2), got {a.shape}")
    n = a.shape[0]
    if n < 3:
        raise ValueError(f"{name}: need at least 3 anchors for a 2-D fix, got {n}")
    if n > _checks.MAX_ANCHORS:
        raise ValueError(f"{name}: at most {_checks.MAX_ANCHORS} anchors (what one robot carries), got {n}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: anchor positions must be finite, got {a.tolist()}")
    gaps = np.linalg.norm(a[:, None, :] - a[None, :, :], axis=-1)
    size = float(gaps.max())
    i, j = np.triu_indices(n, 1)
    if np.any(gaps[i, j] <= COLLINEAR_RTOL * max(size, 1e-12)):
        raise ValueError(f"{name}: duplicate anchors in {a.tolist()}")
    if np.any(gaps[i, j] < MIN_ANCHOR_GAP):
        raise ValueError(
            f"{name}: anchors {a.tolist()} lie closer than {1000 * MIN_ANCHOR_GAP:g} mm apart (no two modules do)"
        )
    centred = a - a.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if sv[1] <= COLLINEAR_RTOL * size * np.sqrt(n):
        raise ValueError(f"{name}: anchors {a.tolist()} are collinear; no 2-D fix is possible")
    a.setflags(write=False)
    return a


def checked(anchors, dtype=None) -> jax.Array:
    """An ``(N, 2)`` anchor layout as a jax array (float32 by default): the shape is checked
    always, the values (:func:`layout`'s checks) when concrete, since a traced value cannot
    raise. jax loads here, not at import, so a numpy-only robot can read layouts."""
    import jax
    import jax.numpy as jnp

    shape = np.shape(anchors)
    if len(shape) != 2 or shape[1] != 2 or not 3 <= shape[0] <= _checks.MAX_ANCHORS:
        raise ValueError(f"anchors must have shape (N, 2) with 3 <= N <= {_checks.MAX_ANCHORS}, got {shape}")
    if not isinstance(anchors, jax.core.Tracer):
        layout(np.asarray(anchors))
    return jnp.asarray(anchors, jnp.float32 if dtype is None else dtype)


def nondegenerate(anchors) -> jax.Array:
    """Traceable twin of :func:`layout`'s checks: True where ``anchors`` (N, 2) are finite,
    distinct and not collinear (a 2-D fix exists). For use inside ``jit``, where
    :func:`layout` cannot raise; same tolerances."""
    import jax.numpy as jnp

    a = jnp.asarray(anchors)
    n = a.shape[0]
    gaps = jnp.linalg.norm(a[:, None, :] - a[None, :, :], axis=-1)
    size = jnp.max(gaps)
    i, j = np.triu_indices(n, 1)
    sv = jnp.linalg.svd(a - a.mean(axis=0), compute_uv=False)
    tol = COLLINEAR_RTOL * jnp.maximum(size, 1e-12)
    return jnp.all(jnp.isfinite(a)) & jnp.all(gaps[i, j] > tol) & (sv[1] > tol * np.sqrt(n))


_H = 0.35 * np.sqrt(3.0) / 2.0

IS = layout([(0.14, 0.175), (0.14, -0.175), (-0.14, 0.0)], name="IS")
EQ = layout([(_H / 3, 0.175), (_H / 3, -0.175), (-2 * _H / 3, 0.0)], name="EQ")
RT = layout([(0.14, 0.175), (0.14, -0.175), (-0.14, 0.175)], name="RT")
SQ = layout([(0.14, 0.175), (0.14, -0.175), (-0.14, -0.175), (-0.14, 0.175)], name="SQ")

#: Every named layout, by name.
LAYOUTS: dict[str, np.ndarray] = {"IS": IS, "EQ": EQ, "RT": RT, "SQ": SQ}


def canonical_name(name: str) -> str:
    """A layout name in its canonical case (``"is"`` → ``"IS"``); ``ValueError`` listing the valid names otherwise."""
    if isinstance(name, str) and name.upper() in LAYOUTS:
        return name.upper()
    raise ValueError(f"unknown anchor layout {name!r}; valid: {sorted(LAYOUTS)} (any case)")


def get(name: str) -> np.ndarray:
    """Return the named layout (any case); ``ValueError`` listing the valid names otherwise."""
    return LAYOUTS[canonical_name(name)]
