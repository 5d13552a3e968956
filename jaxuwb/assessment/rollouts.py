"""Rollouts: a controller against TagBot motions, every realization of a batch in one jitted,
vmapped ``lax.scan`` (design §8), and the estimators that read what a rollout recorded.

:func:`rollout_batch` is the program, one realization per (motion, key) pair; :func:`rollout_cells`
runs several motions with common random numbers and :func:`rollout` one; :func:`reestimate` feeds a
finished rollout's ranges and odometry to another estimator. What a results table makes of them is
:mod:`jaxuwb.assessment.evaluation`.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks
from jaxuwb.control.methods import Act, Controller
from jaxuwb.estimation import estimators
from jaxuwb.estimation.tracking import onboard
from jaxuwb.estimation.tracking.onboard import sensing
from jaxuwb.safety import barrier, monitor, shielding
from jaxuwb.sim import dynamics
from jaxuwb.sim import params as params_mod
from jaxuwb.sim.actuation import command
from jaxuwb.sim.config import EnvConfig
from jaxuwb.sim.params import EnvParams
from jaxuwb.sim.reward import in_collision
from jaxuwb.sim.scenarios import TagMotion

#: Length of every evaluation episode (design §8), seconds.
DURATION_S = 30.0


class Rollout(NamedTuple):
    """Per realization and time step (R, T+1, …): true tag and estimate in B (m), AnchorBot pose in W,
    collision flag, the estimator's converged flag, the commanded (v m/s, ω rad/s) of the step
    that ended at each reading (zeros at t = 0), the ranges it read (R, T+1, N; a dropped one
    holds the last valid value) with their valid flags, where the estimator has one its position
    covariance (R, T+1, 2, 2) m² (``None`` otherwise), and the robot's **odometry**: the (v, ω)
    its wheels executed in each step, lag, acceleration limits and latency included but not the
    slip, which wheel encoders cannot see (the command itself for an ideal robot; ``None``: the
    command). The filter propagates with the odometry (:meth:`track`). On a robot whose collision
    monitor runs, ``zone`` (R, T+1) is what the monitor did at each step, an index of
    :data:`jaxuwb.safety.monitor.ZONES` (0 at t = 0; ``None`` without one)."""

    tag: jax.Array
    estimate: jax.Array
    pose: jax.Array
    collision: jax.Array
    converged: jax.Array
    command: jax.Array
    ranges: jax.Array
    valid: jax.Array
    covariance: jax.Array | None = None
    odometry: jax.Array | None = None
    zone: jax.Array | None = None

    @property
    def error(self) -> jax.Array:
        return jnp.linalg.norm(self.estimate - self.tag, axis=-1)

    def track(self, t_s) -> estimators.Track:
        """What an estimator reads of this rollout: the ranges, their valid flags and the odometry,
        at control period ``t_s`` s (a scalar or one per track)."""
        odometry = self.command if self.odometry is None else self.odometry
        t_s = jnp.broadcast_to(jnp.asarray(t_s, jnp.float32), self.ranges.shape[:-2])
        return estimators.Track(self.ranges, self.valid, odometry, t_s)


@functools.partial(jax.jit, static_argnames=("env", "act", "steps", "batched", "estimator", "sees_filter", "shield"))
def _rollout(
    params,
    env_params: EnvParams,
    motions: TagMotion,
    keys: jax.Array,
    *,
    env: EnvConfig,
    act: Act,
    steps: int,
    batched: bool,
    estimator: str,
    sees_filter: bool = False,
    shield: str | None = None,
    shield_numbers: barrier.SafetyNumbers | None = None,
    monitor_numbers: monitor.MonitorNumbers | None = None,
) -> Rollout:
    """Realizations batched over a leading axis of ``motions`` and ``keys`` (and of
    ``env_params`` where ``batched``); ``act`` ``None``: open loop, ``params`` the actions
    (``steps``, 2) every realization executes. ``env`` is a skeleton: one program per structure;
    ``shield``: the estimate of the safety layer every command passes (``None``: none), with its
    traced ``shield_numbers``; on a robot with a proximity ring the collision monitor follows the
    layer, with its traced ``monitor_numbers``."""
    anchors = jnp.asarray(env.anchor_array, jnp.float32)

    def one(motion, key, p):
        s0 = dynamics.reset_with_motion(key, motion, env, p)
        p0 = dynamics.numbers(s0, env, p)

        ring = shield is not None and env.proximity is not None  # the monitor follows the barrier

        def body(carry, fixed):
            s, watch = carry
            if act is None:  # open loop: params are the action sequence (steps, 2)
                a = fixed
            else:
                obs = dynamics.actor_observation(s, env)
                a = act(params, obs, onboard.estimate(s.track)[0]) if sees_filter else act(params, obs)
            now = dynamics.numbers(s, env, p)  # this step's numbers: the layers' and the command's
            if shield is not None:
                a = shielding.guard(shield, shield_numbers, a, s, env, now)
            zone = None
            if ring:
                watch = monitor.observe(watch, dynamics.ring_reading(s, env), jnp)
                a, zone = shielding.monitored(a, watch, env, now, monitor_numbers)
            cmd = command(a, now)
            s, _, col = dynamics.step(s, a, env, p)
            odometry = s.velocity if env.actuated else cmd  # the wheels' (v, ω) this step, before slip
            return (s, watch), (s.tag, s.history[0], s.dropped, s.pose, col, cmd, odometry, zone)

        xs = params if act is None else None
        watch0 = monitor.start(env.proximity.n, jnp) if ring else None
        _, (tag, ranges, dropped, pose, col, cmd, odo, zone) = jax.lax.scan(body, (s0, watch0), xs, length=steps)
        cat = lambda first, rest: jnp.concatenate([first[None], rest])  # noqa: E731
        return (
            cat(s0.tag, tag),
            cat(s0.history[0], ranges),
            cat(s0.dropped, dropped),
            cat(s0.pose, pose),
            cat(in_collision(s0.tag, p0), col),
            cat(jnp.zeros(2, jnp.float32), cmd),
            cat(jnp.zeros(2, jnp.float32), odo),
            p0.t_s,
            None if zone is None else cat(jnp.zeros((), zone.dtype), zone),
        )

    tag, ranges, dropped, pose, col, cmd, odo, t_s, zone = jax.vmap(one, in_axes=(0, 0, 0 if batched else None))(
        motions, keys, env_params
    )
    track = estimators.Track(ranges, ~dropped, odo, t_s)
    est = estimators.get(estimator)[1](track, anchors, sensing(env))
    return Rollout(tag, est.position, pose, col, est.converged, cmd, ranges, ~dropped, est.covariance, odo, zone)


def steps_for(duration: float, t_s: float) -> int:
    """Control steps in ``duration`` seconds at period ``t_s`` (a rollout has this many plus t = 0)."""
    duration = _checks.number("duration", duration, minimum=0.0, strict=True)
    steps = int(round(duration / t_s))
    if steps < 1:
        raise ValueError(f"duration {duration} s is shorter than one control period ({t_s} s)")
    return steps


def holding(tag, t_s: float, after: float = 5.0) -> tuple[float, float]:
    """How a rollout holds the tag from ``after`` s on, over ``tag`` (…, T+1, 2) m in B at control
    period ``t_s`` s (``after`` 0: every reading): the tag's mean distance (m) and the spread
    (standard deviation) of its bearing (degrees) — a steady hold has little spread, a weave much."""
    tag = np.asarray(tag)
    start = steps_for(after, t_s) if after > 0 else 0
    if start >= tag.shape[-2]:
        raise ValueError(f"a rollout of {tag.shape[-2]} readings at {t_s} s has none from {after} s on")
    tag = tag[..., start:, :]
    bearing = np.degrees(np.arctan2(tag[..., 1], tag[..., 0]))
    return float(np.linalg.norm(tag, axis=-1).mean()), float(bearing.std())


@functools.partial(jax.jit, static_argnames=("estimator", "sensing_info"))
def _estimate(track: estimators.Track, anchors: jax.Array, estimator: str, sensing_info: estimators.Sensing):
    return estimators.get(estimator)[1](track, anchors, sensing_info)


def reestimate(ctrl: Controller, r: Rollout, estimator: str) -> Rollout:
    """The same rollout (``ctrl``'s, any leading axes) with the tag estimated by ``estimator``
    instead: the ranges, valid flags and odometry it recorded are fed to the other estimator, so
    two estimators are compared on the very same runs without simulating them twice."""
    name = estimators.get(estimator)[0]
    track = r.track(ctrl.env.t_s)
    anchors = jnp.asarray(ctrl.env.anchor_array, jnp.float32)
    est = _estimate(track, anchors, name, sensing(ctrl.env))
    return r._replace(estimate=est.position, converged=est.converged, covariance=est.covariance)


def rollout_cells(
    ctrl: Controller,
    motions: list[TagMotion],
    n_realizations: int,
    seed: int = 0,
    duration: float = DURATION_S,
    estimator: str = "nlls",
) -> Rollout:
    """``n_realizations`` of each motion in one program → fields shaped (len(motions), R, T+1, …),
    T = ``duration`` / the controller's t_s.

    Every cell uses the same noise keys, ``split(PRNGKey(seed), n_realizations)`` (common
    random numbers), so a cell's numbers do not depend on which other cells run with it.
    """
    n_realizations = _checks.integer("n_realizations", n_realizations, minimum=1)
    keys = jax.random.split(jax.random.PRNGKey(_checks.seed(seed)), n_realizations)
    return rollout_keyed(ctrl, motions, keys, duration, estimator)


def rollout_keyed(
    ctrl: Controller,
    motions: list[TagMotion],
    keys: jax.Array,
    duration: float = DURATION_S,
    estimator: str = "nlls",
) -> Rollout:
    """Each of ``motions`` under every one of the raw noise ``keys`` (R, 2) in one program →
    fields shaped (len(motions), R, T+1, …): :func:`rollout_cells` with its keys given."""
    m = len(motions)
    if m < 1:
        raise ValueError("motions must hold at least one TagMotion")
    size = keys.shape[0]
    stacked = jax.tree.map(lambda *xs: jnp.repeat(jnp.stack(xs), size, axis=0), *motions)
    r = rollout_batch(ctrl, stacked, jnp.tile(keys, (m, 1)), duration, estimator=estimator)
    return Rollout(*(None if x is None else x.reshape((m, size) + x.shape[1:]) for x in r))


def rollout_batch(
    ctrl: Controller,
    motions: TagMotion,
    keys: jax.Array,
    duration: float = DURATION_S,
    env_params: EnvParams | None = None,
    estimator: str = "nlls",
) -> Rollout:
    """One realization per (motion, key) pair: ``motions`` batched on a leading axis (B, …),
    ``keys`` raw noise keys (B, 2) → fields shaped (B, T+1, …).

    The environment's numbers are ``ctrl.env.params()`` unless ``env_params`` is given: one
    :class:`~jaxuwb.sim.params.EnvParams` for all, or a batch of them (leading axis B, see
    :func:`jaxuwb.sim.params.stack`) of the controller's structure — a sweep in one program. The
    program is compiled once per structure (``ctrl.env.skeleton()``), so changing only numbers
    (σ, NLOS rates, limits, …) reuses it. The duration is counted in ``ctrl.env.t_s``."""
    batched = False
    if env_params is None:
        env_params = ctrl.env.params()
    else:
        if not isinstance(env_params, EnvParams):
            raise ValueError(f"env_params must be an EnvParams (EnvConfig.params()), got {type(env_params).__name__}")
        ref = jax.tree.structure(ctrl.env.params())
        if jax.tree.structure(env_params) != ref:
            raise ValueError(
                "env_params do not match the controller's structure (its ranging model kind); "
                "build them with the same kind of EnvConfig"
            )
        ndim = {np.ndim(x) for x in jax.tree.leaves(env_params)}
        batched = ndim == {1}
        if not (batched or ndim == {0}):
            raise ValueError("env_params must be scalars, or all batched on one leading axis")
        if batched and np.shape(env_params.t_s)[0] != keys.shape[0]:
            raise ValueError(
                f"batched env_params have {np.shape(env_params.t_s)[0]} entries for {keys.shape[0]} realizations"
            )
        params_mod.check(env_params)
    steps = steps_for(duration, ctrl.env.t_s)
    if ctrl.act is None and np.shape(ctrl.params) != (steps, 2):
        raise ValueError(
            f"open-loop controller {ctrl.name!r} holds actions of shape {np.shape(ctrl.params)}; "
            f"{duration} s at {ctrl.env.t_s} s needs ({steps}, 2)"
        )
    return _rollout(
        ctrl.params,
        env_params,
        motions,
        keys,
        env=ctrl.env.skeleton(with_motion=False),
        act=ctrl.act,
        steps=steps,
        batched=batched,
        estimator=estimators.get(estimator)[0],
        sees_filter=ctrl.sees_filter,
        shield=None if ctrl.shield is None else ctrl.shield.estimate,
        shield_numbers=None if ctrl.shield is None else ctrl.shield.numbers(),
        monitor_numbers=None
        if ctrl.shield is None or ctrl.env.proximity is None
        else (shielding.MONITOR if ctrl.monitor is None else ctrl.monitor).numbers(jnp),
    )


def rollout(
    ctrl: Controller,
    motion: TagMotion,
    n_realizations: int,
    seed: int = 0,
    duration: float = DURATION_S,
    estimator: str = "nlls",
) -> Rollout:
    """Run ``n_realizations`` noisy realizations of one motion under ``ctrl`` for ``duration`` s."""
    return Rollout(
        *(None if x is None else x[0] for x in rollout_cells(ctrl, [motion], n_realizations, seed, duration, estimator))
    )
