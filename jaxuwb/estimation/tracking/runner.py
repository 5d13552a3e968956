"""The tracking filter in JAX: :mod:`jaxuwb.estimation.tracking` run over whole tracks as one
``lax.scan`` (jitted, batched over any leading axes), registered as the estimator ``"ekf"``.

The estimator uses one fixed tuning per kind of ranging hardware
(:data:`jaxuwb.estimation.tracking.config.TUNED`).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxuwb.estimation import estimators, tracking
from jaxuwb.estimation.tracking import TUNED, Tracker, TrackerParams
from jaxuwb.geometry import anchors as _anchors


def fori(n: int, body, carry):
    """:func:`jaxuwb.estimation.trilateration.python_loop`'s signature as a ``fori_loop``."""
    return jax.lax.fori_loop(0, n, body, carry)


class TrackRun(NamedTuple):
    """A filter run over tracks (…, T): posterior ``mean`` (…, T, n) and ``cov`` (…, T, n, n), and
    per step the ``nis`` of the ranges used, their number ``used`` and ``reset`` (restarted)."""

    mean: jax.Array
    cov: jax.Array
    nis: jax.Array
    used: jax.Array
    reset: jax.Array


@functools.partial(
    jax.jit, static_argnames=("order", "models", "turn", "offsets", "sequential", "resets", "footprint", "gate_width")
)
def _run(
    track: estimators.Track,
    anchors: jax.Array,
    params: TrackerParams,
    order: int,
    models: int,
    turn: bool,
    offsets: bool,
    sequential: bool,
    resets: bool,
    footprint: tuple[float, float] | None,
    gate_width: float = 0.0,
):
    lead = track.ranges.shape[:-2]
    flat = estimators.Track(
        *(x.reshape((-1,) + x.shape[len(lead) :]) for x in (track.ranges, track.valid, track.command)),
        jnp.broadcast_to(track.t_s, lead).reshape(-1),
    )
    z0 = flat.ranges[:, 0]
    start = tracking.begin(z0, anchors, params, order=order, models=models, turn=turn, offsets=offsets, xp=jnp)

    def body(state, inputs):
        z, valid, command = inputs
        state, out = tracking.step(
            state,
            z,
            valid,
            command,
            flat.t_s,
            anchors,
            params,
            sequential=sequential,
            resets=resets,
            footprint=footprint,
            xp=jnp,
            loop=fori,
            gate_width=gate_width,
        )
        return state, out

    time_major = (jnp.swapaxes(x, 0, 1)[1:] for x in (flat.ranges, flat.valid, flat.command))
    _, outs = jax.lax.scan(body, start, tuple(time_major))
    zero = jnp.zeros(flat.t_s.shape, jnp.float32)
    mean0, cov0 = tracking.combine(start, jnp)
    first = tracking.TrackStep(mean0, cov0, zero, zero, zero > 0)
    full = [jnp.concatenate([f[None], o]) for f, o in zip(first, outs)]
    return TrackRun(*(jnp.swapaxes(x, 0, 1).reshape(lead + x.shape[:1] + x.shape[2:]) for x in full))


def structure(config: Tracker, sensing: estimators.Sensing) -> dict:
    """The static arguments of a run: the state's structure (:attr:`Tracker.shape`), sequential
    ranging, the restart rule, the body model, the gate's surrogate width."""
    body = config.shadow_bias > 0 or config.shadow_sigma > 0
    return dict(
        **config.shape,
        sequential=bool(sensing.sequential),
        resets=config.reset_after > 0,
        footprint=tuple(float(v) for v in sensing.footprint) if body else None,
        gate_width=float(config.gate_width),
    )


def run(track: estimators.Track, anchors, config: Tracker | str, sensing: estimators.Sensing | None = None) -> TrackRun:
    """The filter ``config`` (a :class:`Tracker`, or a ranging kind of :data:`TUNED`: ``"paper"``,
    ``"realistic"``, ``"miluv"``) over ``track`` (leading axes batched; the first reading starts it) to
    ``anchors`` (N, 2) m, for a robot whose ranging and body are ``sensing`` (default: the paper's).
    ``ValueError`` for a malformed track, odometry or a period beyond a robot's bounds, or a first
    reading that lacks a range (:func:`~jaxuwb.estimation.estimators.checked_track`); a later range
    that no radio reports counts as lost (:mod:`~jaxuwb.estimation.bounds`)."""
    config = tracking.tuning_of(config, "config")
    a = _anchors.checked(anchors)
    if sensing is not None and not isinstance(sensing, estimators.Sensing):
        raise ValueError(f"sensing must be an estimators.Sensing, got {type(sensing).__name__}")
    f32 = estimators.checked_track(track, a.shape[0])
    return _run(f32, a, config.params(), **structure(config, sensing or estimators.Sensing()))


def tuned(sensing: estimators.Sensing) -> Tracker:
    """The estimator's tuning for this ranging hardware (:attr:`Sensing.tuning`)."""
    if sensing.tuning not in TUNED:
        raise ValueError(f"no filter tuning for ranging kind {sensing.tuning!r}; valid: {', '.join(TUNED)}")
    return TUNED[sensing.tuning]


def _estimate(track: estimators.Track, anchors: jax.Array, sensing: estimators.Sensing) -> estimators.Estimate:
    """The tracking filter, with :data:`TUNED`'s tuning for the robot's ranging kind."""
    config = tuned(sensing)
    r = _run(track, anchors, config.params(), **structure(config, sensing))
    finite = jnp.all(jnp.isfinite(r.mean), -1)
    position = jnp.where(finite[..., None], r.mean[..., :2], 0.0)
    return estimators.Estimate(position, finite & ~r.reset, r.cov[..., :2, :2])


estimators.register("ekf", _estimate)
