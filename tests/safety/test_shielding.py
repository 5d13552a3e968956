"""Tests of ``jaxuwb.safety.shielding``: the safety layer on any controller, fed only what the robot
knows, and what it buys where the realistic drive train collides."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxuwb import evaluation
from jaxuwb.estimation.tracking import onboard, runner
from jaxuwb.estimation.tracking.config import GATE2_999
from jaxuwb.safety import barrier, monitor, shielding
from jaxuwb.safety.barrier import SafetyLayer
from jaxuwb.sensing.proximity import ProximityRing
from jaxuwb.sim import dynamics
from jaxuwb.sim.config import EnvConfig
from jaxuwb.sim.scenarios import Scenario, scenario

#: the tag close ahead, so that the guard acts
CLOSE = Scenario("front", 0.5)


def test_shielded_wraps_any_controller_once():
    ctrl = evaluation.controller("GEO-IS")
    shielded = shielding.shielded(ctrl)
    assert shielded.name == "GEO-IS+shield" and shielded.shield == barrier.TUNED_FOR["paper"]["GEO-IS"]
    # the tuning of the robot's ranging kind, as the filter's
    assert (
        shielding.shielded(evaluation.controller("GEO-IS", "realistic")).shield
        == barrier.TUNED_FOR["realistic"]["GEO-IS"]
    )
    assert shielding.shielded(evaluation.controller("GEO-IS", "randomized")).shield == barrier.tuned(
        "GEO-IS", "realistic"
    )
    assert shielding.shielded(ctrl, SafetyLayer(estimate="ekf")).env.onboard_filter  # the filter's belief, onboard
    assert not ctrl.env.onboard_filter
    assert not shielding.shielded(ctrl, SafetyLayer(estimate="nlls")).env.onboard_filter
    assert shielding.shielded(ctrl, SafetyLayer(estimate="both")).env.onboard_filter
    # the layer's filter checks each reading's own fix (and then is the belief trusted in a
    # contradiction); without the check it is the estimator's filter, and the fix is trusted
    realistic = evaluation.controller("GEO-IS", "realistic")
    checked = shielding.shielded(realistic, SafetyLayer(estimate="both", fix_gate=GATE2_999)).env
    assert checked.filter_fix_gate == GATE2_999 and onboard.tuning(checked).fix_gate == GATE2_999
    assert barrier.trusted(onboard.tuning(checked)) == 1
    plain = shielding.shielded(realistic, SafetyLayer(estimate="both")).env  # the default: no check
    assert onboard.tuning(plain) == runner.tuned(onboard.sensing(plain)) and barrier.trusted(onboard.tuning(plain)) == 0
    assert barrier.trusted(onboard.tuning(shielding.shielded(ctrl, SafetyLayer(estimate="both")).env)) == 0  # paper
    with pytest.raises(ValueError, match="SafetyLayer.fix_gate"):
        SafetyLayer(fix_gate=-1.0)
    with pytest.raises(ValueError, match="EnvConfig.filter_fix_gate"):
        EnvConfig(filter_fix_gate=float("inf"))
    with pytest.raises(ValueError, match="already shielded"):
        shielding.shielded(shielded)
    with pytest.raises(ValueError, match="layer must be a SafetyLayer"):
        shielding.shielded(ctrl, {"margin": 0.1})


def test_a_ring_robot_gets_the_barrier_and_the_monitor_tuned_together():
    ctrl = evaluation.controller("AUL-IS-robust", "realistic")
    ringed = ctrl._replace(env=dataclasses.replace(ctrl.env, proximity=ProximityRing()))
    layer, watch = monitor.TUNED_FOR["realistic"]["AUL-IS-robust"]
    got = shielding.shielded(ringed)
    assert (got.shield, got.monitor) == (layer, watch) and layer.margin < barrier.tuned(ctrl.name, "realistic").margin
    assert shielding.shielded(ctrl).monitor is None  # no ring: the barrier's own tuning, no monitor
    mine = monitor.CollisionMonitor(stop=0.1)
    assert shielding.shielded(ringed, monitor_config=mine).monitor == mine  # what is given wins
    assert shielding.shielded(ringed, monitor_config=mine).shield == layer
    assert shielding.shielded(ringed, SafetyLayer()).monitor == watch


@pytest.mark.slow
@pytest.mark.parametrize("estimate", ["nlls", "both"])  # both reads the filter and the fix
def test_the_guard_never_reads_the_truth(estimate):
    """The true tag, the robot's true pose and the TagBot's path changed: the same action."""
    env = EnvConfig(noise="realistic", actuation="realistic", onboard_filter=estimate != "nlls", motion=CLOSE)
    p = env.params()
    s = dynamics.reset(jax.random.PRNGKey(0), env)  # the first reading, and the filter started on it
    layer = SafetyLayer(estimate=estimate)
    action = jnp.array([1.0, 0.0])
    other = dataclasses.replace(
        s,
        tag=s.tag + 1.0,
        pose=s.pose + 3.0,
        motion=jax.tree.map(lambda x: x + 0.5, s.motion),
    )
    a = shielding.guard(estimate, layer.numbers(), action, s, env, p)
    np.testing.assert_array_equal(
        np.asarray(a), np.asarray(shielding.guard(estimate, layer.numbers(), action, other, env, p))
    )


def test_the_guard_acts_on_a_tag_close_ahead():
    env = EnvConfig(motion=CLOSE, onboard_filter=True)
    s = dynamics.reset(jax.random.PRNGKey(1), env)
    a = shielding.guard("ekf", SafetyLayer().numbers(), jnp.array([1.0, 0.0]), s, env, env.params())
    assert float(a[0]) < 0.0  # 0.5 m ahead is inside d_m + margin + 2σ + ℓ: back off


@pytest.mark.slow
def test_the_shield_stops_the_realistic_drive_trains_collisions():
    """AUL-IS-robust under realistic ranging and drive train, a tag coming head-on: the shield cuts
    the steps in collision, on the very same noise."""
    ctrl = evaluation.controller("AUL-IS-robust", "realistic", "realistic")
    motion = scenario("approach", 0.85)
    plain = evaluation.rollout(ctrl, motion, 64, seed=0)
    shielded = evaluation.rollout(shielding.shielded(ctrl), motion, 64, seed=0)
    before, after = float(np.mean(plain.collision)), float(np.mean(shielded.collision))
    assert before > 0.005 and after < 0.5 * before, (before, after)
    # evaluate(safety=True) is the same shield, with the controller's own tuning
    r = evaluation.evaluate(
        "AUL-IS-robust", "approach", 0.85, 64, noise="realistic", actuation="realistic", safety=True
    )
    assert r.collision_fraction < 0.5 * before, (before, r.collision_fraction)


@pytest.mark.slow
def test_the_monitor_on_a_proximity_ring_catches_a_common_cause_uwb_failure():
    """Every range 0.6 m long: the UWB belief and the per-step fix are wrong together, and GEO drives
    into the tag with or without the barrier. The ring's monitor, reading raw returns, keeps it off."""
    from jaxuwb.sensing.noise import RealisticNoise
    from jaxuwb.sensing.proximity import ProximityRing

    ctrl = evaluation.controller("GEO-IS", RealisticNoise(bias=0.6))
    ringed = ctrl._replace(env=dataclasses.replace(ctrl.env, proximity=ProximityRing()))
    motion = evaluation.scenario("line", 0.85)
    blind = evaluation.rollout(shielding.shielded(ctrl), motion, 4)
    seen = evaluation.rollout(shielding.shielded(ringed), motion, 4)
    assert np.mean(np.asarray(blind.collision)) > 0.3
    assert not np.any(np.asarray(seen.collision))
    assert np.linalg.norm(np.asarray(seen.tag), axis=-1).min() > ctrl.env.d_m
