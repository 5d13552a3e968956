"""Tests of ``jaxuwb.learning.networks``."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxuwb.learning.training import make_networks


def test_normalized_observations_are_rejected_with_sliced_networks():
    from brax.training.acme import running_statistics

    from jaxuwb.learning.training import make_networks

    with pytest.raises(ValueError, match="normalize_observations"):
        make_networks(33, 2, running_statistics.normalize, actor_size=30)


@pytest.mark.slow
def test_factory_isolates_slices():
    nets = make_networks(33, 2, actor_size=30)
    kp, kq, ko = jax.random.split(jax.random.PRNGKey(0), 3)
    pp, qp = nets.policy_network.init(kp), nets.q_network.init(kq)
    obs = jax.random.normal(ko, (8, 33))
    act = jnp.tanh(obs[:, :2])
    other_priv = obs.at[:, 30:].set(jax.random.normal(kq, (8, 3)))
    other_actor = obs.at[:, :30].set(jax.random.normal(kp, (8, 30)))
    pol = lambda o: nets.policy_network.apply(None, pp, o)  # noqa: E731
    q = lambda o: nets.q_network.apply(None, qp, o, act)  # noqa: E731
    np.testing.assert_array_equal(pol(obs), pol(other_priv))
    np.testing.assert_array_equal(q(obs), q(other_actor))
    # and each does read its own slice
    assert not np.allclose(pol(obs), pol(other_actor))
    assert not np.allclose(q(obs), q(other_priv))
    with pytest.raises(ValueError):
        make_networks(33, 2, actor_size=33)


def test_one_draw_init_is_brax_lecun_uniform():
    """Same tree, shapes and distribution as flax's init of Brax's MLPs: kernels uniform in
    ±√(3/fan_in), biases zero."""
    from brax.training import networks

    nets = make_networks(33, 2, actor_size=30)
    flax_q = networks.make_q_network(3, 2, hidden_layer_sizes=(64, 64))
    ours, theirs = nets.q_network.init(jax.random.PRNGKey(0)), flax_q.init(jax.random.PRNGKey(0))
    assert jax.tree.structure(ours) == jax.tree.structure(theirs)
    for (path, w), v in zip(jax.tree_util.tree_flatten_with_path(ours)[0], jax.tree.leaves(theirs)):
        assert w.shape == v.shape and w.dtype == v.dtype
        if path[-1].key == "bias":
            assert not np.any(np.asarray(w))
        else:
            limit = np.sqrt(3.0 / w.shape[0])
            assert np.abs(w).max() <= limit and np.abs(w).max() > 0.9 * limit
            if w.size >= 4096:
                assert np.std(w) == pytest.approx(limit / np.sqrt(3), rel=0.05)
    p1, p2 = nets.policy_network.init(jax.random.PRNGKey(1)), nets.policy_network.init(jax.random.PRNGKey(2))
    assert not np.array_equal(p1["params"]["hidden_0"]["kernel"], p2["params"]["hidden_0"]["kernel"])


@pytest.mark.parametrize("name", ["aul-is", "aul-is-robust"])
def test_shipped_policies_on_the_robot_act_as_braxs_own_deterministic_policy(name):
    """An independent reference for the robot's numpy policy: Brax's SAC inference function
    (deterministic) on the same parameters, through the training networks."""
    from brax.training.agents.sac import networks as sac_networks

    from jaxuwb.deploy import checkpoint, inference

    pol = inference.NumpyPolicy.load(name)
    header, leaves = checkpoint.read_raw(name)
    hidden = tuple(int(h) for h in header["spec"]["hidden"])
    nets = make_networks(pol.input_size + 3, 2, actor_size=pol.input_size, policy_hidden=hidden, q_hidden=hidden)
    params = jax.tree.map(jnp.asarray, checkpoint.params_tree(header["spec"], leaves))
    act = sac_networks.make_inference_fn(nets)((None, params), deterministic=True)
    x = np.random.default_rng(1).uniform(0.0, 3.0, (256, pol.input_size)).astype(np.float32)
    obs = np.concatenate([x, np.zeros((256, 3), np.float32)], -1)  # the critic's privileged tail: unused by the actor
    want = np.asarray(act(jnp.asarray(obs), jax.random.PRNGKey(0))[0])
    np.testing.assert_allclose(pol(x), want, atol=1e-5)
