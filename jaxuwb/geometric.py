"""GEO: a non-learned active baseline (not in the paper).

It answers the reviewer's question — does the learned policy beat a simple controller? —
using only what the policy sees, the last H range triplets:

1. estimate: the NLLS fix of each of the last ``smooth`` readings, averaged (a 1 s moving
   average at the defaults; the readings' frames differ by the robot's motion over that
   window, which is small at these speeds);
2. control: drive the estimate to the loss minimum p* of SPEC §4 (in front, on the x axis)
   with a proportional unicycle law: γ = atan2(ŷ − y*, x̂), v = k_v·(x̂ − x*)·max(cos γ, 0),
   ω = k_ω·γ, clipped to the same limits as the policy (the action is normalised by v_max
   and ω_max). The cos γ gate turns the robot in place before it drives when the tag is
   behind, instead of reversing into it.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb.dynamics import EnvConfig
from jaxuwb.nlls import nlls


@dataclasses.dataclass(frozen=True)
class GeoParams:
    """target (m, in B): where to hold the tag; k_v (1/s), k_w (1/s): gains; smooth: readings averaged."""

    target: tuple[float, float]
    k_v: float = 1.5
    k_w: float = 2.5
    smooth: int = 10


def default_params(env: EnvConfig) -> GeoParams:
    """Hold the tag at the layout's loss minimum."""
    x, y = env.loss_bounds().argmin
    return GeoParams((float(x), float(y)), smooth=env.history)


def make_act(env: EnvConfig, params: GeoParams):
    """``act(_, actor_obs) → action`` for :class:`jaxuwb.evaluation.Controller`."""
    anchors = jnp.asarray(env.anchor_array, jnp.float32)
    n = anchors.shape[0]
    k = min(params.smooth, env.history)
    target = np.asarray(params.target, np.float32)

    def act(_, obs: jax.Array) -> jax.Array:
        ranges = obs.reshape(obs.shape[:-1] + (env.history, n))[..., :k, :]
        est = nlls(ranges, anchors).position.mean(axis=-2)
        bearing = jnp.arctan2(est[..., 1] - target[1], est[..., 0])
        # drive only while roughly facing the tag: turn in place first when it is behind
        v = params.k_v * (est[..., 0] - target[0]) * jnp.maximum(jnp.cos(bearing), 0.0)
        w = params.k_w * bearing
        return jnp.clip(jnp.stack([v / env.v_max, w / env.omega_max], -1), -1.0, 1.0)

    return act
