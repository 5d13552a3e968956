"""The safety layer on any controller (:mod:`jaxuwb.deploy.shield`, run in JAX): :func:`shielded`
wraps a :class:`~jaxuwb.control.methods.Controller` so that every command it issues passes the
barrier filter first, and :func:`guard` is that filter at one step, fed only what the robot knows
at that step — the onboard tracking filter's belief, or the per-step fix of its latest reading."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from jaxuwb.control.methods import Controller
from jaxuwb.deploy.shield import ESTIMATES, SafetyLayer, SafetyNumbers, barrier, shield  # noqa: F401 — re-exported
from jaxuwb.estimation import ekf, tracking
from jaxuwb.sim import onboard
from jaxuwb.sim.config import EnvConfig


def shielded(ctrl: Controller, layer: SafetyLayer | None = None) -> Controller:
    """``ctrl`` with the safety layer ``layer`` (default :class:`SafetyLayer`'s) between its
    commands and the wheels; with the filter's estimate, the robot runs the filter onboard. Its
    name gains ``+shield``."""
    layer = SafetyLayer() if layer is None else layer
    if not isinstance(layer, SafetyLayer):
        raise ValueError(f"layer must be a SafetyLayer, got {type(layer).__name__}")
    if ctrl.shield is not None:
        raise ValueError(f"{ctrl.name} is already shielded")
    env = dataclasses.replace(ctrl.env, onboard_filter=True) if layer.estimate == "ekf" else ctrl.env
    return ctrl._replace(name=f"{ctrl.name}+shield", env=env, shield=layer)


def guard(layer: SafetyLayer, action: jax.Array, state, env: EnvConfig, p) -> jax.Array:
    """The action (2,) the safety layer lets through at env ``state`` (before the step runs), from
    the robot's belief in that state: the onboard filter's mean and covariance, or the per-step fix
    of the latest reading with the filter's range σ. ``p``: the env's numbers."""
    if layer.estimate == "ekf":
        mean, cov = onboard.belief(state.track)
        position, velocity = mean[:2], mean[2:4]
    else:
        params = ekf.tuned(onboard.sensing(env)).params()
        mean, cov = tracking.fix(state.history[0], jnp.asarray(env.anchor_array, jnp.float32), params, 1, jnp)
        position, velocity = mean[:2], jnp.zeros(2, jnp.float32)
    return shield(action, position, cov[:2, :2], velocity, layer.numbers(), p.v_max, p.omega_max, p.d_m, xp=jnp)
