"""Tuning rules that never look at the evaluation scenarios (design §8, §9).

:func:`tune_target` picks GEO's hold distance on episodes of the *training* TagBot
distribution: the closest target in front whose closest approach stays a margin clear of the
collision disk. The ``aligned`` reward's minimum is chosen by the same rule.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb.assessment.evaluation import rollout_batch
from jaxuwb.control import geometric
from jaxuwb.control.geometric import GeoConfig
from jaxuwb.sim.config import EnvConfig


class TargetTrial(NamedTuple):
    """One candidate of :func:`tune_target`: target x (m), MLE (cm), closest approach (m) and
    fraction of steps in collision over the tuning episodes."""

    x: float
    mle_cm: float
    closest_m: float
    collision_fraction: float


def tune_target(
    env: EnvConfig,
    targets: tuple[float, ...] = geometric.TARGETS,
    n_episodes: int = 256,
    seed: int = 123,
    margin: float = 0.05,
) -> tuple[float, list[TargetTrial]]:
    """The closest target x (m) whose closest approach over ``n_episodes`` episodes of
    ``env.motion`` (the training TagBot) stays ≥ ``env.d_m + margin``, and every trial.

    Each episode draws its own motion and noise (``env``'s model); episodes do not end on
    collision. The evaluation scenarios are not used.
    """

    env = dataclasses.replace(env, terminate_on_collision=False)
    motion_keys, noise_keys = jnp.split(jax.random.split(jax.random.PRNGKey(seed), 2 * n_episodes), 2)
    motions = jax.vmap(env.motion.sample)(motion_keys)
    trials = []
    for x in sorted(targets):
        ctrl = geometric.controller(env, GeoConfig((x, 0.0), smooth=env.history), name=f"GEO@{x}")
        r = rollout_batch(ctrl, motions, noise_keys)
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
