"""Tests of ``jaxuwb.estimation.tracking.onboard``: the tracking filter run inside the simulator's step, the
objectives that score it, and GEO steered by it."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxuwb.assessment import evaluation
from jaxuwb.control import policy
from jaxuwb.estimation import estimators
from jaxuwb.estimation.tracking import onboard, runner
from jaxuwb.sim import config as C
from jaxuwb.sim import dynamics
from jaxuwb.sim.actuation import command
from jaxuwb.sim.reward import reward
from jaxuwb.sim.scenarios import scenario


@pytest.mark.slow
@pytest.mark.parametrize(
    "noise, actuation, fix_gate",
    [("paper", "ideal", 0.0), ("realistic", "realistic", 0.0), ("realistic", "ideal", 9.21)],
)
def test_the_onboard_filter_is_the_offline_estimator(noise, actuation, fix_gate):
    """Online, step by step, the filter gives what the ``ekf`` estimator gives offline on the
    rollout's recorded ranges, valid flags and odometry; with the safety layer's fix check
    (``filter_fix_gate``), what the offline filter of that tuning gives."""
    env = C.EnvConfig(
        noise=noise, actuation=actuation, onboard_filter=True, terminate_on_collision=False, filter_fix_gate=fix_gate
    )
    actions = jax.random.uniform(jax.random.PRNGKey(3), (60, 2), minval=-1.0, maxval=1.0)

    def one(key):
        s0 = dynamics.reset_with_motion(key, scenario("circle", 0.85), env)

        def body(s, a):
            cmd = command(a, env.params())
            s, _, _ = dynamics.step(s, a, env)
            odometry = s.velocity if env.actuated else cmd
            return s, (s.history[0], ~s.dropped, odometry, onboard.estimate(s.track)[0])

        _, (z, valid, odo, online) = jax.lax.scan(body, s0, actions)
        cat = lambda first, rest: jnp.concatenate([first[None], rest])  # noqa: E731
        track = estimators.Track(
            cat(s0.history[0], z), cat(~s0.dropped, valid), cat(jnp.zeros(2), odo), jnp.float32(env.t_s)
        )
        return track, cat(onboard.estimate(s0.track)[0], online)

    track, online = jax.jit(jax.vmap(one))(jax.random.split(jax.random.PRNGKey(0), 8))
    anchors = jnp.asarray(env.anchor_array, jnp.float32)
    if fix_gate:
        config = onboard.tuning(env)
        assert config == dataclasses.replace(runner.tuned(onboard.sensing(env)), fix_gate=fix_gate)
        offline = runner.run(track, anchors, config, onboard.sensing(env)).mean[..., :2]
    else:
        assert onboard.tuning(env) == runner.tuned(onboard.sensing(env))
        offline = estimators.get("ekf")[1](track, anchors, onboard.sensing(env)).position
    np.testing.assert_allclose(np.asarray(online), np.asarray(offline), atol=1e-5)


def test_objectives_need_the_onboard_filter_and_are_structure():
    assert C.EnvConfig().onboard_filter is False and C.EnvConfig().objective == "geometry"
    assert C.EnvConfig().observation_size == 33 and dynamics.reset(jax.random.PRNGKey(0), C.EnvConfig()).track is None
    with pytest.raises(ValueError, match="set onboard_filter=True"):
        C.EnvConfig(objective="filter")
    with pytest.raises(ValueError, match="unknown objective 'gdop'; valid: geometry, filter, blend"):
        C.EnvConfig(onboard_filter=True, objective="gdop")
    with pytest.raises(ValueError, match="onboard_filter must be a bool"):
        C.EnvConfig(onboard_filter="yes")
    env = C.EnvConfig().with_reward("filter")
    assert env.onboard_filter and env.objective == "filter" and env.observation_size == 37
    assert env.loss == C.EnvConfig().with_reward("aligned").loss  # the aligned numbers otherwise
    back = env.with_reward("aligned")
    assert back.objective == "geometry" and back.onboard_filter  # the filter may still run onboard
    assert C.EnvConfig.from_dict(env.to_dict()) == env
    assert C.EnvConfig.from_dict({"type": "EnvConfig"}) == C.EnvConfig()  # older records: no filter
    with pytest.raises(ValueError, match="keep the structure: its objective"):
        dataclasses.replace(env, vary=dataclasses.replace(env, objective="blend", v_max=0.6))
    assert env.skeleton().objective == "filter" and env.skeleton().onboard_filter


@pytest.mark.slow
def test_filter_objective_scores_the_filter_error():
    env = C.EnvConfig().with_reward("filter")
    blend = C.EnvConfig().with_reward("blend")
    geometry = C.EnvConfig().with_reward("aligned")
    tag, action = jnp.array([0.6, 0.0]), jnp.zeros(2)
    for err in (0.0, 0.03, 0.12, 0.5):
        est = tag + jnp.array([0.0, err])
        r, col = reward(tag, action, env, estimate=est)
        assert not bool(col)
        assert float(r) == pytest.approx(max(0.0, 1.0 - np.sqrt(err / C.FILTER_ERROR_SCALE)), abs=1e-5)
        r_geo, _ = reward(tag, action, geometry)
        assert float(reward(tag, action, blend, estimate=est)[0]) == pytest.approx(
            0.5 * (float(r) + float(r_geo)), abs=1e-5
        )
    behind = jnp.array([-0.6, 0.0])  # r_l only for a tag in front, as every objective
    assert float(reward(behind, action, env, estimate=behind)[0]) == 0.0
    assert float(reward(jnp.array([0.2, 0.0]), action, env, estimate=tag)[0]) == -env.k_c  # collision
    with pytest.raises(ValueError, match="needs the onboard filter's estimate"):
        reward(tag, action, env)
    # the step feeds it the filter's estimate, and the critic sees that error
    s = dynamics.reset(jax.random.PRNGKey(1), env)
    s, r, _ = dynamics.step(s, jnp.array([0.2, 0.0]), env)
    position, cov = onboard.estimate(s.track)
    assert float(r) == pytest.approx(float(reward(s.tag, jnp.array([0.2, 0.0]), env, estimate=position)[0]), abs=1e-6)
    obs = dynamics.observe(s, env)
    np.testing.assert_allclose(obs[-4:-2], position - s.tag, atol=1e-6)
    np.testing.assert_allclose(obs[-2:], np.sqrt(np.diagonal(cov)), atol=1e-6)


@pytest.mark.slow
def test_geo_steered_by_the_filter():
    ctrl = evaluation.controller("geo-is-FILTER")
    assert ctrl.name == "GEO-IS-filter" and ctrl.sees_filter and ctrl.env.onboard_filter
    assert not evaluation.controller("GEO-IS").sees_filter
    assert not evaluation.controller("GEO-IS").env.onboard_filter  # evaluation runs it only where needed
    # under realistic ranging, where a filter started on a wrong fix would lead it away without the fallback
    geo = evaluation.evaluate("GEO-IS", "line", 0.85, n_realizations=200, noise="realistic", estimator="ekf")
    by_filter = evaluation.evaluate(
        "GEO-IS-filter", "line", 0.85, n_realizations=200, noise="realistic", estimator="ekf"
    )
    assert np.isfinite(by_filter.mu_cm) and by_filter.collision_fraction < 0.01
    assert by_filter.mu_cm < 1.5 * geo.mu_cm and by_filter.p95_cm < 50.0  # it holds the tag as GEO does
    from jaxuwb.sim.robot import load

    robot = load("robots/paper.toml")
    assert evaluation.controller("GEO-filter", robot=robot).name == f"GEO-filter-{robot.name}"
    assert evaluation.controller(f"GEO-filter-{robot.name}", robot=robot).sees_filter


def test_a_policy_trained_on_the_filter_objective_is_scored_like_any_other(tmp_path):
    env = C.EnvConfig(noise="realistic").with_reward("filter")
    spec = policy.PolicySpec.from_env(env, (8, 8))
    assert spec.actor_size == 30  # the actor still sees ranges only: it deploys as every policy does
    path = policy.save(tmp_path / "f.npz", spec, policy.Policy(spec, None).init_params(jax.random.PRNGKey(0)))
    ctrl = evaluation.controller(path)
    assert not ctrl.env.onboard_filter and ctrl.env.objective == "geometry" and not ctrl.sees_filter
    r = evaluation.evaluate(path, "line", 0.85, n_realizations=2, duration=2.0, estimator="ekf")
    assert np.isfinite(r.mu_cm)
