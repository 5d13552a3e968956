"""A short default-preset training run must learn (issue 9): CI's guard on the reward, the
observation slicing and the SAC wiring together.

About 15 k env steps (≈ 20 s here, compile included). Measured on this 2-core CPU: the run
reaches a final return of 254 / 268 and 9.7 / 9.4 cm on `line` at 85 cm (seeds 0 / 1), against
28.5 cm for the static twin. Broken pipelines fail it: with the reward zeroed the return is 0
(and 46–51 cm on `line`); with an actor that sees only the oldest range triplet instead of its
whole slice, the return is 193–201 and `line` 34–58 cm.
"""

import pytest

from jaxuwb.assessment import evaluation
from jaxuwb.control import policy
from jaxuwb.learning.training import TrainConfig, train

#: final training-env evaluation return the short run must beat (of ≈ 300 possible)
MIN_RETURN = 230.0


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    cfg = TrainConfig.preset("default", num_timesteps=15_000, num_evals=2, num_eval_envs=64, seed=0)
    result = train(cfg)
    path = policy.save(
        tmp_path_factory.mktemp("learn") / "policy.npz",
        policy.PolicySpec.from_env(cfg.env, cfg.policy_hidden),
        result.params[1],
    )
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
