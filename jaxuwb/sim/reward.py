"""The reward (design §7) and the collision test, for the tag's position in the body frame."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxuwb.geometry.loss import loss_value
from jaxuwb.sim.actuation import clean_action
from jaxuwb.sim.config import FILTER_ERROR_SCALE, SMOOTH_WIDTHS
from jaxuwb.sim.params import EnvParams, resolve


def safe_norm(x: jax.Array) -> jax.Array:
    """‖x‖ over the last axis with a finite gradient (0) at x = 0, where ``jnp.linalg.norm``'s is NaN."""
    sq = jnp.sum(x * x, axis=-1)
    pos = sq > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def effort(action: jax.Array) -> jax.Array:
    """r_u = ‖a‖ / (1 + ‖a‖) of the (cleaned) normalised action: the reward's effort term, in [0, 1)."""
    norm_a = safe_norm(clean_action(action))
    return norm_a / (1.0 + norm_a)


def score(x: jax.Array, power, smooth: bool = False) -> jax.Array:
    """r = max(0, 1 − x^power) of a normalised loss or error ``x`` (≥ 0); ``x`` can dip just below 0
    (ℓ_s between grid points), so it is clamped before the power. ``smooth``: x^p as
    (x + ε)^p − ε^p (ε = ``SMOOTH_WIDTHS.power``), whose slope at x = 0 is finite."""
    if smooth:
        eps = jnp.float32(SMOOTH_WIDTHS.power)
        x = jnp.maximum(x, 0.0)
        return jnp.maximum(0.0, 1.0 - jnp.where(power == 1.0, x, (x + eps) ** power - eps**power))
    return jnp.maximum(0.0, 1.0 - jnp.where(power == 1.0, x, jnp.maximum(x, 0.0) ** power))


def sigmoid(z: jax.Array) -> jax.Array:
    """The logistic 1 / (1 + e^−z), as ½(1 + tanh(z/2)): no overflow at any z."""
    return 0.5 * (1.0 + jnp.tanh(0.5 * z))


def in_collision(tag: jax.Array, params) -> jax.Array:
    """True where the tag (in B, metres) is inside the collision distance ``params.d_m``."""
    return jnp.linalg.norm(tag, axis=-1) < params.d_m


def reward(
    tag: jax.Array, action: jax.Array, config, params: EnvParams | None = None, estimate: jax.Array | None = None
) -> tuple[jax.Array, jax.Array]:
    """design §7 reward and the collision flag for tag position ``tag`` in B and ``action``;
    ``estimate``: the onboard filter's position (m, in B), which ``config.objective`` other than
    ``"geometry"`` scores (:data:`~jaxuwb.sim.config.OBJECTIVES`)."""
    p = resolve(config, params)
    r_u = effort(action)
    ell = loss_value(tag, jnp.asarray(config.anchor_array, jnp.float32), p.loss)
    ell_s = (ell - p.ell_min) / (p.ell_max - p.ell_min)
    smooth = bool(getattr(config, "smooth", False))
    r_l = score(ell_s, p.reward_power, smooth)
    if config.objective != "geometry":
        if estimate is None:
            raise ValueError(f"objective {config.objective!r} needs the onboard filter's estimate")
        r_f = score(safe_norm(estimate - tag) / FILTER_ERROR_SCALE, p.reward_power, smooth)
        r_l = r_f if config.objective == "filter" else 0.5 * (r_l + r_f)
    collision = in_collision(tag, p)
    if smooth:  # EnvConfig.smooth: the cone and the collision step as sigmoids (SMOOTH_WIDTHS)
        w = SMOOTH_WIDTHS
        front = sigmoid((jnp.pi / 4 - jnp.abs(jnp.arctan2(tag[1], tag[0]))) / w.front)
        hit = sigmoid((p.d_m - safe_norm(tag)) / w.collision)
        r = (1.0 - hit) * (front * r_l - p.k_u * r_u) - hit * p.k_c
        return r, collision
    in_front = (tag[0] > 0) & (jnp.abs(jnp.arctan2(tag[1], tag[0])) < jnp.pi / 4)
    r = jnp.where(collision, -p.k_c, jnp.where(in_front, r_l, 0.0) - p.k_u * r_u)
    return r, collision
