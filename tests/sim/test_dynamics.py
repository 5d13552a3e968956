"""Tests of ``jaxuwb.sim.dynamics``."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxuwb.learning.env import UWBEnv, wrap_for_training
from jaxuwb.sensing.noise import RealisticNoise
from jaxuwb.sim import config as C
from jaxuwb.sim import dynamics as D
from jaxuwb.sim.scenarios import custom
from tests.helpers import brax_rollout

CFG = C.EnvConfig()


def test_sizes_and_observation_layout():
    env = UWBEnv()
    assert env.observation_size == 33 and env.action_size == 2
    s = env.reset(jax.random.PRNGKey(0))
    assert s.obs.shape == (33,)
    es = s.pipeline_state
    np.testing.assert_allclose(s.obs[30:32], es.tag)
    assert s.obs[32] == 0.0
    # at reset every history slot holds the first reading
    hist = np.asarray(s.obs[:30]).reshape(10, 3)
    np.testing.assert_array_equal(hist, np.broadcast_to(hist[0], (10, 3)))
    true = np.linalg.norm(np.asarray(es.tag) - CFG.anchor_array, axis=1)
    assert np.all(np.abs(hist[0] - true) < 0.3)


def test_history_newest_first():
    env = UWBEnv()
    s = env.reset(jax.random.PRNGKey(1))
    readings = [np.asarray(s.obs[:3])]
    for _ in range(4):
        s = env.step(s, jnp.array([0.3, -0.2]))
        readings.append(np.asarray(s.obs[:3]))
    hist = np.asarray(s.obs[:30]).reshape(10, 3)
    np.testing.assert_array_equal(hist[:5], np.array(readings[::-1]))
    np.testing.assert_array_equal(hist[5:], np.broadcast_to(readings[0], (5, 3)))


def test_the_actor_sees_its_last_commands_newest_first():
    """With ``command_history`` K the actor observation is the ranges, then the last K actions as
    the robot executes them (clipped, NaN as 0), newest first, zeros at reset; the critic's
    privileged tail follows; K = 0 is the ranges alone."""
    cfg = C.EnvConfig(command_history=3)
    assert cfg.actor_observation_size == 36 and cfg.observation_size == 39
    env = UWBEnv(cfg)
    s = env.reset(jax.random.PRNGKey(2))
    np.testing.assert_array_equal(s.obs[30:36], np.zeros(6))
    actions = [[0.3, -0.2], [2.0, np.nan], [-0.5, -4.0], [0.1, 0.9]]
    for a in actions:
        s = env.step(s, jnp.array(a, jnp.float32))
    seen = np.array([[0.1, 0.9], [-0.5, -1.0], [1.0, 0.0]], np.float32)
    np.testing.assert_array_equal(np.asarray(s.obs[30:36]).reshape(3, 2), seen)
    es = s.pipeline_state
    np.testing.assert_array_equal(D.actor_observation(es, cfg), s.obs[:36])
    np.testing.assert_array_equal(s.obs[:30], np.asarray(es.history).reshape(-1))
    np.testing.assert_allclose(s.obs[36:38], es.tag)
    plain = D.reset(jax.random.PRNGKey(2), CFG)
    assert plain.commands.shape == (0, 2) and D.actor_observation(plain, CFG).shape == (30,)


def test_unicycle_matches_hand_computed_trajectory():
    pose = jnp.zeros(3)
    # 10 steps straight at full speed: 0.5 m/s · 0.1 s · 10 = 0.5 m along x
    for _ in range(10):
        pose = D.unicycle(pose, jnp.array([1.0, 0.0]), CFG)
    np.testing.assert_allclose(pose, [0.5, 0.0, 0.0], atol=1e-6)
    # turn in place: ω = 0.5·2 rad/s for 0.1 s → +0.1 rad per step, position fixed
    pose = D.unicycle(pose, jnp.array([0.0, 0.5]), CFG)
    np.testing.assert_allclose(pose, [0.5, 0.0, 0.1], atol=1e-6)
    # Euler step uses the heading before the update
    pose = D.unicycle(pose, jnp.array([0.4, 0.0]), CFG)
    np.testing.assert_allclose(pose, [0.5 + 0.02 * np.cos(0.1), 0.02 * np.sin(0.1), 0.1], atol=1e-6)
    # actions are clipped to [-1, 1]
    np.testing.assert_allclose(D.unicycle(jnp.zeros(3), jnp.array([5.0, -7.0]), CFG), [0.05, 0.0, -0.2], atol=1e-6)


@pytest.mark.slow
def test_long_random_rollout_is_finite_and_reproducible():
    env = wrap_for_training(UWBEnv())
    out1 = brax_rollout(env, jax.random.PRNGKey(7), 100, 1000)  # 10^5 steps
    for leaf in jax.tree.leaves(out1[1]):
        assert np.all(np.isfinite(np.asarray(leaf)))
    out2 = brax_rollout(env, jax.random.PRNGKey(7), 100, 1000)
    for a, b in zip(jax.tree.leaves(out1), jax.tree.leaves(out2)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    out3 = brax_rollout(env, jax.random.PRNGKey(8), 100, 10)
    assert not np.array_equal(np.asarray(out3[1][0]), np.asarray(out1[1][0][:10]))


def test_draw_gives_uniforms_and_a_new_key():
    key = jax.random.PRNGKey(0)
    k1, u = D.draw(key, 20000)
    u = np.asarray(u)
    assert u.shape == (20000,) and u.min() >= 0.0 and u.max() < 1.0
    assert abs(u.mean() - 0.5) < 0.01 and abs(u.std() - np.sqrt(1 / 12)) < 0.01
    assert k1.dtype == jnp.uint32 and k1.shape == (2,) and not np.array_equal(k1, key)
    k2, u2 = D.draw(k1, 20000)
    assert not np.array_equal(k2, k1) and abs(np.corrcoef(u, np.asarray(u2))[0, 1]) < 0.03
    np.testing.assert_array_equal(D.draw(key, 5)[1], u[:5])  # a prefix of the same stream


def test_wrong_action_shape():
    env = UWBEnv()
    s = env.reset(jax.random.PRNGKey(0))
    with pytest.raises(ValueError, match="shape"):
        env.step(s, jnp.zeros(3))


QUIET = RealisticNoise(
    sigma=0.0, sigma_short=0.0, bias_scale=0.0, offset_sigma=0.0, shadow_prob=0.0, outlier_prob=0.0, dropout_prob=0.0
)


@pytest.mark.slow
def test_dropped_ranges_hold_the_last_valid_value():
    env = C.EnvConfig(noise=RealisticNoise(dropout_prob=0.3))
    s = D.reset(jax.random.PRNGKey(2), env)
    seen = 0
    for _ in range(40):
        prev = np.asarray(s.history[0])
        s, _, _ = D.step(s, jnp.zeros(2), env)
        dropped = np.asarray(s.dropped)
        np.testing.assert_array_equal(np.asarray(s.history[0])[dropped], prev[dropped])
        seen += dropped.sum()
    assert seen > 0


def test_sequential_ranging_times():
    """With every error off, anchor k's range is the true range at (k + 1)/N of the step."""
    from jaxuwb.sim.scenarios import tag_position

    motion = custom((1.0, 0.0), waypoints=[(0.0, 0.0), (3.0, 0.0)], times=[0.0, 3.0])  # +x at 1 m/s
    env = C.EnvConfig(noise=QUIET)
    s = D.reset_with_motion(jax.random.PRNGKey(0), motion, env)
    s, _, _ = D.step(s, jnp.zeros(2), env)
    a = env.anchor_array
    for k in range(3):
        p = np.asarray(tag_position(motion, jnp.float32((k + 1) / 3 * 0.1)))
        assert float(s.history[0][k]) == pytest.approx(np.linalg.norm(p - a[k]), abs=1e-6)
    together = C.EnvConfig(noise=RealisticNoise(**{**QUIET.__dict__, "sequential": False}))
    s = D.reset_with_motion(jax.random.PRNGKey(0), motion, together)
    s, _, _ = D.step(s, jnp.zeros(2), together)
    np.testing.assert_allclose(np.asarray(s.history[0]), np.linalg.norm(np.asarray(s.tag) - a, axis=1), atol=1e-6)


def test_offsets_are_constant_over_an_episode_and_fresh_per_episode():
    env = C.EnvConfig(noise="realistic")
    s1, s2 = D.reset(jax.random.PRNGKey(0), env), D.reset(jax.random.PRNGKey(1), env)
    assert not np.allclose(np.asarray(s1.offsets), np.asarray(s2.offsets))
    s, _, _ = D.step(s1, jnp.zeros(2), env)
    np.testing.assert_array_equal(np.asarray(s.offsets), np.asarray(s1.offsets))


def test_soak_adversarial_actions_stay_finite():
    """≥ 10⁵ env steps with NaN, ±inf, huge and random actions: every observation and reward
    finite, NaN steps counted, episodes still reset fresh."""
    from jaxuwb.learning.env import UWBEnv, wrap_for_training

    n_envs, steps = 128, 800  # 102,400 env steps
    env = wrap_for_training(UWBEnv(C.EnvConfig(episode_steps=100)))
    key = jax.random.PRNGKey(7)

    @jax.jit
    def soak(key):
        state = env.reset(jax.random.split(key, n_envs))

        def body(s, k):
            k1, k2 = jax.random.split(k)
            a = jax.random.uniform(k1, (n_envs, 2), minval=-3, maxval=3)
            pick = jax.random.randint(k2, (n_envs, 2), 0, 5)
            a = jnp.select([pick == 0, pick == 1, pick == 2, pick == 3], [jnp.nan, jnp.inf, -jnp.inf, 1e30], a)
            s = env.step(s, a)
            ok = jnp.all(jnp.isfinite(s.obs)) & jnp.all(jnp.isfinite(s.reward))
            return s, (ok, s.metrics["nan_action"].sum(), s.obs[:, 30:32])

        _, (ok, nan_count, tags) = jax.lax.scan(body, state, jax.random.split(key, steps))
        return ok, nan_count, tags

    ok, nan_count, tags = soak(key)
    assert bool(np.all(np.asarray(ok)))
    assert 0 < int(np.asarray(nan_count).sum()) < n_envs * steps
    # episodes of 100 steps reset to fresh spawns: many distinct starting tag positions
    starts = np.asarray(tags)[99::100].reshape(-1, 2)
    assert len(np.unique(np.round(starts, 4), axis=0)) > 0.9 * len(starts)


def test_correlated_ranging_carries_its_state_through_the_steps():
    from jaxuwb.sensing.noise import MILUV

    cfg = C.EnvConfig(noise=MILUV)
    step = jax.jit(lambda s: D.step(s, jnp.zeros(2), cfg)[0])
    states = [D.reset(jax.random.PRNGKey(3), cfg)]
    for _ in range(40):
        states.append(step(states[-1]))
    err = np.stack([np.asarray(s.link_error) for s in states])  # (T, 2, N): drift, burst
    assert np.all(np.isfinite(err)) and np.any(err[:, 0] != 0) and np.any(err[:, 1] > 0)
    # a drift of τ = 3.3 s barely moves in 0.1 s: consecutive values are close, unlike white noise
    steps = np.abs(np.diff(err[:, 0], axis=0))
    assert steps.mean() < 0.35 * MILUV.drift_sigma
    # the white model's state stays zero and costs nothing in its stream
    white = D.reset(jax.random.PRNGKey(3), C.EnvConfig(noise=RealisticNoise()))
    assert white.link_error.shape == (2, 3) and not np.any(
        np.asarray(D.step(white, jnp.zeros(2), C.EnvConfig(noise=RealisticNoise()))[0].link_error)
    )


def test_a_proximity_ring_draws_apart_from_the_uwb_ranges():
    """The ring's reading comes from a stream of its own: the same key and actions give the same
    UWB ranges and poses with it or without it, and without it the state carries none."""
    from jaxuwb.sensing.proximity import ProximityRing

    ring = ProximityRing(sigma=0.0, miss_prob=0.0, spurious_prob=0.0)
    plain, ringed = C.EnvConfig(noise="realistic"), C.EnvConfig(noise="realistic", proximity=ring)
    a, b = D.reset(jax.random.PRNGKey(5), plain), D.reset(jax.random.PRNGKey(5), ringed)
    assert a.proximity is None and b.proximity.ranges.shape == (ring.n,)
    for _ in range(3):
        a, _, _ = D.step(a, jnp.array([0.3, 0.5]), plain)
        b, _, _ = D.step(b, jnp.array([0.3, 0.5]), ringed)
    np.testing.assert_array_equal(np.asarray(a.history), np.asarray(b.history))
    np.testing.assert_array_equal(np.asarray(a.pose), np.asarray(b.pose))
    from jaxuwb.sensing import proximity

    d, seen = proximity.surface_distance(ring, np.asarray(b.tag, np.float64))
    np.testing.assert_allclose(np.asarray(b.proximity.ranges), d, atol=1e-5)


def test_a_ring_with_latency_delivers_the_reading_taken_that_many_periods_before():
    """With ``latency_steps`` L the monitor's reading at step t is the one taken at t − L (nothing
    before the episode starts); the readings themselves are those of the ring without latency."""
    from jaxuwb.sensing.proximity import ProximityRing

    ring = ProximityRing(sigma=0.0, miss_prob=0.0, spurious_prob=0.0)
    fresh, late = C.EnvConfig(proximity=ring), C.EnvConfig(proximity=dataclasses.replace(ring, latency_steps=2))
    a, b = D.reset(jax.random.PRNGKey(3), fresh), D.reset(jax.random.PRNGKey(3), late)
    taken = [D.ring_reading(a, fresh)]
    assert not np.asarray(D.ring_reading(b, late).valid).any()
    for t in range(1, 6):
        a, _, _ = D.step(a, jnp.array([0.4, 1.0]), fresh)
        b, _, _ = D.step(b, jnp.array([0.4, 1.0]), late)
        taken.append(D.ring_reading(a, fresh))
        got = D.ring_reading(b, late)
        if t >= 2:
            np.testing.assert_array_equal(np.asarray(got.ranges), np.asarray(taken[t - 2].ranges))
        else:
            assert not np.asarray(got.valid).any()


def test_vary_draws_the_ring_numbers_per_episode_and_keeps_its_structure():
    """The ring's numbers are the episode's: ``vary`` draws each between its two rings (here the
    TagBot's radius and the range noise), and the ring's structure may not vary."""
    from jaxuwb.sensing.proximity import ProximityRing

    lo, hi = ProximityRing(sigma=0.0, tag_radius=0.05), ProximityRing(sigma=0.05, tag_radius=0.20)
    cfg = C.EnvConfig(proximity=lo, vary=C.EnvConfig(proximity=hi))
    drawn = [D.reset(jax.random.PRNGKey(k), cfg).params.proximity for k in range(8)]
    radii = np.array([float(d.tag_radius) for d in drawn])
    sigmas = np.array([float(d.sigma) for d in drawn])
    assert np.all((radii >= 0.05) & (radii <= 0.20)) and np.ptp(radii) > 0.02
    assert np.all((sigmas >= 0.0) & (sigmas <= 0.05)) and np.ptp(sigmas) > 0.005
    assert C.EnvConfig(proximity=lo).skeleton() == C.EnvConfig(proximity=hi).skeleton()
    with pytest.raises(ValueError, match="proximity ring's structure"):
        C.EnvConfig(proximity=lo, vary=C.EnvConfig(proximity=dataclasses.replace(hi, n=6)))
    with pytest.raises(ValueError, match="proximity ring's structure"):
        C.EnvConfig(proximity=lo, vary=C.EnvConfig())
