"""The safety layer's tuning rules, on training episodes only (design §8, §9): the evaluation
scenarios are never used.

:func:`tune_safety` picks the UWB barrier (:mod:`jaxuwb.safety.barrier`) per ranging kind, over
training-distribution episodes and random fly-bys (:func:`safety_episodes`) driven by the tuning
controllers under the hardest drive train the safety table measures: the first candidate in the
order of :func:`safety_key`. :func:`tune_monitor` picks a barrier and the collision monitor after
it (:mod:`jaxuwb.safety.monitor`) together, for a robot with a proximity ring, on the same runs.

The monitor's rule (:func:`monitor_key`): fewest steps in collision over the episodes and the
fly-bys; then, among those, false stops (the monitor stopping the robot while the tag is more than
:data:`FALSE_STOP_M` away) on at most :data:`MAX_FALSE_STOPS` of the training episodes' steps before
more; then the lowest NLLS MLE on the training episodes.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks
from jaxuwb.assessment.rollouts import rollout_batch
from jaxuwb.assessment.tuning import tuning_motions
from jaxuwb.control.methods import controller
from jaxuwb.safety import barrier, shielding
from jaxuwb.safety.barrier import SafetyLayer
from jaxuwb.safety.monitor import CollisionMonitor
from jaxuwb.sensing.proximity import ProximityRing
from jaxuwb.sim.actuation import ACTUATIONS
from jaxuwb.sim.scenarios import custom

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
    motions, noise_keys = tuning_motions(n_episodes, seed)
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


def _pick(index: int | None) -> Callable[[tuple[float, ...]], float]:
    """A trial's per-controller statistic for tuning controller ``index``, or averaged (``None``)."""
    return (lambda x: float(np.mean(x))) if index is None else (lambda x: float(x[index]))


def safety_key(trial: SafetyTrial, index: int | None, d_m: float = 0.35) -> tuple:
    """The safety rule's order of trials, for tuning controller ``index`` (``None``: all of them,
    averaged): fewest steps in collision over the training episodes and the fly-bys; then, among
    those, keeping the closest approach ≥ d_m + :data:`SAFETY_CLEARANCE` (a margin that a rare
    collision count alone cannot show) before not keeping it; then the lowest NLLS MLE."""
    pick = _pick(index)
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
    :data:`jaxuwb.safety.barrier.KINDS`: the robot's ranging hardware, as the filter's tuning is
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
    barrier.kind_of(kind)
    motions, noise_keys = safety_episodes(n_episodes, seed)
    ctrls = [controller(m, kind, SAFETY_TUNING_ACTUATION) for m in methods]
    trials = []
    for layer in [None, *candidates]:
        stats = []
        for ctrl in ctrls:
            r = rollout_batch(ctrl if layer is None else shielding.shielded(ctrl, layer), motions, noise_keys)
            col = np.asarray(r.collision)
            closest = float(np.linalg.norm(np.asarray(r.tag), axis=-1).min())
            mle = 100 * float(np.asarray(r.error)[:n_episodes].mean())
            stats.append((float(col[:n_episodes].mean()), float(col[n_episodes:].mean()), closest, mle))
        trials.append(SafetyTrial(layer, *(tuple(x) for x in zip(*stats))))
        if progress is not None:
            progress(len(trials), len(candidates) + 1)
    d_m = float(ctrls[0].env.d_m)
    best = min(trials[1:], key=lambda t: safety_key(t, None, d_m))
    own = {ctrl.tuned_as: min(trials[1:], key=lambda t: safety_key(t, i, d_m)).layer for i, ctrl in enumerate(ctrls)}
    return best.layer, own, trials


#: a stop with the tag farther than this (m, centre to centre) is a false stop
FALSE_STOP_M = 0.6
#: the monitor's zones that hold the robot stopped (indices of ``jaxuwb.safety.monitor.ZONES``)
STOP_ZONES = (3, 4, 5)
#: the false stops the rule accepts before it prefers a candidate with fewer (of the training steps)
MAX_FALSE_STOPS = 0.01


class MonitorTrial(NamedTuple):
    """One candidate of :func:`tune_monitor`, per tuning controller: the fraction of steps in
    collision on the training episodes and on the fly-bys, the monitor's false stops and its
    stopped time (fractions of the training episodes' steps), and the NLLS MLE there (cm)."""

    layer: SafetyLayer
    monitor: CollisionMonitor
    collision_fraction: tuple[float, ...]
    flyby_collision_fraction: tuple[float, ...]
    false_stop_fraction: tuple[float, ...]
    stopped_fraction: tuple[float, ...]
    mle_cm: tuple[float, ...]


def monitor_key(trial: MonitorTrial, index: int | None = None) -> tuple:
    """The rule's order of trials for tuning controller ``index`` (``None``: all of them, averaged)."""
    pick = _pick(index)
    collisions = pick(trial.collision_fraction) + pick(trial.flyby_collision_fraction)
    return (collisions, pick(trial.false_stop_fraction) > MAX_FALSE_STOPS, pick(trial.mle_cm))


def stop_steps(zone, dist) -> tuple[np.ndarray, np.ndarray]:
    """Per step, from the monitor's ``zone`` and the tag's distance ``dist`` (m): whether it held the
    robot stopped, and whether that stop was false (the tag beyond :data:`FALSE_STOP_M`)."""
    stopped = np.isin(np.asarray(zone), STOP_ZONES)
    return stopped, stopped & (np.asarray(dist) > FALSE_STOP_M)


def stop_stats(r, n_train: int) -> tuple[float, float]:
    """(false stops, stopped time) of a rollout with the monitor, as fractions of its first
    ``n_train`` realizations' steps."""
    stopped, false = stop_steps(np.asarray(r.zone)[:n_train], np.linalg.norm(np.asarray(r.tag)[:n_train], axis=-1))
    return float(false.mean()), float(stopped.mean())


def tune_monitor(
    ring: ProximityRing,
    candidates: list[tuple[SafetyLayer, CollisionMonitor]],
    n_episodes: int = SAFETY_TUNING_EPISODES,
    seed: int = 654,
    methods: tuple[str, ...] = SAFETY_TUNING_METHODS,
    kind: str = "realistic",
    progress: Callable[[int, int], None] | None = None,
) -> tuple[tuple[SafetyLayer, CollisionMonitor], dict[str, tuple[SafetyLayer, CollisionMonitor]], list[MonitorTrial]]:
    """The monitor's rule (module docstring) for ranging of ``kind`` on a robot with ``ring``: the
    first of ``candidates`` ((barrier, monitor) pairs) in the order of :func:`monitor_key` over
    every tuning controller (the tuning for any controller), each controller's own by the same rule
    on its own runs (as the barrier's rule has them), and every trial. ``progress(done, total)``
    after each trial."""
    if not candidates:
        raise ValueError("tune_monitor needs at least one candidate")
    if not isinstance(ring, ProximityRing):
        raise ValueError(f"ring must be a ProximityRing, got {type(ring).__name__}")
    barrier.kind_of(kind)
    n_episodes = _checks.integer("n_episodes", n_episodes, minimum=1)
    motions, noise_keys = safety_episodes(n_episodes, seed)
    ctrls = []
    for m in methods:
        c = controller(m, kind, SAFETY_TUNING_ACTUATION)
        ctrls.append(c._replace(env=dataclasses.replace(c.env, proximity=ring)))
    trials = []
    for layer, mon in candidates:
        stats = []
        for ctrl in ctrls:
            r = rollout_batch(shielding.shielded(ctrl, layer, mon), motions, noise_keys)
            col = np.asarray(r.collision)
            false, stopped = stop_stats(r, n_episodes)
            mle = 100 * float(np.asarray(r.error)[:n_episodes].mean())
            stats.append((float(col[:n_episodes].mean()), float(col[n_episodes:].mean()), false, stopped, mle))
        trials.append(MonitorTrial(layer, mon, *(tuple(x) for x in zip(*stats))))
        if progress is not None:
            progress(len(trials), len(candidates))
    best = min(trials, key=monitor_key)
    own = {}
    for i, ctrl in enumerate(ctrls):
        t = min(trials, key=lambda t: monitor_key(t, i))
        own[ctrl.tuned_as] = (t.layer, t.monitor)  # filed as shielded() reads them
    return (best.layer, best.monitor), own, trials
