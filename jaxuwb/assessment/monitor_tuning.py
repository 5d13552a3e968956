"""The collision monitor's tuning rule, on training episodes only, as the barrier's is
(:func:`jaxuwb.assessment.tuning.tune_safety`): each candidate is a UWB barrier (its margin may come
down now that the monitor catches what the barrier misses) and a monitor after it, on a robot with
a proximity ring, over training-distribution episodes and random fly-bys driven by the tuning
controllers under one ranging kind and the realistic drive train at twice its lag. The evaluation
scenarios are never used.

The rule (:func:`monitor_key`): fewest steps in collision over the episodes and the fly-bys; then,
among those, false stops (the monitor stopping the robot while the tag is more than
:data:`FALSE_STOP_M` away) on at most :data:`MAX_FALSE_STOPS` of the training episodes' steps before
more; then the lowest NLLS MLE on the training episodes.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, NamedTuple

import numpy as np

from jaxuwb import _checks
from jaxuwb.assessment.evaluation import controller, rollout_batch
from jaxuwb.assessment.tuning import (
    SAFETY_TUNING_ACTUATION,
    SAFETY_TUNING_EPISODES,
    SAFETY_TUNING_METHODS,
    safety_episodes,
)
from jaxuwb.control import safety
from jaxuwb.control.safety import SafetyLayer
from jaxuwb.deploy.monitor import CollisionMonitor
from jaxuwb.sensing.proximity import ProximityRing

#: a stop with the tag farther than this (m, centre to centre) is a false stop
FALSE_STOP_M = 0.6
#: the monitor's zones that hold the robot stopped (indices of ``jaxuwb.deploy.monitor.ZONES``)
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
    pick = (lambda x: float(np.mean(x))) if index is None else (lambda x: float(x[index]))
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
    safety.kind_of(kind)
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
            r = rollout_batch(safety.shielded(ctrl, layer, mon), motions, noise_keys)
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
        own[ctrl.name] = (t.layer, t.monitor)
    return (best.layer, best.monitor), own, trials
