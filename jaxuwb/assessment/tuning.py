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
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks
from jaxuwb.assessment.evaluation import Rollout, controller, holding, rollout_batch, sensing
from jaxuwb.control import geometric, safety
from jaxuwb.control.safety import SafetyLayer
from jaxuwb.estimation.estimators import Sensing
from jaxuwb.estimation.tracking import Tracker, runner
from jaxuwb.sim.actuation import ACTUATIONS
from jaxuwb.sim.config import EnvConfig
from jaxuwb.sim.scenarios import ROBUST_MOTION, TrainingMotion, custom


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


def _tuning_motions(n_episodes: int, seed: int):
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
    motions, noise_keys = _tuning_motions(n_episodes, seed)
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


#: The controllers the safety layer is tuned on — the learned and the geometric kind of active
#: motion — and the drive train it is tuned under: the realistic one with twice its lag, the
#: hardest of those the safety table measures, under each ranging kind.
SAFETY_TUNING_METHODS = ("AUL-IS-drive", "AUL-IS-robust", "GEO-IS")
SAFETY_TUNING_ACTUATION = dataclasses.replace(ACTUATIONS["realistic"], lag=2 * ACTUATIONS["realistic"].lag)
#: training-distribution episodes per controller and candidate (and half as many fly-bys): with 256
#: every candidate of a light layer had no collision, while the safety table's runs collide about
#: once in a thousand; four times as many give the rule a chance to see such runs
SAFETY_TUNING_EPISODES = 1024


def flyby_motions(n_episodes: int, seed: int, duration: float = 30.0):
    """``n_episodes`` random fly-bys — the hazard a safety layer exists for, which the training
    TagBot's slow sinusoids seldom pose: the tag crosses the robot's start on a straight line at a
    uniform bearing, passing it at an offset uniform in ±0.5 m, at 0.1–0.4 m/s, from 1.5–2.5 m
    away; none of them is an evaluation motion. Returns the stacked motions."""
    rng = np.random.default_rng(_checks.seed(seed))
    out = []
    for _ in range(n_episodes):
        psi, offset = rng.uniform(-np.pi, np.pi), rng.uniform(-0.5, 0.5)
        speed, lead = rng.uniform(0.1, 0.4), rng.uniform(1.5, 2.5)
        heading, normal = np.array([np.cos(psi), np.sin(psi)]), np.array([-np.sin(psi), np.cos(psi)])
        start = offset * normal - lead * heading
        out.append(custom(start, waypoints=[(0.0, 0.0), tuple(speed * duration * heading)], times=[0.0, duration]))
    return jax.tree.map(lambda *xs: jnp.stack(xs), *out)


def safety_episodes(n_episodes: int, seed: int):
    """The safety rules' runs: ``n_episodes`` training-distribution episodes, then half as many
    random fly-bys (:func:`flyby_motions`), as stacked motions and their noise keys."""
    motions, noise_keys = _tuning_motions(n_episodes, seed)
    n_fly = max(n_episodes // 2, 1)
    motions = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), motions, flyby_motions(n_fly, seed + 1))
    noise_keys = jnp.concatenate([noise_keys, jax.random.split(jax.random.PRNGKey(_checks.seed(seed + 2)), n_fly)])
    return motions, noise_keys


class SafetyTrial(NamedTuple):
    """One candidate of :func:`tune_safety` (``layer`` ``None``: no safety layer), per tuning
    controller: the fraction of steps in collision on the training episodes and on the fly-bys,
    the closest approach over both (m) and the NLLS MLE on the training episodes (cm)."""

    layer: SafetyLayer | None
    collision_fraction: tuple[float, ...]
    flyby_collision_fraction: tuple[float, ...]
    closest_m: tuple[float, ...]
    mle_cm: tuple[float, ...]


#: the clearance (m) beyond d_m that the safety rule prefers a tuning to keep over every tuning episode
SAFETY_CLEARANCE = 0.05


def safety_key(trial: SafetyTrial, index: int | None, d_m: float = 0.35) -> tuple:
    """The safety rule's order of trials, for tuning controller ``index`` (``None``: all of them,
    averaged): fewest steps in collision over the training episodes and the fly-bys; then, among
    those, keeping the closest approach ≥ d_m + :data:`SAFETY_CLEARANCE` (a margin that a rare
    collision count alone cannot show) before not keeping it; then the lowest NLLS MLE."""
    pick = (lambda x: float(np.mean(x))) if index is None else (lambda x: float(x[index]))
    closest = min(trial.closest_m) if index is None else trial.closest_m[index]
    collisions = pick(trial.collision_fraction) + pick(trial.flyby_collision_fraction)
    return (collisions, closest < d_m + SAFETY_CLEARANCE, pick(trial.mle_cm))


def tune_safety(
    candidates: list[SafetyLayer],
    n_episodes: int = SAFETY_TUNING_EPISODES,
    seed: int = 654,
    methods: tuple[str, ...] = SAFETY_TUNING_METHODS,
    kind: str = "realistic",
    progress: Callable[[int, int], None] | None = None,
) -> tuple[SafetyLayer, dict[str, SafetyLayer], list[SafetyTrial]]:
    """The safety layer's rule for ranging of ``kind`` (``"paper"``, ``"realistic"`` or ``"miluv"``,
    :data:`jaxuwb.deploy.shield.KINDS`: the robot's ranging hardware, as the filter's tuning is
    per kind): over ``n_episodes`` training-distribution episodes and half as many
    random fly-bys (:func:`flyby_motions`) under that ranging and
    :data:`SAFETY_TUNING_ACTUATION`, driven by each of ``methods`` (default
    :data:`SAFETY_TUNING_METHODS`), the first candidate in the order of :func:`safety_key` — for
    each controller on its own runs (its tuning), and over all of them (the tuning for any other
    controller). Returns ``(overall, {method: its tuning}, trials)``, the unshielded controllers'
    trial first. The evaluation scenarios are not used. ``progress(done, total)`` is called after
    each trial."""
    if not candidates:
        raise ValueError("tune_safety needs at least one candidate")
    safety.kind_of(kind)
    motions, noise_keys = safety_episodes(n_episodes, seed)
    ctrls = [controller(m, kind, SAFETY_TUNING_ACTUATION) for m in methods]
    trials = []
    for layer in [None, *candidates]:
        stats = []
        for ctrl in ctrls:
            r = rollout_batch(ctrl if layer is None else safety.shielded(ctrl, layer), motions, noise_keys)
            col = np.asarray(r.collision)
            closest = float(np.linalg.norm(np.asarray(r.tag), axis=-1).min())
            mle = 100 * float(np.asarray(r.error)[:n_episodes].mean())
            stats.append((float(col[:n_episodes].mean()), float(col[n_episodes:].mean()), closest, mle))
        trials.append(SafetyTrial(layer, *(tuple(x) for x in zip(*stats))))
        if progress is not None:
            progress(len(trials), len(candidates) + 1)
    d_m = float(ctrls[0].env.d_m)
    best = min(trials[1:], key=lambda t: safety_key(t, None, d_m))
    own = {ctrl.name: min(trials[1:], key=lambda t: safety_key(t, i, d_m)).layer for i, ctrl in enumerate(ctrls)}
    return best.layer, own, trials
