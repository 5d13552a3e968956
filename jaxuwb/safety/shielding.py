"""The safety layer on any controller (:mod:`jaxuwb.safety.barrier`, run in JAX): :func:`shielded`
wraps a :class:`~jaxuwb.control.methods.Controller` so that every command it issues passes the
barrier filter first, and :func:`guard` is that filter at one step, fed only what the robot knows
at that step — the onboard tracking filter's belief, or the per-step fix of its latest reading.
On a robot with a proximity ring (``EnvConfig.proximity``) the collision monitor on the ring's
raw returns (:mod:`jaxuwb.safety.monitor`) follows the barrier (:func:`monitored`)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from jaxuwb.control.methods import Controller
from jaxuwb.estimation import tracking
from jaxuwb.estimation.tracking import onboard
from jaxuwb.safety import monitor
from jaxuwb.safety.barrier import (
    SafetyLayer,
    SafetyNumbers,
    shield_all,
    trusted,
    tuned,
)
from jaxuwb.sim.config import EnvConfig


def shielded(
    ctrl: Controller, layer: SafetyLayer | None = None, monitor_config: monitor.CollisionMonitor | None = None
) -> Controller:
    """``ctrl`` with the safety layer ``layer`` between its commands and the wheels, and on a robot
    with a proximity ring the collision monitor ``monitor_config`` after it; with the filter's
    estimate, the robot runs the filter onboard. Its name gains ``+shield``. The defaults are the
    tunings of the method the controller was resolved from (``ctrl.tuned_as``, never its name) for
    its ranging kind: :func:`~jaxuwb.safety.barrier.tuned` on a robot
    without a ring, and on a ring robot the barrier and the monitor tuned together,
    :func:`~jaxuwb.safety.monitor.tuned_pair`."""
    kind = onboard.sensing(ctrl.env).tuning
    if ctrl.env.proximity is not None:
        pair = monitor.tuned_pair(ctrl.tuned_as, kind)
        layer = pair[0] if layer is None else layer
        monitor_config = pair[1] if monitor_config is None else monitor_config
    layer = tuned(ctrl.tuned_as, kind) if layer is None else layer
    if not isinstance(layer, SafetyLayer):
        raise ValueError(f"layer must be a SafetyLayer, got {type(layer).__name__}")
    if monitor_config is not None and not isinstance(monitor_config, monitor.CollisionMonitor):
        raise ValueError(f"monitor_config must be a CollisionMonitor, got {type(monitor_config).__name__}")
    if ctrl.shield is not None:
        raise ValueError(f"{ctrl.name} is already shielded")
    env = ctrl.env
    if layer.estimate != "nlls":  # the layer's filter: the estimator's, with the layer's fix check
        env = dataclasses.replace(env, onboard_filter=True, filter_fix_gate=layer.fix_gate)
    return ctrl._replace(name=f"{ctrl.name}+shield", env=env, shield=layer, monitor=monitor_config)


def guard(estimate: str, numbers: SafetyNumbers, action: jax.Array, state, env: EnvConfig, p) -> jax.Array:
    """The action (2,) a safety layer (its ``estimate``, structure, and its ``numbers``, traced:
    :meth:`SafetyLayer.numbers`) lets through at env ``state`` (before the step runs), from the
    robot's belief in that state — the onboard filter's mean and covariance, the per-step fix of
    the latest reading with the filter's range σ, or both at once — and its odometry,
    the (v, ω) its wheels executed last. ``p``: the env's numbers."""
    odometry = state.velocity
    tracker = onboard.tuning(env)  # the robot's filter: its range σ for the fix, its check for `trust`
    beliefs = []  # the per-step fix, then the filter: where they contradict, `trust` says which decides
    if estimate in ("nlls", "both"):
        params = tracker.params()
        mean, cov = tracking.fix(state.history[0], jnp.asarray(env.anchor_array, jnp.float32), params, 1, jnp)
        beliefs.append((mean[:2], cov[:2, :2], jnp.zeros(2, jnp.float32)))
    if estimate in ("ekf", "both"):
        mean, cov = onboard.belief(state.track)
        beliefs.append((mean[:2], cov[:2, :2], mean[2:4]))
    trust = trusted(tracker) if estimate == "both" else 0
    return shield_all(action, beliefs, odometry, numbers, p.v_max, p.omega_max, p.d_m, xp=jnp, trust=trust)


#: the collision monitor a rollout runs after the barrier on a ring robot whose controller names
#: none (:func:`shielded` names the tuned one, :func:`jaxuwb.safety.monitor.tuned_pair`)
MONITOR = monitor.CollisionMonitor()


def monitored(
    action: jax.Array,
    state: monitor.MonitorState,
    env: EnvConfig,
    p,
    config: monitor.CollisionMonitor | monitor.MonitorNumbers = MONITOR,
) -> tuple[jax.Array, jax.Array]:
    """The normalised action (2,) the collision monitor ``config`` (or its traced numbers) lets
    through, and its zone (an index of :data:`jaxuwb.safety.monitor.ZONES`), given the ring's state
    (:func:`jaxuwb.safety.monitor.observe` of its readings so far), on ``env``'s robot (its ring,
    collision distance and limits, ``p``: the env's numbers)."""
    limits = jnp.stack([p.v_max, p.omega_max])
    ring = env.proximity
    body = p.proximity.tag_radius  # the TagBot's radius: the episode's, as the ring sees it
    cmd, zone = monitor.limit(config, state, ring.mounts(), action * limits, p.d_m, p.v_max, body, xp=jnp)
    return cmd / limits, zone
