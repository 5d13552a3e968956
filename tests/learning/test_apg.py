"""``jaxuwb.learning.apg``: the APG config's checks and its update arithmetic (training itself, through the
smooth step: tests/learning/test_algorithms.py)."""

from __future__ import annotations

import dataclasses

import pytest

from jaxuwb.learning.apg import APGConfig
from jaxuwb.learning.env import FreshAutoResetWrapper


def test_updates_are_whole_horizons_of_every_env_between_evaluations():
    c = APGConfig.preset("default", horizon_length=64, num_timesteps=1_000_000, num_evals=11)
    assert c.step_size == c.num_envs * 64
    assert c.updates_per_epoch == round(c.policy_updates / 10)
    assert c.total_steps() == 10 * c.updates_per_epoch * c.step_size
    assert "64-step horizons (6.4 s)" in c.describe()


def test_a_config_the_gradient_cannot_run_is_refused():
    with pytest.raises(ValueError, match=f"num_envs must be <= {FreshAutoResetWrapper.GATHER_ABOVE}"):
        APGConfig(num_envs=FreshAutoResetWrapper.GATHER_ABOVE + 1)  # its reset is a while_loop: no reverse mode
    with pytest.raises(ValueError, match="smooth=False"):
        APGConfig(env=dataclasses.replace(APGConfig().env, smooth=True))  # APG makes the surrogate itself
    for field in ("horizon_length", "var_scale", "schedule_decay"):
        with pytest.raises(ValueError, match=field):
            APGConfig(**{field: -1})
