"""The robot's tracking filter run online, inside the simulator's step.

The estimator ``ekf`` (:mod:`jaxuwb.estimation.tracking.runner`) scores a finished rollout offline. A
controller that steers by the filter's estimate, or a reward on the filter's error, needs it
while the episode runs: with ``EnvConfig.onboard_filter`` the env state carries the filter
(:class:`~jaxuwb.estimation.tracking.config.TrackState`), started from the first reading at reset and
advanced at every step with that step's ranges, their valid flags and the odometry — the very
inputs the offline estimator reads from the rollout, so the two give the same estimates. The
tuning is the estimator's, one per ranging kind (:func:`jaxuwb.estimation.tracking.runner.tuned`), with the
safety layer's check of each reading's own fix where it sets one (:func:`tuning`).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from jaxuwb.estimation import estimators, tracking
from jaxuwb.estimation.tracking import runner
from jaxuwb.estimation.tracking.config import SMOOTH_GATE_WIDTH, Tracker, TrackState
from jaxuwb.sensing import ranging


def sensing(env) -> estimators.Sensing:
    """What a robot with ``env``'s ranging knows of it (structure: ``env`` may be a skeleton):
    the model kind, whether it is sequential, the robot's body, and whether the errors are
    time-correlated."""
    realistic = ranging.realistic(env.noise)
    return estimators.Sensing(
        "realistic" if realistic else "paper",
        bool(realistic and env.noise.sequential),
        tuple(env.footprint),
        bool(ranging.correlated(env.noise)),
    )


def tuning(env) -> Tracker:
    """The filter the robot runs: the estimator's tuning for its ranging kind
    (:func:`jaxuwb.estimation.tracking.runner.tuned`), with ``env.filter_fix_gate``'s check of each reading's
    own fix where that is set (the safety layer's filter)."""
    config = runner.tuned(sensing(env))
    if env.filter_fix_gate > 0:
        config = dataclasses.replace(config, fix_gate=env.filter_fix_gate)
    if env.smooth:  # a differentiable step: the gate as a soft weight
        config = dataclasses.replace(config, gate_width=SMOOTH_GATE_WIDTH)
    return config


def _setup(env):
    config = tuning(env)
    return config, config.params(), runner.structure(config, sensing(env)), jnp.asarray(env.anchor_array, jnp.float32)


def start(env, ranges: jax.Array) -> TrackState:
    """The filter at an episode's first reading ``ranges`` (N,) m."""
    config, params, s, anchors = _setup(env)
    return tracking.begin(ranges, anchors, params, **config.shape, xp=jnp)


def advance(
    env, state: TrackState, ranges: jax.Array, valid: jax.Array, odometry: jax.Array, t_s: jax.Array
) -> TrackState:
    """The filter after one step: propagated with the step's ``odometry`` (v m/s, ω rad/s) over
    ``t_s`` s and updated with its ``ranges`` (N,) (a dropped range, ``valid`` False, is skipped);
    :func:`estimate` reads it."""
    config, params, s, anchors = _setup(env)
    state, _ = tracking.step(
        state,
        ranges,
        valid,
        odometry,
        t_s,
        anchors,
        params,
        sequential=s["sequential"],
        resets=s["resets"],
        footprint=s["footprint"],
        xp=jnp,
        loop=runner.fori,
        gate_width=s["gate_width"],
    )
    return state


def belief(state: TrackState) -> tuple[jax.Array, jax.Array]:
    """The filter's whole mean (n,) and covariance (n, n) (the IMM's combined estimate): position
    (m), the tag's velocity (m/s), … as :class:`~jaxuwb.estimation.tracking.config.TrackState` lays them out."""
    return tracking.combine(state, jnp)


def estimate(state: TrackState) -> tuple[jax.Array, jax.Array]:
    """The filter's position (2,) m and its covariance (2, 2) m² (the IMM's combined estimate)."""
    mean, cov = belief(state)
    return mean[:2], cov[:2, :2]
