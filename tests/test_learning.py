"""A short default-preset training run must learn (issue 9): CI's guard on the reward, the
observation slicing and the SAC wiring together.

About 15 k env steps (≈ 25 s here, compile included). The thresholds sit far below what the
run reaches and far above what a broken pipeline reaches (both measured, see the README).
"""

import pytest

from jaxuwb import evaluation, policy
from jaxuwb.training import TrainConfig, train

#: final training-env evaluation return the short run must beat (a still robot gets ≈ 70)
MIN_RETURN = 200.0


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    cfg = TrainConfig.preset("default", num_timesteps=15_000, num_evals=2, num_eval_envs=64, seed=0)
    result = train(cfg)
    path = policy.save(tmp_path_factory.mktemp("learn") / "policy.npz", policy.PolicySpec.from_env(cfg.env, cfg.policy_hidden), result.params[1])
    return result, path


def test_short_default_run_reaches_a_high_return(short_run):
    result, _ = short_run
    final = result.history[-1][2]["eval/episode_reward"]
    assert final > MIN_RETURN, result.history


def test_short_default_run_localizes_far_better_than_static(short_run):
    _, path = short_run
    ours = evaluation.evaluate(path, "line", 0.85, n_realizations=50)
    static = evaluation.evaluate("SUL-IS", "line", 0.85, n_realizations=50)
    assert ours.mu_cm < 0.5 * static.mu_cm, (ours.mu_cm, static.mu_cm)
    assert ours.collision_fraction == 0.0
