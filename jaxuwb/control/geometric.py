"""GEO: a non-learned active baseline (not in the paper).

It answers the reviewer's question — does the learned policy beat a simple controller? —
using only what the policy sees, the last H range triplets:

1. estimate: the NLLS fix of each of the last ``smooth`` readings, averaged (a 1 s moving
   average at the defaults; the readings' frames differ by the robot's motion over that
   window, which is small at these speeds);
2. control: drive the estimate to a target p* in front, on the x axis, with a proportional
   unicycle law: γ = atan2(ŷ − y*, x̂), v = k_v·(x̂ − x*)·max(cos γ, 0),
   ω = k_ω·γ, clipped to the same limits as the policy (the action is normalised by v_max
   and ω_max). The cos γ gate turns the robot in place before it drives when the tag is
   behind, instead of reversing into it.

The target is tuned as carefully as the learned policy's objective, and by the same rule
(:func:`tune_target`, never looking at the evaluation scenarios): the closest point in
front that GEO holds while keeping the tag ``margin`` clear of the collision disk over
episodes of the *training* TagBot distribution.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb.estimation.nlls import nlls
from jaxuwb.sim.config import ALIGNED_HOLD_DISTANCE, EnvConfig


@dataclasses.dataclass(frozen=True)
class GeoConfig:
    """target (m, in B): where to hold the tag; k_v (1/s), k_w (1/s): gains; smooth: readings averaged."""

    target: tuple[float, float]
    k_v: float = 1.5
    k_w: float = 2.5
    smooth: int = 10


#: The target distance :func:`tune_target` chose for IS with the defaults (m): the same rule
#: and the same number as the ``aligned`` reward's minimum, so one constant serves both
#: (tests/test_objective.py re-runs the rule).
TUNED_TARGET_X = ALIGNED_HOLD_DISTANCE
#: Candidate target distances for :func:`tune_target`, metres in front.
TARGETS = tuple(round(0.40 + 0.05 * i, 2) for i in range(10))


def default_params(env: EnvConfig) -> GeoConfig:
    """Hold the tag at the tuned target distance, straight ahead."""
    return GeoConfig((TUNED_TARGET_X, 0.0), smooth=env.history)


class TargetTrial(NamedTuple):
    """One candidate of :func:`tune_target`: target x (m), MLE (cm), closest approach (m) and
    fraction of steps in collision over the tuning episodes."""

    x: float
    mle_cm: float
    closest_m: float
    collision_fraction: float


def tune_target(
    env: EnvConfig, targets: tuple[float, ...] = TARGETS, n_episodes: int = 256, seed: int = 123, margin: float = 0.05
) -> tuple[float, list[TargetTrial]]:
    """The closest target x (m) whose closest approach over ``n_episodes`` episodes of
    ``env.motion`` (the training TagBot) stays ≥ ``env.d_m + margin``, and every trial.

    Each episode draws its own motion and noise (``env``'s model); episodes do not end on
    collision. The evaluation scenarios are not used.
    """
    from jaxuwb.assessment import evaluation  # evaluation imports this module

    env = dataclasses.replace(env, terminate_on_collision=False)
    motion_keys, noise_keys = jnp.split(jax.random.split(jax.random.PRNGKey(seed), 2 * n_episodes), 2)
    motions = jax.vmap(env.motion.sample)(motion_keys)
    trials = []
    for x in sorted(targets):
        ctrl = evaluation.Controller(f"GEO@{x}", env, make_act(env, GeoConfig((x, 0.0), smooth=env.history)), None)
        r = evaluation.rollout_batch(ctrl, motions, noise_keys)
        dist = np.linalg.norm(np.asarray(r.tag), axis=-1)
        trials.append(
            TargetTrial(
                float(x),
                100 * float(np.asarray(r.error).mean()),
                float(dist.min()),
                float(np.asarray(r.collision).mean()),
            )
        )
    ok = [t.x for t in trials if t.closest_m >= env.d_m + margin]
    if not ok:
        raise ValueError(f"no target in {targets} keeps the tag {margin} m clear of the collision disk")
    return ok[0], trials


def make_act(env: EnvConfig, params: GeoConfig):
    """``act(_, actor_obs) → action`` for :class:`jaxuwb.assessment.evaluation.Controller`."""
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
