"""Tests of ``jaxuwb.safety.tuning``: the barrier's and the monitor's rules — their order, their
mechanics on a small case, and clear errors — and the fly-bys they tune on."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxuwb.safety import tuning as safety_tuning
from jaxuwb.safety.barrier import SafetyLayer
from jaxuwb.safety.monitor import CollisionMonitor
from jaxuwb.sensing.proximity import ProximityRing


def _trial(col, fly, false, mle):
    return safety_tuning.MonitorTrial(SafetyLayer(), CollisionMonitor(), (col,), (fly,), (false,), (0.0,), (mle,))


def test_the_rule_prefers_fewer_collisions_then_few_false_stops_then_accuracy():
    safe_noisy = _trial(0.0, 0.0, 0.05, 10.0)
    safe_quiet = _trial(0.0, 0.0, 0.005, 12.0)
    unsafe = _trial(0.001, 0.0, 0.0, 8.0)
    assert min([unsafe, safe_noisy, safe_quiet], key=safety_tuning.monitor_key) is safe_quiet
    accurate = _trial(0.0, 0.0, 0.004, 11.0)
    assert min([safe_quiet, accurate], key=safety_tuning.monitor_key) is accurate


@pytest.mark.slow
def test_the_rule_runs_every_candidate_on_the_same_episodes():
    ring = ProximityRing()
    cands = [(SafetyLayer(margin=m), CollisionMonitor(stop=s)) for m, s in ((0.0, 0.05), (0.15, 0.10))]
    best, own, trials = safety_tuning.tune_monitor(ring, cands, n_episodes=2, methods=("GEO-IS",))
    assert best in cands and len(trials) == 2 and own == {"GEO-IS": best}  # one controller: its own is the best
    for t in trials:
        assert all(0.0 <= x <= 1.0 for x in (*t.collision_fraction, *t.false_stop_fraction, *t.stopped_fraction))
        assert t.false_stop_fraction[0] <= t.stopped_fraction[0] and np.isfinite(t.mle_cm[0])


def test_bad_tuning_inputs_are_clear_errors():
    with pytest.raises(ValueError, match="at least one candidate"):
        safety_tuning.tune_monitor(ProximityRing(), [])
    with pytest.raises(ValueError, match="ring must be a ProximityRing"):
        safety_tuning.tune_monitor(None, [(SafetyLayer(), CollisionMonitor())])
    with pytest.raises(ValueError, match="unknown ranging kind"):
        safety_tuning.tune_monitor(ProximityRing(), [(SafetyLayer(), CollisionMonitor())], kind="ideal")


def test_flybys_cross_the_robots_start_at_the_stated_speeds():
    from jaxuwb.sim.scenarios import tag_position

    motions = safety_tuning.flyby_motions(32, seed=1)
    t = jnp.linspace(0.0, 30.0, 301)
    path = np.asarray(jax.vmap(lambda m: jax.vmap(lambda s: tag_position(m, s))(t))(motions))  # (32, 301, 2)
    speed = np.linalg.norm(np.diff(path, axis=1), axis=-1) / 0.1
    assert np.all((speed > 0.1 - 1e-3) & (speed < 0.4 + 1e-3))
    closest = np.linalg.norm(path, axis=-1).min(1)
    assert np.all(closest <= 0.5 + 1e-3)  # each passes the start within its offset
    assert np.all(np.linalg.norm(path[:, 0], axis=-1) >= 1.5)


@pytest.mark.slow
def test_safety_rule_mechanics():
    """The rule on a handful of episodes: the unshielded controllers first, one trial per
    candidate, fewest collisions chosen — overall and for each controller on its own runs; no
    candidate is an error. The order: collisions, then keeping 5 cm clear of d_m, then the MLE."""
    from jaxuwb.safety.barrier import SafetyLayer

    cands = [SafetyLayer(estimate="nlls", margin=0.05), SafetyLayer(estimate="nlls", margin=0.15)]
    best, own, trials = safety_tuning.tune_safety(cands, n_episodes=4, methods=("GEO-IS",))
    assert [t.layer for t in trials] == [None, *cands] and best in cands and list(own) == ["GEO-IS"]
    for t in trials:
        assert len(t.collision_fraction) == len(t.flyby_collision_fraction) == 1
    for index, chosen in ((None, best), (0, own["GEO-IS"])):
        keys = [safety_tuning.safety_key(t, index) for t in trials[1:]]
        assert keys[[t.layer for t in trials[1:]].index(chosen)] == min(keys)
    near = safety_tuning.SafetyTrial(cands[0], (0.0, 0.0), (0.0, 0.0), (0.37, 0.5), (20.0, 20.0))
    clear = near._replace(closest_m=(0.41, 0.5), mle_cm=(22.0, 22.0))
    hit = clear._replace(collision_fraction=(0.001, 0.0), mle_cm=(1.0, 1.0))
    assert sorted([hit, near, clear], key=lambda t: safety_tuning.safety_key(t, 0)) == [clear, near, hit]
    assert safety_tuning.safety_key(near, 1) < safety_tuning.safety_key(
        clear, 1
    )  # both kept clear for controller 1: MLE decides
    with pytest.raises(ValueError, match="at least one candidate"):
        safety_tuning.tune_safety([], n_episodes=4)
    with pytest.raises(ValueError, match="unknown ranging kind 'ideal'"):
        safety_tuning.tune_safety(cands, n_episodes=4, kind="ideal")
