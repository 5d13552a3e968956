"""``jaxuwb.learning.ppo``: the PPO config's checks and the step counts Brax's loop will run (training
itself: tests/learning/test_algorithms.py)."""

from __future__ import annotations

import pytest

from jaxuwb.learning.ppo import PPOConfig


def test_presets_share_the_envs_and_count_steps_as_brax_rounds_them():
    default, robust = PPOConfig.preset("default"), PPOConfig.preset("ROBUST".lower())
    assert default.env != robust.env and default.learning_rate == robust.learning_rate
    assert default.step_size == default.batch_size * default.num_minibatches * default.unroll_length
    total = default.total_steps()
    assert total >= default.num_timesteps and total % default.step_size == 0
    assert total - default.num_timesteps < (default.num_evals - 1) * default.step_size
    assert "ppo" == PPOConfig.algo


@pytest.mark.parametrize(
    "fields, says",
    [
        (dict(num_envs=0), "num_envs"),
        (dict(learning_rate=-1.0), "learning_rate"),
        (dict(discounting=1.5), "discounting"),
        (dict(policy_hidden=()), "hidden layer sizes"),
        (dict(batch_size=48, num_envs=64, num_minibatches=1), "multiple of num_envs"),
    ],
)
def test_a_bad_config_names_its_field(fields, says):
    with pytest.raises(ValueError, match=says):
        PPOConfig(**fields)
    with pytest.raises(ValueError, match="unknown PPO preset"):
        PPOConfig.preset("massive")
