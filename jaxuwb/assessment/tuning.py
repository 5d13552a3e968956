"""Tuning rules that never look at the evaluation scenarios (design §8, §9).

:func:`tune_target` picks GEO's hold distance on episodes of the *training* TagBot
distribution: the closest target in front whose closest approach stays a margin clear of the
collision disk. The ``aligned`` reward's minimum is chosen by the same rule. :func:`tune_filter`
picks the tracking filter's one tuning per ranging kind on training-distribution tracks too, and
:func:`tune_gain` GEO's turn gain for that filter, and :func:`tune_safety` the safety layer on
the same kind of episodes under the hardest drive train it is measured with.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks
from jaxuwb.assessment.rollouts import Rollout, holding, rollout_batch, sensing
from jaxuwb.control import geometric
from jaxuwb.control.methods import controller
from jaxuwb.estimation.estimators import Sensing
from jaxuwb.estimation.tracking import Tracker, runner
from jaxuwb.sim.config import EnvConfig
from jaxuwb.sim.scenarios import ROBUST_MOTION, TrainingMotion


class TargetTrial(NamedTuple):
    """One candidate of :func:`tune_target`: target x (m), MLE (cm), closest approach (m) and
    fraction of steps in collision over the tuning episodes."""

    x: float
    mle_cm: float
    closest_m: float
    collision_fraction: float


def _training_episodes(env: EnvConfig, n_episodes: int, seed: int):
    """``env`` with episodes that do not end on collision, ``n_episodes`` motions of its training
    TagBot and their noise keys: the episodes GEO's tuning rules run on."""
    env = dataclasses.replace(env, terminate_on_collision=False)
    motion_keys, noise_keys = jnp.split(jax.random.split(jax.random.PRNGKey(_checks.seed(seed)), 2 * n_episodes), 2)
    return env, jax.vmap(env.motion.sample)(motion_keys), noise_keys


def tune_target(
    env: EnvConfig,
    targets: tuple[float, ...] = geometric.TARGETS,
    n_episodes: int = 256,
    seed: int = 123,
    margin: float = 0.05,
    variant: str = "",
) -> tuple[float, list[TargetTrial]]:
    """The closest target x (m) whose closest approach over ``n_episodes`` episodes of
    ``env.motion`` (the training TagBot) stays ≥ ``env.d_m + margin``, and every trial, for GEO's
    ``variant`` (:data:`~jaxuwb.control.geometric.VARIANTS`).

    Each episode draws its own motion and noise (``env``'s model); episodes do not end on
    collision. The evaluation scenarios are not used.
    """

    env, motions, noise_keys = _training_episodes(env, n_episodes, seed)
    base = geometric.default_params(env, variant)
    trials = []
    for x in sorted(targets):
        ctrl = geometric.controller(env, dataclasses.replace(base, target=(x, 0.0)), name=f"GEO@{x}")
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


class GainTrial(NamedTuple):
    """One candidate of :func:`tune_gain` or :func:`tune_weave`: turn gain k_ω (1/s), filtered MLE
    (cm), spread of the tag's bearing (°) and fraction of steps in collision over the tuning
    episodes, and the hold target x (m)."""

    k_w: float
    mle_cm: float
    bearing_sd_deg: float
    collision_fraction: float
    target_x: float = geometric.TUNED_TARGET_X


def tune_weave(
    env: EnvConfig,
    gains: tuple[float, ...] = geometric.WEAVE_GAINS,
    targets: tuple[float, ...] = geometric.WEAVE_TARGETS,
    n_episodes: int = 256,
    seed: int = 123,
) -> tuple[tuple[float, float], list[GainTrial]]:
    """GEO's turn gain and hold target for the tracking filter: of every (k_ω, x) in ``gains`` ×
    ``targets``, the pair with the lowest filtered MLE over ``n_episodes`` episodes of the training
    TagBot under ``env``'s ranging, among those that collide no more often than GEO's own (its
    default gain at its tuned target, always a candidate); and every trial. Every candidate runs on
    the same episodes through the same compiled program (GEO's numbers are its controller's traced
    params), and the evaluation scenarios are not used."""
    env, motions, noise_keys = _training_episodes(env, n_episodes, seed)
    base = geometric.default_params(env)
    pairs = [(geometric.GeoConfig.k_w, base.target[0])]
    pairs += [(float(k), float(x)) for x in sorted(targets) for k in sorted(gains) if (k, x) != pairs[0]]
    trials = []
    for k_w, x in pairs:
        ctrl = geometric.controller(env, dataclasses.replace(base, k_w=k_w, target=(x, 0.0)), name=f"GEO@{k_w},{x}")
        r = rollout_batch(ctrl, motions, noise_keys, estimator="ekf")
        _, spread = holding(r.tag, env.t_s, 0.0)
        collision = float(np.asarray(r.collision).mean())
        trials.append(GainTrial(k_w, 100 * float(np.asarray(r.error).mean()), spread, collision, x))
    ok = [t for t in trials if t.collision_fraction <= trials[0].collision_fraction]
    best = min(ok, key=lambda t: t.mle_cm)
    return (best.k_w, best.target_x), sorted(trials, key=lambda t: (t.target_x, t.k_w))


def tune_gain(
    env: EnvConfig,
    gains: tuple[float, ...] = geometric.GAINS,
    n_episodes: int = 256,
    seed: int = 123,
) -> tuple[float, list[GainTrial]]:
    """GEO's turn gain for the tracking filter (``GEO-<layout>-tracking``): :func:`tune_weave`'s
    rule over ``gains`` at GEO's tuned target alone; the gain and every trial."""
    (k_w, _), trials = tune_weave(env, tuple(gains), (geometric.default_params(env).target[0],), n_episodes, seed)
    return k_w, trials


#: The controllers whose tracks the filter is tuned on: a static robot, the geometric baseline and
#: the robust policy — the filter serves every method, so it is tuned on all three kinds of motion.
FILTER_TUNING_METHODS = ("SUL-IS", "GEO-IS", "AUL-IS-robust")


class FilterTrial(NamedTuple):
    """One candidate of :func:`tune_filter`: its tuning, the MLE (cm) per tuning controller and
    their mean, and the mean position NEES (χ²(2) for a consistent filter)."""

    tracker: Tracker
    mle_cm: tuple[float, ...]
    mean_mle_cm: float
    nees: float


def tuning_motions(n_episodes: int, seed: int):
    """``n_episodes`` training-distribution TagBot motions — half the default training TagBot's,
    half the robust preset's — and a noise key for each."""
    motion_keys, noise_keys = jnp.split(jax.random.split(jax.random.PRNGKey(_checks.seed(seed)), 2 * n_episodes), 2)
    half = n_episodes // 2
    motions = jax.tree.map(
        lambda a, b: jnp.concatenate([a, b]),
        jax.vmap(TrainingMotion().sample)(motion_keys[:half]),
        jax.vmap(ROBUST_MOTION.sample)(motion_keys[half:]),
    )
    return motions, noise_keys


def filter_tracks(
    noise: str, n_episodes: int = 256, seed: int = 321, methods: tuple[str, ...] = FILTER_TUNING_METHODS
) -> list[tuple[Rollout, Sensing, np.ndarray, float]]:
    """Tracks to tune the filter on: ``n_episodes`` training-distribution episodes (half the
    default training TagBot, half the robust preset's) under each of ``methods`` (default
    :data:`FILTER_TUNING_METHODS`), ranging model ``noise``; the evaluation scenarios are not used."""
    motions, noise_keys = tuning_motions(n_episodes, seed)
    out = []
    for method in methods:
        ctrl = controller(method, noise)
        r = rollout_batch(ctrl, motions, noise_keys)
        out.append((r, sensing(ctrl.env), ctrl.env.anchor_array, ctrl.env.t_s))
    return out


def score_filter(tracker: Tracker, tracks) -> FilterTrial:
    """The filter ``tracker`` over the tuning tracks: MLE per controller and the mean position NEES."""
    mle, nees = [], []
    for r, sens, anchors, t_s in tracks:
        track = r.track(t_s)
        run = runner.run(track, anchors, tracker, sens)
        err = np.asarray(run.mean[..., :2]) - np.asarray(r.tag)
        mle.append(100 * float(np.linalg.norm(err, axis=-1).mean()))
        p = np.asarray(run.cov[..., :2, :2], np.float64)
        nees.append(float(np.einsum("...i,...ij,...j", err, np.linalg.inv(p), err).mean()))
    return FilterTrial(tracker, tuple(mle), float(np.mean(mle)), float(np.mean(nees)))


def tune_filter(candidates: list[Tracker], tracks) -> tuple[Tracker, list[FilterTrial]]:
    """The rule: the candidate with the lowest mean MLE over the tuning tracks (one tuning for
    every cell; ties go to the earlier candidate), and every trial."""
    if not candidates:
        raise ValueError("tune_filter needs at least one candidate")
    trials = [score_filter(c, tracks) for c in candidates]
    return min(trials, key=lambda t: t.mean_mle_cm).tracker, trials
