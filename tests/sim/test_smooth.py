"""The differentiable step (``EnvConfig.smooth``): its gradient against central finite
differences, finite over a whole episode, and the designed step unchanged bit for bit."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxuwb.sim import dynamics
from jaxuwb.sim.config import SMOOTH_WIDTHS, EnvConfig
from jaxuwb.sim.reward import reward


def _config(kind: str, smooth: bool = True) -> EnvConfig:
    if kind == "paper":
        env = EnvConfig(smooth=smooth).with_reward("aligned")
    else:  # realistic ranging and drive train, the onboard filter scored (its gate soft)
        env = EnvConfig(noise=kind, actuation="realistic", smooth=smooth).with_reward("blend")
    return dataclasses.replace(env, terminate_on_collision=False)


def _return(cfg: EnvConfig):
    def total(actions, state):
        def f(s, a):
            s, r, _ = dynamics.step(s, a, cfg)
            return s, r

        return jnp.sum(jax.lax.scan(f, state, actions)[1])

    return total


def _state(cfg: EnvConfig, seed: int, warm: int = 20):
    """A random mid-episode state: a reset, then ``warm`` small random actions."""
    s = dynamics.reset(jax.random.PRNGKey(seed), cfg)
    pre = 0.3 * jnp.tanh(jax.random.normal(jax.random.PRNGKey(100 + seed), (warm, 2)))
    return jax.lax.scan(lambda s, a: (dynamics.step(s, a, cfg)[0], None), s, pre)[0]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["paper", "realistic"])
def test_gradient_matches_central_differences(kind):
    """d/dh of a 32-step return along a random direction of the action sequence: ``jax.grad``
    within 2 % of a central difference (h = 1e-2) at random states, through the unicycle, the
    drive train, the reparameterised ranging draws and the onboard filter."""
    cfg = _config(kind)
    total = _return(cfg)
    grad, value = jax.jit(jax.grad(total)), jax.jit(total)
    h = 1e-2
    checked = 0
    for seed in range(5):
        s = _state(cfg, seed)
        a = 0.5 * jnp.tanh(jax.random.normal(jax.random.PRNGKey(200 + seed), (32, 2)))
        d = jax.random.normal(jax.random.PRNGKey(300 + seed), (32, 2))
        d = d / jnp.linalg.norm(d)
        analytic = float(jnp.sum(grad(a, s) * d))
        numeric = float((value(a + h * d, s) - value(a - h * d, s)) / (2 * h))
        assert np.isfinite(analytic)
        assert abs(analytic - numeric) <= 0.02 * abs(numeric) + 2e-4, (seed, analytic, numeric)
        checked += abs(numeric) > 1e-2
    assert checked >= 3  # most directions carry a real slope, not only the effort term's


@pytest.mark.slow
def test_gradient_finite_over_an_episode():
    """The gradient of a whole 300-step return under realistic ranging and the filter is finite
    and not all zero, from the reset on (the filter's first fix included)."""
    cfg = _config("realistic")
    s = dynamics.reset(jax.random.PRNGKey(3), cfg)
    a = 0.8 * jnp.tanh(jax.random.normal(jax.random.PRNGKey(4), (cfg.episode_steps, 2)))
    g = jax.jit(jax.grad(_return(cfg)))(a, s)
    assert g.shape == (300, 2) and bool(jnp.all(jnp.isfinite(g)))
    assert float(jnp.max(jnp.abs(g))) > 0


def test_smooth_reward_tends_to_the_designed_one():
    """Away from the cone's edge and the collision disk the surrogate is the designed reward to
    within the sigmoids' tails; inside the disk it is the collision penalty."""
    hard, soft = _config("paper", smooth=False), _config("paper")
    a = jnp.array([0.3, -0.2])
    for tag in ([0.9, 0.1], [1.2, -0.3], [-0.8, 0.2]):
        r_hard, c_hard = reward(jnp.array(tag), a, hard)
        r_soft, c_soft = reward(jnp.array(tag), a, soft)
        assert bool(c_hard) == bool(c_soft) is False
        assert abs(float(r_hard) - float(r_soft)) < 0.05
    r, c = reward(jnp.array([0.1, 0.0]), a, soft)
    assert bool(c) and float(r) < -0.99 * hard.k_c
    assert SMOOTH_WIDTHS.collision < hard.d_m


#: (reward, x, y, θ, three ranges) at steps 0, 20 and 40 of a seeded 60-step rollout, as float32
#: bits, recorded before the smooth surrogate existed (this machine kind: x86-64, XLA:CPU)
BEFORE = {
    "paper": [
        [1064315043, 3165356346, 0, 3190409562, 1059551757, 1057440999, 1064783406],
        [1063299200, 1035465235, 3171817373, 1046226916, 1058464137, 1051855450, 1061940611],
        [3174507716, 1042228443, 1024541757, 1066852567, 1061662328, 1056599239, 1058880959],
    ],
    "realistic-blend": [
        [1052293453, 0, 0, 0, 1060775679, 1057329102, 1062256711],
        [3170491592, 1008393830, 1025244277, 1055294081, 1061910297, 1057106574, 1067934819],
        [3174507716, 1039354348, 1043146746, 1071899211, 1063346533, 1061039172, 1058436886],
    ],
}


@pytest.mark.parametrize("name", sorted(BEFORE))
def test_designed_step_unchanged_bit_for_bit(name):
    cfg = EnvConfig()
    if name == "realistic-blend":
        cfg = dataclasses.replace(EnvConfig(noise="realistic", actuation="realistic"), terminate_on_collision=False)
        cfg = cfg.with_reward("blend")
    s = dynamics.reset(jax.random.PRNGKey(7), cfg)
    acts = jax.random.uniform(jax.random.PRNGKey(8), (60, 2), minval=-1, maxval=1)

    def f(s, a):
        s2, r, _ = dynamics.step(s, a, cfg)
        return s2, jnp.concatenate([r[None], s2.pose, s2.history[0]])

    out = np.asarray(jax.jit(lambda s: jax.lax.scan(f, s, acts)[1])(s))
    assert out[::20].astype(np.float32).view(np.uint32).tolist() == BEFORE[name]


def test_smooth_is_structure_and_checked():
    assert EnvConfig(smooth=True).skeleton() != EnvConfig().skeleton()
    with pytest.raises(ValueError, match="EnvConfig.smooth"):
        EnvConfig(smooth="yes")
    with pytest.raises(ValueError, match="smooth"):
        EnvConfig(vary=EnvConfig(smooth=True))
