"""The realistic ranging model (issue 10): named selection, each effect, and the paper model untouched."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxuwb.assessment import evaluation
from jaxuwb.sensing.noise import BIAS_TABLE_M, RangeNoise, RealisticNoise
from jaxuwb.sensing.ranging import line_of_sight_blocked, perturb_realistic
from jaxuwb.sim import actuation as A
from jaxuwb.sim import config as C
from jaxuwb.sim import dynamics as D
from jaxuwb.sim.scenarios import custom

QUIET = RealisticNoise(
    sigma=0.0, sigma_short=0.0, bias_scale=0.0, offset_sigma=0.0, shadow_prob=0.0, outlier_prob=0.0, dropout_prob=0.0
)


def test_models_by_name():
    assert C.EnvConfig(noise="realistic").noise == RealisticNoise()
    assert C.EnvConfig(noise="PAPER").noise == RangeNoise() == C.EnvConfig().noise
    with pytest.raises(ValueError, match="paper, realistic"):
        C.EnvConfig(noise="fancy")
    for bad in (
        dict(sigma=-1.0),
        dict(dropout_prob=1.5),
        dict(short_range=0.0),
        dict(sequential=None),
        dict(outlier_mean=np.nan),
    ):
        with pytest.raises(ValueError):
            RealisticNoise(**bad)
    env = C.EnvConfig(noise=RealisticNoise(outlier_prob=0.1))
    assert C.EnvConfig.from_dict(env.to_dict()) == env


def test_paper_model_is_the_published_formula():
    """Under the paper's noise a step's ranges are exactly true + σ·N(u) from that step's uniforms."""
    from jaxuwb.sensing.ranging import gauss

    env = C.EnvConfig()
    s = D.reset(jax.random.PRNGKey(3), env)
    assert not np.any(np.asarray(s.offsets)) and not np.any(np.asarray(s.dropped))
    _, u = D.draw(s.key, 3)
    s2, _, _ = D.step(s, jnp.array([0.2, 0.1]), env)
    true = jnp.linalg.norm(s2.tag - jnp.asarray(env.anchor_array, jnp.float32), axis=-1)
    np.testing.assert_array_equal(np.asarray(s2.history[0]), np.asarray(jnp.maximum(true + 0.05 * gauss(u), 0.0)))


def test_bias_and_sigma_follow_distance():
    d = jnp.full((200_000,), 0.5, jnp.float32)
    u = jax.random.uniform(jax.random.PRNGKey(0), (6, d.shape[0]))
    model = RealisticNoise(offset_sigma=0.0, shadow_prob=0.0, outlier_prob=0.0, dropout_prob=0.0)
    out, valid = perturb_realistic(u, d, jnp.zeros(d.shape, bool), jnp.zeros(d.shape), model)
    err = np.asarray(out - d)
    assert err.mean() == pytest.approx(0.3 * BIAS_TABLE_M[1][1], abs=1e-3)
    assert err.std() == pytest.approx(0.05 + 0.10 * np.exp(-0.5 / 0.25), rel=0.02)
    assert bool(np.all(np.asarray(valid)))


def test_outliers_shadowing_and_dropouts():
    n = 200_000
    d = jnp.full((n,), 1.0, jnp.float32)
    u = jax.random.uniform(jax.random.PRNGKey(1), (6, n))
    m = RealisticNoise(
        sigma=0.0,
        sigma_short=0.0,
        bias_scale=0.0,
        shadow_prob=0.5,
        shadow_mean=0.3,
        outlier_prob=0.02,
        dropout_prob=0.005,
    )
    clear, valid = perturb_realistic(u, d, jnp.zeros(n, bool), jnp.zeros(n), m)
    shadow, _ = perturb_realistic(u, d, jnp.ones(n, bool), jnp.zeros(n), m)
    excess_clear = np.asarray(clear - d)
    assert np.all(excess_clear >= 0) and (excess_clear > 0).mean() == pytest.approx(0.02, rel=0.05)
    assert excess_clear[excess_clear > 0].mean() == pytest.approx(1.0, rel=0.05)
    extra = np.asarray(shadow - clear)
    assert (extra > 0).mean() == pytest.approx(0.5, rel=0.02) and extra[extra > 0].mean() == pytest.approx(
        0.3, rel=0.03
    )
    assert 1 - np.asarray(valid).mean() == pytest.approx(0.005, rel=0.1)


def test_line_of_sight_through_the_footprint():
    a = jnp.asarray(C.EnvConfig().anchor_array, jnp.float32)  # front pair at x = 0.14, rear at x = −0.14
    behind = line_of_sight_blocked(jnp.broadcast_to(jnp.array([-1.0, 0.0]), (3, 2)), a)
    ahead = line_of_sight_blocked(jnp.broadcast_to(jnp.array([1.0, 0.0]), (3, 2)), a)
    assert np.asarray(behind).tolist() == [True, True, False]
    assert np.asarray(ahead).tolist() == [False, False, True]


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


def test_evaluation_takes_the_model_by_name():
    paper = evaluation.evaluate("AUL-IS", "line", 0.85, n_realizations=20)
    real = evaluation.evaluate("AUL-IS", "line", 0.85, n_realizations=20, noise="realistic")
    assert real.mu_cm > paper.mu_cm and np.isfinite(real.mu_cm)
    assert evaluation.controller("aul-is", "realistic").env.noise == RealisticNoise()
    assert evaluation.controller("AUL-IS").env.noise == RangeNoise()
    with pytest.raises(ValueError, match="paper, realistic"):
        evaluation.evaluate("AUL-IS", "line", 0.85, n_realizations=2, noise="nope")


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


def test_actuation_by_name_and_in_evaluation():
    assert C.EnvConfig(actuation="realistic").actuation == A.ACTUATIONS["realistic"]
    with pytest.raises(ValueError, match="ideal, realistic"):
        C.EnvConfig(actuation="wobbly")
    for bad in (dict(latency=2), dict(slip=-0.1), dict(lag=np.inf)):
        with pytest.raises(ValueError):
            A.Actuation(**bad)
    env = C.EnvConfig(actuation="realistic", noise="realistic")
    assert C.EnvConfig.from_dict(env.to_dict()) == env
    r = evaluation.evaluate("AUL-IS", "circle", 0.85, n_realizations=10, actuation="realistic")
    assert np.isfinite(r.mu_cm) and r.collision_fraction == 0.0


def test_randomized_noise_draws_numbers_per_episode_within_bounds():
    from jaxuwb.sensing.noise import REALISTIC_FIELDS, RandomizedNoise

    env = C.EnvConfig(noise="randomized")
    model = env.noise
    vecs = np.stack([np.asarray(D.reset(jax.random.PRNGKey(k), env).episode_noise) for k in range(64)])
    lo = np.array([getattr(model.low, f) for f in REALISTIC_FIELDS])
    hi = np.array([getattr(model.high, f) for f in REALISTIC_FIELDS])
    assert np.all(vecs >= lo - 1e-6) and np.all(vecs <= hi + 1e-6)
    varied = hi > lo
    assert np.all(vecs[:, varied].std(0) > 0.2 * (hi - lo)[varied])  # spread over the range, not stuck
    s = D.reset(jax.random.PRNGKey(0), env)
    s2, _, _ = D.step(s, jnp.zeros(2), env)
    np.testing.assert_array_equal(
        np.asarray(s2.episode_noise), np.asarray(s.episode_noise)
    )  # constant within an episode
    assert np.all(np.isfinite(np.asarray(s2.history)))
    with pytest.raises(ValueError, match="low <= high"):
        RandomizedNoise(low=RealisticNoise(sigma=0.2), high=RealisticNoise(sigma=0.1))
    assert C.EnvConfig.from_dict(env.to_dict()) == env


def test_robust_preset():
    from jaxuwb.learning.training import ROBUST_MOTION, TrainConfig
    from jaxuwb.sensing.noise import RandomizedNoise

    cfg = TrainConfig.preset("robust")
    assert isinstance(cfg.env.noise, RandomizedNoise) and cfg.env.actuation == A.Actuation()
    assert cfg.env.motion == ROBUST_MOTION and ROBUST_MOTION.spawn == (0.6, 2.5)
    peak = 2 * np.pi * ROBUST_MOTION.frequency[1] * ROBUST_MOTION.amplitude[1]
    assert np.hypot(peak, peak) <= 0.45
    assert cfg.env.loss_bounds().argmin[0] == pytest.approx(C.ALIGNED_HOLD_DISTANCE, abs=0.011)
