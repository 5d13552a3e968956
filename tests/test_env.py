import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxuwb as ju
from jaxuwb.learning.env import FreshAutoResetWrapper, UWBEnv, wrap_for_training
from jaxuwb.sensing.noise import RangeNoise
from jaxuwb.sensing.ranging import measure, perturb
from jaxuwb.sim import config as C
from jaxuwb.sim import dynamics as D
from jaxuwb.sim import reward as R
from jaxuwb.sim import scenarios as S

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


def test_reward_branches():
    b = CFG.loss_bounds()
    zero = jnp.zeros(2)
    # front sector at the loss minimum, no effort: r = 1
    r, col = R.reward(jnp.array(b.argmin, jnp.float32), zero, CFG)
    assert float(r) == pytest.approx(1.0, abs=1e-5) and not bool(col)
    # front sector elsewhere: r = 1 − ℓ_s − k_u·r_u
    p = jnp.array([1.5, 0.5])
    a = jnp.array([0.6, 0.8])  # ‖a‖ = 1 → r_u = 0.5
    ell_s = float(ju.scaled_loss(p, CFG.anchor_array, b))
    r, col = R.reward(p, a, CFG)
    assert float(r) == pytest.approx(max(0.0, 1 - ell_s) - 0.1 * 0.5, abs=1e-5)
    # outside the sector (behind, and in front but |γ| ≥ π/4): only the effort penalty
    for q in (jnp.array([-1.0, 0.0]), jnp.array([0.5, 0.6])):
        r, col = R.reward(q, a, CFG)
        assert float(r) == pytest.approx(-0.05, abs=1e-6) and not bool(col)
    # collision: −k_c and done
    r, col = R.reward(jnp.array([0.2, 0.1]), a, CFG)
    assert float(r) == -10.0 and bool(col)
    env = UWBEnv(dataclasses.replace(CFG, motion=S.Scenario("front", 0.36)))
    s = env.step(env.reset(jax.random.PRNGKey(0)), jnp.array([1.0, 0.0]))  # drives into the tag
    assert float(s.done) == 1.0 and float(s.reward) == -10.0 and float(s.metrics["collision"]) == 1.0


def test_no_termination_in_evaluation_mode():
    env = UWBEnv(dataclasses.replace(CFG, motion=S.Scenario("front", 0.36), terminate_on_collision=False))
    s = env.step(env.reset(jax.random.PRNGKey(0)), jnp.array([1.0, 0.0]))
    assert float(s.done) == 0.0 and float(s.metrics["collision"]) == 1.0


def rollout(env, key, n_envs, n_steps):
    def run(key):
        k_reset, k_act = jax.random.split(key)
        state = env.reset(jax.random.split(k_reset, n_envs))
        actions = jax.random.uniform(k_act, (n_steps, n_envs, 2), minval=-1, maxval=1)

        def body(s, a):
            s = env.step(s, a)
            return s, (s.obs, s.reward, s.done, s.pipeline_state.motion.origin)

        return jax.lax.scan(body, state, actions)

    return jax.jit(run)(key)


@pytest.mark.parametrize("n", [64, 256])  # ≤ GATHER_ABOVE: reset-all-and-select; above: gather in a loop
def test_fresh_auto_resets(n):
    env = wrap_for_training(UWBEnv(dataclasses.replace(CFG, episode_steps=20)))
    k_reset = jax.random.split(jax.random.PRNGKey(0))[0]  # as rollout() draws it
    first = np.asarray(env.reset(jax.random.split(k_reset, n)).pipeline_state.motion.origin)
    _, (_, _, done, origin) = rollout(env, jax.random.PRNGKey(0), n, 45)
    done, origin = np.asarray(done).astype(bool), np.asarray(origin)
    # synchronised ends (step 20, 40): every env gets a new spawn (for n = 256: 16 gathers of 16)
    assert done[19].all() and done[39].all()
    # the state returned with done = 1 already holds the next episode
    assert np.all(np.linalg.norm(origin[19] - first, axis=1) > 1e-4)
    assert np.all(np.linalg.norm(origin[39] - origin[19], axis=1) > 1e-4)
    # envs that do not end keep their spawn
    alive = ~done[:19].any(0)
    np.testing.assert_allclose(origin[18][alive], first[alive], atol=1e-6)


@pytest.mark.parametrize("n", [64, 256])
def test_fresh_auto_resets_few_at_a_time(n):
    """Collisions end single envs: exactly those are reset, on both paths."""
    assert 64 <= FreshAutoResetWrapper.GATHER_ABOVE < 256
    cfg = dataclasses.replace(CFG, motion=S.TrainingMotion(spawn=(0.36, 0.6)))
    env = wrap_for_training(UWBEnv(cfg))
    _, (_, reward, done, origin) = rollout(env, jax.random.PRNGKey(3), n, 60)
    done, origin = np.asarray(done).astype(bool), np.asarray(origin)
    counts = done.sum(1)
    assert counts.sum() > 0 and 0 < counts.max() < n
    steps, envs = np.nonzero(done[1:])
    moved = np.linalg.norm(origin[steps + 1, envs] - origin[steps, envs], axis=1)
    assert np.all(moved > 1e-4)
    quiet = ~done[1:]
    np.testing.assert_array_equal(origin[1:][quiet], origin[:-1][quiet])


def test_long_random_rollout_is_finite_and_reproducible():
    env = wrap_for_training(UWBEnv())
    out1 = rollout(env, jax.random.PRNGKey(7), 100, 1000)  # 10^5 steps
    for leaf in jax.tree.leaves(out1[1]):
        assert np.all(np.isfinite(np.asarray(leaf)))
    out2 = rollout(env, jax.random.PRNGKey(7), 100, 1000)
    for a, b in zip(jax.tree.leaves(out1), jax.tree.leaves(out2)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    out3 = rollout(env, jax.random.PRNGKey(8), 100, 10)
    assert not np.array_equal(np.asarray(out3[1][0]), np.asarray(out1[1][0][:10]))


def test_nlos_bias_is_positive_with_given_rate():
    noise = RangeNoise(sigma=0.0, nlos_prob=0.2, nlos_bias=0.5)
    d = np.asarray(measure(jax.random.PRNGKey(0), jnp.ones(3), noise, (20000, 3))) - 1.0
    assert d.min() >= 0.0
    assert (d > 0).mean() == pytest.approx(0.2, abs=0.01)
    assert d[d > 0].mean() == pytest.approx(0.5, rel=0.05)
    env = UWBEnv(dataclasses.replace(CFG, noise=noise, motion=S.Scenario("front", 1.0)))
    s = env.reset(jax.random.PRNGKey(0))
    assert np.all(np.isfinite(np.asarray(s.obs)))


def test_threefry_bits_equal_jax_random_bits():
    from jaxuwb.sim.threefry import bits

    for seed in (0, 1, 12345, 2**31 - 1):
        key = jax.random.PRNGKey(seed)
        for n in (1, 2, 5, 16, 33):
            np.testing.assert_array_equal(np.asarray(bits(key, n)), np.asarray(jax.random.bits(key, (n,))))
    np.testing.assert_array_equal(
        jax.jit(jax.vmap(lambda k: bits(k, 7)))(jax.random.split(jax.random.PRNGKey(3), 4)),
        jax.vmap(lambda k: jax.random.bits(k, (7,)))(jax.random.split(jax.random.PRNGKey(3), 4)),
    )
    with pytest.raises(ValueError, match="raw threefry key"):
        bits(jnp.zeros(3, jnp.uint32), 4)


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


def test_perturb_checks_its_draws():
    with pytest.raises(ValueError, match="uniforms per range"):
        perturb(jnp.full((1, 3), 0.5), jnp.ones(3), RangeNoise(nlos_prob=0.1))
    # u = 1/2 is zero noise; the Gaussian part is jax.random.normal's transform
    np.testing.assert_allclose(perturb(jnp.full((1, 3), 0.5), jnp.ones(3), RangeNoise()), np.ones(3), atol=1e-6)
    key = jax.random.PRNGKey(4)
    np.testing.assert_allclose(
        measure(key, jnp.zeros(1000), RangeNoise(sigma=1.0)),
        np.maximum(np.asarray(jax.random.normal(key, (1000,))), 0.0),
        rtol=1e-6,
        atol=1e-7,
    )


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(t_s=-0.1),
        dict(t_s=0.0),
        dict(history=0),
        dict(d_m=0.0),
        dict(d_m=-1.0),
        dict(v_max=0.0),
        dict(episode_steps=0),
        dict(anchors="XX"),
        dict(anchors=((0, 0), (1, 0), (2, 0))),
        dict(k_u=-1.0),
    ],
)
def test_invalid_config_rejected(kwargs):
    with pytest.raises(ValueError):
        C.EnvConfig(**kwargs)


def test_invalid_noise_and_scenario_rejected():
    with pytest.raises(ValueError):
        RangeNoise(sigma=-0.1)
    with pytest.raises(ValueError):
        RangeNoise(nlos_prob=1.5)
    with pytest.raises(ValueError, match="valid"):
        C.EnvConfig(motion=S.Scenario("nowhere", 1.0))


def test_wrong_action_shape():
    env = UWBEnv()
    s = env.reset(jax.random.PRNGKey(0))
    with pytest.raises(ValueError, match="shape"):
        env.step(s, jnp.zeros(3))


def test_wrapper_arguments():
    with pytest.raises(ValueError):
        wrap_for_training(UWBEnv(), episode_length=0)
    with pytest.raises(ValueError, match="randomize"):
        wrap_for_training(UWBEnv(), randomization_fn=lambda sys: sys)


def test_custom_layout_config():
    cfg = C.EnvConfig(anchors=((0.2, 0.2), (0.2, -0.2), (-0.2, -0.2), (-0.2, 0.2)), history=4)
    env = UWBEnv(cfg)
    assert env.observation_size == 4 * 4 + 3
    s = env.step(env.reset(jax.random.PRNGKey(0)), jnp.zeros(2))
    assert s.obs.shape == (19,)


def test_usable_as_brax_sac_wrap_env_fn():
    """A few SAC iterations through Brax's own trainer with our wrapper: finite eval rewards."""
    from brax.training.agents.sac import train as sac

    seen = []
    sac.train(
        environment=UWBEnv(),
        num_timesteps=600,
        episode_length=50,
        num_envs=4,
        batch_size=16,
        min_replay_size=64,
        max_replay_size=2000,
        num_evals=2,
        num_eval_envs=2,
        seed=0,
        wrap_env_fn=wrap_for_training,
        progress_fn=lambda step, m: seen.append(float(m["eval/episode_reward"])),
    )
    assert len(seen) == 2 and all(np.isfinite(seen))
