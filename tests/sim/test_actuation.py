"""Tests of ``jaxuwb.sim.actuation``."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxuwb.sim import actuation as A
from jaxuwb.sim import config as C
from jaxuwb.sim import dynamics as D


def test_nan_action_is_executed_as_zero():
    env = C.EnvConfig()
    pose = D.unicycle(jnp.zeros(3), jnp.array([jnp.nan, 0.5]), env)
    np.testing.assert_allclose(pose, [0.0, 0.0, 0.1], atol=1e-6)
    s = D.reset(jax.random.PRNGKey(0), env)
    s2, r, _ = D.step(s, jnp.array([jnp.nan, jnp.nan]), env)
    assert np.all(np.isfinite(np.asarray(s2.history))) and np.isfinite(float(r))


@pytest.mark.slow
def test_ideal_actuation_is_the_unicycle_and_realistic_adds_latency_lag_and_slip():
    ideal = C.EnvConfig()
    s = D.reset(jax.random.PRNGKey(0), ideal)
    s1, _, _ = D.step(s, jnp.array([1.0, 0.5]), ideal)
    np.testing.assert_array_equal(np.asarray(s1.pose), np.asarray(D.unicycle(s.pose, jnp.array([1.0, 0.5]), ideal)))

    act = A.Actuation(latency=1)
    env = C.EnvConfig(actuation=act)
    s = D.reset(jax.random.PRNGKey(0), env)
    s1, _, _ = D.step(s, jnp.array([1.0, 0.0]), env)
    assert float(s1.pose[0]) == 0.0  # executed one period late
    s2, _, _ = D.step(s1, jnp.array([0.0, 0.0]), env)
    assert float(s2.pose[0]) == pytest.approx(0.05)

    env = C.EnvConfig(actuation=A.Actuation(accel_max=1.0))
    s = D.reset(jax.random.PRNGKey(0), env)
    for k in range(1, 4):
        s, _, _ = D.step(s, jnp.array([1.0, 0.0]), env)
        assert float(s.velocity[0]) == pytest.approx(0.1 * k)  # 1 m/s² · 0.1 s per step

    env = C.EnvConfig(actuation=A.Actuation(lag=0.2))
    s, _, _ = D.step(D.reset(jax.random.PRNGKey(0), env), jnp.array([1.0, 0.0]), env)
    assert float(s.velocity[0]) == pytest.approx(0.5 * (1 - np.exp(-0.5)), rel=1e-5)

    env = C.EnvConfig(actuation=A.Actuation(slip=0.05))
    step = jax.jit(lambda s: D.step(s, jnp.array([1.0, 0.0]), env)[0])
    moves = []
    for k in range(300):
        s0 = D.reset(jax.random.PRNGKey(k), env)
        moves.append(float(step(s0).pose[0]))
    assert np.mean(moves) == pytest.approx(0.05, rel=0.01) and np.std(moves) / 0.05 == pytest.approx(0.05, rel=0.2)
