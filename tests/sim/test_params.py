"""Tests of ``jaxuwb.sim.params``."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxuwb.assessment import evaluation, rollouts
from jaxuwb.sensing.noise import RandomizedNoise, RangeNoise, RealisticNoise
from jaxuwb.sim import actuation as A
from jaxuwb.sim import config as C
from jaxuwb.sim import dynamics as D
from jaxuwb.sim import params
from jaxuwb.sim.scenarios import scenario

_NOISES = st.sampled_from(["paper", "nlos", "realistic", "randomized"])


def _config(kind, sigma, v_max, k_u, lag, slip, latency):
    noise = {
        "paper": RangeNoise(sigma=sigma),
        "nlos": RangeNoise(sigma=sigma, nlos_prob=0.3, nlos_bias=0.2),
        "realistic": RealisticNoise(sigma=sigma, dropout_prob=0.2, outlier_prob=0.1),
        "randomized": RandomizedNoise(high=RealisticNoise(sigma=sigma + 0.1, dropout_prob=0.1)),
    }[kind]
    return C.EnvConfig(
        noise=noise, v_max=v_max, k_u=k_u, actuation=A.Actuation(lag=lag, slip=slip, latency=latency)
    ).with_reward("aligned")


def test_skeleton_keeps_structure_and_drops_numbers():
    a = C.EnvConfig(v_max=0.3, noise=RangeNoise(sigma=0.02), actuation=A.Actuation(lag=0.2, slip=0.01)).with_reward(
        "aligned"
    )
    b = C.EnvConfig(v_max=0.7, k_u=0.3, noise=RangeNoise(sigma=0.2), actuation=A.Actuation(slip=0.1, latency=1))
    assert a.skeleton() == b.skeleton() and hash(a.skeleton()) == hash(b.skeleton())
    sk = a.skeleton()
    for name in C.NUMBER_FIELDS:  # a number read off a skeleton is an error, not a silent None
        with pytest.raises(AttributeError, match=f"EnvSkeleton.{name}: a skeleton holds the structure only"):
            getattr(sk, name)
    assert sk.history == a.history and sk.anchors == a.anchors and sk.n_anchors == 3 and sk.actuated
    assert "v_max" not in repr(sk) and sk != a
    for other in (
        C.EnvConfig(noise=RangeNoise(nlos_prob=0.1)),
        C.EnvConfig(noise="realistic"),
        C.EnvConfig(noise="randomized"),
        C.EnvConfig(history=5),
        C.EnvConfig(anchors="EQ"),
        C.EnvConfig(noise=RealisticNoise(sequential=False)),
    ):
        assert other.skeleton() != C.EnvConfig().skeleton()
    assert C.EnvConfig(actuation=A.Actuation()).skeleton() != b.skeleton()  # ideal is structure
    assert C.EnvConfig(actuation=A.Actuation(latency=1)).skeleton() != b.skeleton()  # so is slip (two more draws)
    assert (
        C.EnvConfig(noise=RangeNoise(nlos_prob=0.1)).skeleton()
        == C.EnvConfig(noise=RangeNoise(nlos_prob=0.4)).skeleton()
    )


def test_params_are_float32_leaves():
    for cfg in (C.EnvConfig(), C.EnvConfig(noise="realistic", actuation="realistic"), C.EnvConfig(noise="randomized")):
        leaves = jax.tree.leaves(cfg.params())
        assert leaves and all(np.asarray(x).dtype == np.float32 and np.ndim(x) == 0 for x in leaves)
    p = C.EnvConfig(actuation=A.Actuation(lag=0.1, accel_max=2.0)).params().actuation
    gain, limits = A.step_limits(p, 0.1)
    assert float(gain) == pytest.approx(1 - np.exp(-1.0)) and float(limits[0]) == pytest.approx(0.2)
    assert np.isinf(float(limits[1])) and np.isinf(p.alpha_max)


def test_step_rejects_loss_bounds_for_params():
    env = C.EnvConfig()
    s = D.reset(jax.random.PRNGKey(0), env)
    with pytest.raises(ValueError, match="EnvParams"):
        D.step(s, jnp.zeros(2), env, env.loss_bounds())


@pytest.mark.slow
@settings(max_examples=12, deadline=None)
@given(
    kind=_NOISES,
    sigma=st.floats(0.0, 0.3),
    v_max=st.floats(0.1, 1.0),
    k_u=st.floats(0.0, 1.0),
    lag=st.floats(0.0, 0.5),
    slip=st.floats(0.0, 0.1),
    latency=st.integers(0, 1),
    seed=st.integers(0, 2**31 - 1),
)
def test_skeleton_with_params_is_the_config(kind, sigma, v_max, k_u, lag, slip, latency, seed):
    """Every number reaches the dynamics through params: the skeleton (whose numbers are None or
    canonical) plus params steps exactly as the full config does."""
    cfg = _config(kind, sigma, v_max, k_u, lag, slip, latency)
    sk, p = cfg.skeleton(), cfg.params()
    s_full = s_sk = D.reset(jax.random.PRNGKey(seed), cfg)
    np.testing.assert_array_equal(
        np.asarray(D.reset(jax.random.PRNGKey(seed), sk, p).history), np.asarray(s_full.history)
    )
    for i in range(4):
        a = jnp.array([np.sin(i + seed % 7), np.cos(2.0 * i)], jnp.float32)
        s_full, r1, c1 = D.step(s_full, a, cfg)
        s_sk, r2, c2 = D.step(s_sk, a, sk, p)
        for x, y in zip(jax.tree.leaves((s_full, r1, c1)), jax.tree.leaves((s_sk, r2, c2))):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


@pytest.mark.slow
def test_one_program_serves_every_number():
    """Changing σ, NLOS rates, limits or weights reuses the compiled rollout; only a new structure compiles."""
    motions = [scenario("circle", 0.85)]
    ctrl = evaluation.controller("SUL-IS")
    evaluation.rollout_cells(ctrl, motions, 4, duration=1.0)
    before = rollouts._rollout._cache_size()
    for noise in (RangeNoise(sigma=0.1), RangeNoise(sigma=0.01)):
        evaluation.rollout_cells(evaluation.controller("SUL-IS", noise), motions, 4, duration=1.0)
    assert rollouts._rollout._cache_size() == before
    evaluation.rollout_cells(evaluation.controller("SUL-IS", RangeNoise(nlos_prob=0.1)), motions, 4, duration=1.0)
    assert rollouts._rollout._cache_size() == before + 1  # NLOS draws more uniforms: a new structure


@pytest.mark.slow
def test_batched_sweep_matches_one_at_a_time():
    """A σ sweep in one program (params batched along the realizations) equals separate runs, and
    the error grows with σ."""
    ctrl = evaluation.controller("AUL-IS")
    sigmas = [0.02, 0.05, 0.1]
    cfgs = [dataclasses.replace(ctrl.env, noise=RangeNoise(sigma=s)) for s in sigmas]
    n = 16
    keys = jax.random.split(jax.random.PRNGKey(1), n)
    motion = scenario("line", 0.85, 5.0)
    batch = jax.tree.map(lambda x: jnp.repeat(x[None], n * len(sigmas), axis=0), motion)
    sweep = params.stack([c.params() for c in cfgs], repeat=n)
    np.testing.assert_array_equal(np.asarray(sweep.noise.sigma), np.repeat(np.float32(sigmas), n))
    r = evaluation.rollout_batch(ctrl, batch, jnp.tile(keys, (len(sigmas), 1)), 5.0, env_params=sweep)
    err = np.asarray(r.error).reshape(len(sigmas), n, -1)
    for i, c in enumerate(cfgs):
        one = evaluation.rollout_batch(ctrl._replace(env=c), jax.tree.map(lambda x: x[:n], batch), keys, 5.0)
        np.testing.assert_allclose(err[i], np.asarray(one.error), atol=1e-5)
    means = err.mean(axis=(1, 2))
    assert means[0] < means[1] < means[2]


def test_sweep_params_are_checked():
    ctrl = evaluation.controller("SUL-IS")
    motion = jax.tree.map(lambda x: x[None], scenario("front", 0.85, 1.0))
    keys = jax.random.split(jax.random.PRNGKey(0), 1)
    with pytest.raises(ValueError, match="structure"):
        evaluation.rollout_batch(ctrl, motion, keys, 1.0, env_params=C.EnvConfig(noise="realistic").params())
    with pytest.raises(ValueError, match="EnvParams"):
        evaluation.rollout_batch(ctrl, motion, keys, 1.0, env_params={"sigma": 0.1})
    with pytest.raises(ValueError, match="entries"):
        evaluation.rollout_batch(ctrl, motion, keys, 1.0, env_params=params.stack([ctrl.env.params()] * 3))


@pytest.mark.slow
def test_vary_draws_every_number_per_episode():
    """Domain randomisation through the params pytree: each episode draws its own numbers
    between the config's and ``vary``'s; the step uses them."""
    cfg = C.EnvConfig(v_max=0.3, k_u=0.1, vary=C.EnvConfig(v_max=0.7, k_u=0.3, actuation="realistic"))
    assert cfg.actuated and cfg.slipping
    states = jax.vmap(lambda k: D.reset(k, cfg))(jax.random.split(jax.random.PRNGKey(0), 4000))
    v = np.asarray(states.params.v_max)
    assert 0.3 <= v.min() < 0.32 and 0.68 < v.max() <= 0.7 and abs(v.mean() - 0.5) < 0.01
    assert abs(np.mean(np.asarray(states.params.k_u)) - 0.2) < 0.005
    limited = np.isfinite(np.asarray(states.params.actuation.accel_max))  # unlimited at one end: either end
    assert 0.45 < limited.mean() < 0.55 and np.allclose(np.asarray(states.params.actuation.accel_max)[limited], 1.0)
    late = np.asarray(states.params.actuation.latency) >= 0.5
    assert 0.45 < late.mean() < 0.55
    moved, _, _ = jax.vmap(lambda s: D.step(s, jnp.array([1.0, 0.0]), cfg))(states)
    x = np.asarray(moved.pose[:, 0])
    assert np.all(x[late] == 0.0) and np.all(x[~late] > 0)  # a late command is executed next step
    assert np.all(x <= 0.1 * v * 1.2)  # at most t_s·v_max, up to the (≤ 3 %) wheel slip


def test_vary_checks_structure_and_round_trips():
    with pytest.raises(ValueError, match="anchors"):
        C.EnvConfig(vary=C.EnvConfig(anchors="EQ"))
    with pytest.raises(ValueError, match="kind of ranging model"):
        C.EnvConfig(vary=C.EnvConfig(noise="realistic"))
    with pytest.raises(ValueError, match="must not vary itself"):
        C.EnvConfig(vary=C.EnvConfig(vary=C.EnvConfig()))
    with pytest.raises(ValueError, match="command_history"):
        C.EnvConfig(vary=C.EnvConfig(command_history=2))
    cfg = C.EnvConfig(noise="realistic", vary=C.EnvConfig(noise=RealisticNoise(sigma=0.1, dropout_prob=0.1)))
    assert C.EnvConfig.from_dict(cfg.to_dict()) == cfg
    assert D.reset(jax.random.PRNGKey(0), C.EnvConfig()).params is None  # no vary: nothing drawn, nothing stored


@pytest.mark.slow
def test_vary_over_the_period_keeps_each_episodes_lag_and_limits_physical():
    """An episode that draws its own t_s executes the lag and acceleration limit it drew at
    that t_s: one period's speed change is at most accel_max·t_s, whatever t_s was drawn."""
    drive = A.Actuation(lag=0.0, accel_max=1.0, alpha_max=4.0)
    cfg = C.EnvConfig(t_s=0.05, actuation=drive, vary=C.EnvConfig(t_s=0.2, actuation=drive))
    states = jax.vmap(lambda k: D.reset(k, cfg))(jax.random.split(jax.random.PRNGKey(0), 512))
    moved, _, _ = jax.vmap(lambda s: D.step(s, jnp.array([1.0, 0.0]), cfg))(states)
    t_s = np.asarray(states.params.t_s)
    v = np.asarray(moved.velocity[:, 0])
    assert t_s.min() < 0.07 and t_s.max() > 0.18
    np.testing.assert_allclose(v, np.minimum(1.0 * t_s, 0.5), rtol=1e-5)  # 1 m/s² over each episode's own period


def test_vary_must_keep_the_tagbot():
    with pytest.raises(ValueError, match="motion"):
        C.EnvConfig(vary=C.EnvConfig(motion=scenario("line", 0.85)))
