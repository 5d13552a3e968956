"""Tests of ``jaxuwb.learning.seeds``: several seeds of Brax SAC in one vmapped program."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from jaxuwb.learning import seeds as seeds_mod
from jaxuwb.learning.presets import SMOKE
from jaxuwb.learning.training import TrainConfig, train
from jaxuwb.sim.config import EnvConfig

#: one short epoch: long enough to learn something, short enough that float32 rounding (the
#: batched program fuses differently) has not yet been amplified by training
CFG = TrainConfig(**SMOKE, env=EnvConfig(episode_steps=50))
SEEDS = [3, 0]


def _leaves(params):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(params)]


@pytest.fixture(scope="module")
def together():
    states: dict = {}
    calls: list = []
    res = seeds_mod.train_seeds(
        CFG,
        SEEDS,
        progress=lambda s, step, sec, m: calls.append((s, step, m)),
        on_state=lambda s, st: states.setdefault(s, st),
    )
    return res, states, calls


@pytest.mark.slow
def test_each_seed_is_the_one_seed_trainers_run(together):
    res, _, calls = together
    assert sorted(res) == sorted(SEEDS)
    for s in SEEDS:
        one = train(dataclasses.replace(CFG, seed=s))
        mine = res[s]
        # the same schedule, and the same first evaluation: the same initial networks and eval keys
        assert [h[0] for h in mine.history] == [h[0] for h in one.history]
        r0, r1 = (h.history[0][2]["eval/episode_reward"] for h in (mine, one))
        assert r0 == pytest.approx(r1, rel=1e-6, abs=1e-6), s
        # after an epoch of learning: the same policy, to float32 rounding
        for a, b in zip(_leaves(mine.params[1]), _leaves(one.params[1])):
            np.testing.assert_allclose(a, b, rtol=1e-3, atol=1e-4, err_msg=f"seed {s}")
        end0, end1 = (h.history[-1][2]["eval/episode_reward"] for h in (mine, one))
        assert end0 == pytest.approx(end1, rel=1e-3, abs=1e-2), s
    assert {c[0] for c in calls} == set(SEEDS) and all("eval/episode_reward" in c[2] for c in calls)


@pytest.mark.slow
def test_a_rerun_is_bit_identical(together):
    again = seeds_mod.train_seeds(CFG, SEEDS)
    for s in SEEDS:
        for a, b in zip(_leaves(together[0][s].params), _leaves(again[s].params)):
            np.testing.assert_array_equal(a, b)


@pytest.mark.slow
def test_its_learner_state_resumes_in_the_one_seed_trainer(together):
    """The captured state has Brax's own layout: ``train`` resumes from it."""
    _, states, _ = together
    st = states[SEEDS[0]]
    assert st.step > 0 and st.epochs == 1 and st.buffer_rows == 0
    longer = dataclasses.replace(CFG, seed=SEEDS[0], num_timesteps=2 * CFG.num_timesteps, num_evals=3)
    out = train(longer, resume=st)
    assert out.history[-1][0] > st.step and np.isfinite(out.history[-1][2]["eval/episode_reward"])


def test_bad_seed_lists_are_refused():
    for bad in ([], [1, 1], [-1], [2**32]):
        with pytest.raises(ValueError, match="seeds"):
            seeds_mod.train_seeds(CFG, bad)


def test_held_seeds_with_one_process_are_all_of_them():
    assert seeds_mod.held_seeds([5, 2, 9]) == [5, 2, 9]


@pytest.mark.slow
def test_correlated_exploration_is_an_ar1_process_through_the_tanh():
    """With ``exploration_correlation`` β the acting noise carried per env is
    ε_t = β·ε_{t−1} + √(1 − β²)·ξ_t (ξ from the step's key), and the actions stored are
    tanh(loc + scale·ε_t) of Brax's own tanh-normal; one-seed ``train`` refuses it (Brax's loop
    draws white noise) and a β outside [0, 1) is refused."""
    import jax.numpy as jnp

    from jaxuwb.learning.learner import EXPLORE, Learner

    beta = 0.9
    learner = Learner(dataclasses.replace(CFG, exploration_correlation=beta))
    ts, es, bs, _, _, _ = learner.init(jax.random.PRNGKey(0))
    eps0 = es.info[EXPLORE]
    assert eps0.shape == (CFG.num_envs, 2) and float(jnp.std(eps0)) > 0.3  # stationary from the start
    key = jax.random.PRNGKey(7)
    ts1, es1, bs1 = learner._experience(ts, es, bs, key)
    eps1 = es1.info[EXPLORE]
    np.testing.assert_allclose(eps1, beta * eps0 + np.sqrt(1 - beta**2) * jax.random.normal(key, eps0.shape), atol=1e-6)
    dist = learner.net.parametric_action_distribution
    d = dist.create_dist(learner.net.policy_network.apply(ts.normalizer_params, ts.policy_params, es.obs))
    acted, _ = learner._correlated_policy(ts, eps1)(es.obs, key)
    np.testing.assert_allclose(acted, jnp.tanh(d.loc + d.scale * eps1), atol=1e-6)
    assert int(bs1.insert_position) == int(bs.insert_position) + CFG.num_envs  # one batch of them stored
    with pytest.raises(ValueError, match="side-by-side"):
        train(dataclasses.replace(CFG, exploration_correlation=beta))
    for bad in (1.0, -0.1, float("nan")):
        with pytest.raises(ValueError, match="exploration_correlation"):
            dataclasses.replace(CFG, exploration_correlation=bad)
