"""``jaxuwb.geometry.shadow``: the body's line-of-sight test, its depth and its smooth weight."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

import jaxuwb as ju
from jaxuwb.geometry import shadow

IS = np.asarray(ju.anchors.IS, np.float64)
BODY = (0.28, 0.35)


def test_the_body_shadows_the_anchors_on_its_far_side():
    behind = np.array([-0.6, 0.0])
    blocked = shadow.line_of_sight_blocked(np.broadcast_to(behind, IS.shape), IS, BODY)
    assert blocked.tolist() == [True, True, False]  # the two front anchors look through the body
    ahead = np.array([1.5, 0.0])
    assert shadow.line_of_sight_blocked(np.broadcast_to(ahead, IS.shape), IS, BODY).tolist() == [False, False, True]
    beside = np.array([0.0, 1.5])  # the left-front anchor, on the tag's side, sees it
    assert not shadow.line_of_sight_blocked(np.broadcast_to(beside, IS.shape), IS, BODY)[0]


def test_numpy_and_jax_agree_and_the_weight_follows_the_depth():
    rng = np.random.default_rng(0)
    p = rng.uniform(-2.0, 2.0, (256, 1, 2)) + np.zeros((1, 3, 2))
    p = p[np.all(np.abs(p[:, 0]) > 0.25, axis=-1)]  # tags outside the body
    hard = shadow.line_of_sight_blocked(p, IS, BODY)
    hard_j = shadow.line_of_sight_blocked(jnp.asarray(p, jnp.float32), jnp.asarray(IS, jnp.float32), BODY, xp=jnp)
    assert (np.asarray(hard_j) == hard).mean() > 0.99  # float32 at the edge may differ
    depth = shadow.penetration_depth(p, IS, BODY)
    assert np.all(depth[hard] > 0) and np.all(depth[~hard] <= 1e-9)
    w = np.asarray(shadow.shadow_weight(jnp.asarray(p, jnp.float32), jnp.asarray(IS, jnp.float32), BODY, xp=jnp))
    assert np.all((w >= 0) & (w <= 1)) and np.mean(w[hard] > 0.5) > 0.95 and np.mean(w[~hard] < 0.5) > 0.95
    g = jax.grad(lambda q: jnp.sum(shadow.shadow_weight(q, jnp.asarray(IS, jnp.float32), BODY, xp=jnp)))(
        jnp.asarray(p, jnp.float32)
    )
    assert np.all(np.isfinite(np.asarray(g)))
