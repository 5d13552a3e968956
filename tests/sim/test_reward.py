"""Tests of ``jaxuwb.sim.reward``."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxuwb as ju
from jaxuwb.learning.env import UWBEnv
from jaxuwb.sim import config as C
from jaxuwb.sim import reward as R
from jaxuwb.sim import scenarios as S

CFG = C.EnvConfig()


def test_reward_branches():
    b = CFG.loss_bounds()
    zero = jnp.zeros(2)
    # front sector at the loss minimum, no effort: r = 1
    r, col = R.reward(jnp.array(b.argmin, jnp.float32), zero, CFG)
    assert float(r) == pytest.approx(1.0, abs=1e-5) and not bool(col)
    # front sector elsewhere: r = 1 − ℓ_s − k_u·r_u
    p = jnp.array([1.5, 0.5])
    a = jnp.array([0.6, 0.8])  # ‖a‖ = 1 → r_u = 0.5
    ell_s = float(ju.scaled_loss(p, CFG.anchor_array, b))
    r, col = R.reward(p, a, CFG)
    assert float(r) == pytest.approx(max(0.0, 1 - ell_s) - 0.1 * 0.5, abs=1e-5)
    # outside the sector (behind, and in front but |γ| ≥ π/4): only the effort penalty
    for q in (jnp.array([-1.0, 0.0]), jnp.array([0.5, 0.6])):
        r, col = R.reward(q, a, CFG)
        assert float(r) == pytest.approx(-0.05, abs=1e-6) and not bool(col)
    # collision: −k_c and done
    r, col = R.reward(jnp.array([0.2, 0.1]), a, CFG)
    assert float(r) == -10.0 and bool(col)
    env = UWBEnv(dataclasses.replace(CFG, motion=S.Scenario("front", 0.36)))
    s = env.step(env.reset(jax.random.PRNGKey(0)), jnp.array([1.0, 0.0]))  # drives into the tag
    assert float(s.done) == 1.0 and float(s.reward) == -10.0 and float(s.metrics["collision"]) == 1.0


def test_aligned_reward_peaks_at_the_hold_distance_and_is_steeper():
    paper, aligned = C.EnvConfig().with_reward("paper"), C.EnvConfig().with_reward("aligned")
    assert paper == C.EnvConfig()  # the design §7 defaults are the paper reward
    assert aligned.loss_bounds().argmin[0] == pytest.approx(C.ALIGNED_HOLD_DISTANCE, abs=0.011)

    def r_l(env, x):
        r, _ = R.reward(jnp.array([x, 0.0]), jnp.zeros(2), env)
        return float(r)

    x0 = C.ALIGNED_HOLD_DISTANCE
    assert r_l(aligned, x0) == pytest.approx(1.0, abs=1e-4)
    # 10 cm off the optimum costs the aligned reward more than twice what 10 cm costs the paper's
    drop_aligned = 1 - r_l(aligned, x0 + 0.1)
    drop_paper = 1 - r_l(paper, 0.85 + 0.1)
    assert drop_aligned > 2 * drop_paper
    with pytest.raises(ValueError, match="aligned, paper"):
        C.EnvConfig().with_reward("fancy")


def test_effort_gradient_is_finite_at_zero_action():
    env = C.EnvConfig()
    g = jax.grad(lambda a: R.reward(jnp.array([0.6, 0.1]), a, env)[0])(jnp.zeros(2))
    assert np.all(np.isfinite(np.asarray(g)))
    assert float(R.safe_norm(jnp.array([3.0, 4.0]))) == pytest.approx(5.0)
