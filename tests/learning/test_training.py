"""Tests of ``jaxuwb.learning.training``."""

from __future__ import annotations

import functools

import jax
import numpy as np
import pytest

from jaxuwb.assessment import evaluation
from jaxuwb.control import policy
from jaxuwb.learning.presets import SMOKE
from jaxuwb.learning.training import TrainConfig, make_networks, train
from jaxuwb.sim.config import EnvConfig

#: final training-env evaluation return the short run must beat (of ≈ 300 possible)
MIN_RETURN = 230.0


#: the seeds the short run trains: a learning claim that holds for one seed may be luck
SEEDS = (0, 1)


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory):
    out = []
    for seed in SEEDS:
        cfg = TrainConfig.preset("default", num_timesteps=15_000, num_evals=2, num_eval_envs=64, seed=seed)
        result = train(cfg)
        path = policy.save(
            tmp_path_factory.mktemp("learn") / f"policy{seed}.npz",
            policy.PolicySpec.from_env(cfg.env, cfg.policy_hidden),
            result.params[1],
        )
        out.append((result, path))
    return out


@pytest.mark.slow
def test_short_default_runs_reach_a_high_return(short_runs):
    for seed, (result, _) in zip(SEEDS, short_runs):
        final = result.history[-1][2]["eval/episode_reward"]
        assert final > MIN_RETURN, (seed, result.history)


@pytest.mark.slow
def test_short_default_runs_localize_far_better_than_static(short_runs):
    static = evaluation.evaluate("SUL-IS", "line", 0.85, n_realizations=50)
    for seed, (_, path) in zip(SEEDS, short_runs):
        ours = evaluation.evaluate(path, "line", 0.85, n_realizations=50)
        assert ours.mu_cm < 0.5 * static.mu_cm, (seed, ours.mu_cm, static.mu_cm)
        assert ours.collision_fraction == 0.0, seed


TINY = dict(SMOKE, env=EnvConfig(episode_steps=50))


@pytest.mark.slow
def test_evaluator_compiles_once():
    """Brax's first eval state is uncommitted; ours is committed, so later evals reuse the program."""
    from brax.training import acting
    from brax.training.agents.sac import networks as sac_networks

    from jaxuwb.learning.env import UWBEnv, wrap_for_training
    from jaxuwb.learning.training import _CommittedEvaluator, _one_eval_program

    with _one_eval_program():
        assert acting.Evaluator is _CommittedEvaluator
    assert acting.Evaluator is not _CommittedEvaluator
    env = UWBEnv(EnvConfig(episode_steps=5))
    nets = make_networks(33, 2, actor_size=30)
    make_policy = functools.partial(sac_networks.make_inference_fn(nets), deterministic=True)
    ev = _CommittedEvaluator(
        wrap_for_training(env),
        make_policy,
        num_eval_envs=4,
        episode_length=5,
        action_repeat=1,
        key=jax.random.PRNGKey(0),
    )
    params = jax.device_put((None, nets.policy_network.init(jax.random.PRNGKey(1))), jax.devices()[0])
    for _ in range(3):
        ev.run_evaluation(params, {})
    assert ev._generate_eval_unroll._cache_size() == 1


@pytest.mark.slow
def test_same_seed_same_parameters():
    cfg = TrainConfig(**TINY)
    a, b = train(cfg), train(cfg)
    for x, y in zip(jax.tree.leaves(a.params), jax.tree.leaves(b.params)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    # another seed giving other parameters: tests/commands/test_train.py (two runs, two summaries)
    assert all(np.isfinite(m["eval/episode_reward"]) for _, _, m in a.history)


def test_correlated_exploration_is_refused_before_anything_compiles():
    """Brax's one-seed ``sac.train`` draws white noise: rather than ignore β it refuses, at once."""
    with pytest.raises(ValueError, match="train_seeds"):
        train(TrainConfig(**SMOKE, exploration_correlation=0.9))
