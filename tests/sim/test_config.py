"""Tests of ``jaxuwb.sim.config``."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import jaxuwb as ju
from jaxuwb.learning.env import UWBEnv
from jaxuwb.sensing.noise import RangeNoise
from jaxuwb.sim import config as C
from jaxuwb.sim import scenarios as S
from jaxuwb.sim.scenarios import Scenario, TrainingMotion
from tests.helpers import FUZZ, junk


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
        dict(command_history=-1),
        dict(command_history=1.5),
        dict(command_history=1000),
        dict(actor_sees="oracle"),
        dict(actor_sees="filter"),  # without the onboard filter
        dict(actor_sees=None),
        dict(phase_steps=-1),
        dict(phase_steps=2.5),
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


@pytest.mark.slow
def test_custom_layout_config():
    cfg = C.EnvConfig(anchors=((0.2, 0.2), (0.2, -0.2), (-0.2, -0.2), (-0.2, 0.2)), history=4)
    env = UWBEnv(cfg)
    assert env.observation_size == 4 * 4 + 3
    s = env.step(env.reset(jax.random.PRNGKey(0)), jnp.zeros(2))
    assert s.obs.shape == (19,)


@FUZZ
@given(
    value=junk,
    field=st.sampled_from(
        ["t_s", "v_max", "omega_max", "d_m", "r_max", "k_u", "k_c", "history", "episode_steps", "reward_power"]
    ),
)
def test_envconfig_validates_every_field(value, field):
    try:
        env = C.EnvConfig(**{field: value})
    except ValueError as e:
        assert field in str(e) or "d_m" in str(e)
        return
    v = getattr(env, field)
    assert isinstance(v, (int, float)) and math.isfinite(v)


def test_numpy_scalars_are_accepted_where_numbers_are():
    import jax

    r = ju.monte_carlo_gdop(
        np.array([[1.0, 0.0]]), ju.anchors.IS, key=jax.random.key(0), sigma=np.float32(0.05), n_samples=np.int64(50)
    )
    assert np.isfinite(float(r.mle[0]))
    assert RangeNoise(np.float32(0.05)).sigma == pytest.approx(0.05)


def test_envconfig_accepts_numpy_scalars_and_rejects_wrong_kinds():
    env = C.EnvConfig(t_s=np.float64(0.1), v_max=np.float32(0.5), history=np.int64(10), d_m=np.float64(0.35))
    assert type(env.t_s) is float and type(env.history) is int and env == C.EnvConfig()
    for bad in (
        dict(noise=None),
        dict(loss=None),
        dict(motion=None),
        dict(t_s=None),
        dict(t_s="0.1"),
        dict(t_s=np.nan),
        dict(history=2.5),
        dict(history=True),
        dict(k_u=-1.0),
        dict(terminate_on_collision=None),
    ):
        with pytest.raises(ValueError):
            C.EnvConfig(**bad)


@pytest.mark.parametrize(
    "env",
    [
        C.EnvConfig(),
        C.EnvConfig(anchors="EQ").with_reward("aligned"),
        C.EnvConfig(
            anchors=((0.2, 0.1), (0.2, -0.1), (-0.2, 0.0), (0.0, 0.25)),
            t_s=0.2,
            history=4,
            noise=RangeNoise(0.08, 0.1, 0.4),
            motion=Scenario("circle", 1.2),
            terminate_on_collision=False,
        ),
        C.EnvConfig(motion=TrainingMotion(spawn=(0.5, 1.5))),
    ],
)
def test_envconfig_round_trips_through_json(env):
    import json

    back = C.EnvConfig.from_dict(json.loads(json.dumps(env.to_dict())))
    assert back == env and hash(back) == hash(env)


def test_envconfig_from_dict_rejects_foreign_types():
    d = C.EnvConfig().to_dict()
    for bad in ({**d, "type": "os.system"}, {**d, "noise": {"type": "Popen"}}, {**d, "bogus": 1}, [1, 2]):
        with pytest.raises(ValueError):
            C.EnvConfig.from_dict(bad)
