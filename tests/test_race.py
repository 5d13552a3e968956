"""The training race's one scoring (benchmarks.peers.scoring): the finish lines, and every peer's
actor read into jaxuwb's policy layout exactly (the peers' tests need the [bench] extra)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from benchmarks.peers.scoring import LINES, brax_layout
from jaxuwb.deploy.inference import mode_action

ACTOR, OBS = 30, 33


def _obs(n=16, seed=0):
    return np.random.default_rng(seed).uniform(0.2, 3.0, (n, OBS)).astype(np.float32)


def test_brax_layout_is_the_peers_mean_through_tanh():
    rng = np.random.default_rng(1)
    hidden = [(rng.normal(size=(ACTOR, 8)), rng.normal(size=8)), (rng.normal(size=(8, 8)), rng.normal(size=8))]
    mean = (rng.normal(size=(8, 2)), rng.normal(size=2))
    log_std = (rng.normal(size=(8, 2)), rng.normal(size=2))
    tree = brax_layout(hidden, (mean, log_std))
    assert [tree["params"][f"hidden_{i}"]["kernel"].shape for i in range(3)] == [(ACTOR, 8), (8, 8), (8, 4)]
    x = _obs()[:, :ACTOR].astype(np.float64)
    for k, b in hidden:
        x = np.maximum(x @ k + b, 0.0)
    ours = mode_action(tree, _obs()[:, :ACTOR])
    np.testing.assert_allclose(ours, np.tanh(x @ mean[0] + mean[1]), rtol=1e-5, atol=1e-5)


def test_finish_lines():
    early, converged = LINES["early"], LINES["converged"]
    assert early.env.objective == converged.env.objective == "geometry"
    assert early.reward == "paper" and converged.reward == "aligned"
    assert early.reached(270.0, None) and not early.reached(269.9, None)
    assert converged.reached(0.0, 0.095) and not converged.reached(300.0, 0.0951)
    assert not converged.reached(300.0, None)
    assert "9.5 cm" in converged.describe() and "270" in early.describe()


def test_sb3_actor_reads_the_ranges_and_converts_exactly():
    pytest.importorskip("stable_baselines3", reason="the [bench] extra")
    import torch
    from stable_baselines3 import SAC

    from benchmarks.peers import sb3
    from jaxuwb.learning.env import UWBEnv

    env = sb3.UWBGymEnv(UWBEnv(LINES["early"].env))
    model = SAC(sb3.asymmetric_sac_policy(ACTOR), env, policy_kwargs=dict(net_arch=[16, 16]), seed=0)
    obs = _obs()
    with torch.no_grad():
        theirs = model.actor(torch.as_tensor(obs), deterministic=True).numpy()
    np.testing.assert_allclose(mode_action(sb3.actor_params(model.actor), obs[:, :ACTOR]), theirs, atol=1e-5)
    changed = obs.copy()
    changed[:, ACTOR:] += 5.0  # the privileged state: the actor does not see it
    with torch.no_grad():
        np.testing.assert_array_equal(model.actor(torch.as_tensor(changed), deterministic=True).numpy(), theirs)


def test_sbx_actor_and_critic_are_split_and_convert_exactly():
    pytest.importorskip("sbx", reason="the [bench] extra")
    from benchmarks.peers import sbx

    actor_cls, critic_cls = sbx.asymmetric_classes(ACTOR)
    actor, critic = actor_cls(net_arch=(16, 16), action_dim=2), critic_cls(net_arch=(16, 16))
    obs = jnp.asarray(_obs())
    params = actor.init(jax.random.PRNGKey(0), obs)
    theirs = actor.apply(params, obs).mode()
    np.testing.assert_allclose(mode_action(sbx.actor_params(params, 2), obs[:, :ACTOR]), theirs, atol=1e-5)
    changed = obs.at[:, ACTOR:].add(5.0)
    np.testing.assert_array_equal(actor.apply(params, changed).mode(), theirs)
    q_params = critic.init(jax.random.PRNGKey(1), obs, theirs)
    q = critic.apply(q_params, obs, theirs)
    np.testing.assert_array_equal(critic.apply(q_params, obs.at[:, :ACTOR].add(5.0), theirs), q)  # no ranges
    assert not np.allclose(critic.apply(q_params, changed, theirs), q)


def test_rejax_actor_and_critic_are_split_and_convert_exactly():
    pytest.importorskip("rejax", reason="the [bench] extra")
    from rejax import SAC

    from benchmarks.peers import rejax
    from jaxuwb.learning.gymnax_view import GymnaxView

    view = GymnaxView(LINES["early"].env)
    algo = rejax.asymmetric(SAC.create(env=view, env_params=view.default_params, hidden_layer_sizes=(16, 16)), ACTOR)
    obs = jnp.asarray(_obs())
    key = jax.random.PRNGKey(0)
    params = algo.actor.init(key, obs, key)
    # nearly no spread: a sample is the mean through tanh
    inner = params["params"]["inner"]
    inner["action_log_std"]["bias"] = jnp.full(2, -9.0)
    inner["action_log_std"]["kernel"] = jnp.zeros_like(inner["action_log_std"]["kernel"])
    theirs = algo.actor.apply(params, obs, key, method="act")
    np.testing.assert_allclose(mode_action(rejax.actor_params(params, 2), obs[:, :ACTOR]), theirs, atol=1e-3)
    np.testing.assert_array_equal(algo.actor.apply(params, obs.at[:, ACTOR:].add(5.0), key, method="act"), theirs)
    q_params = algo.critic.init(key, obs, theirs)
    q = algo.critic.apply(q_params, obs, theirs)
    np.testing.assert_array_equal(algo.critic.apply(q_params, obs.at[:, :ACTOR].add(5.0), theirs), q)
