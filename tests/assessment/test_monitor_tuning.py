"""Tests of ``jaxuwb.assessment.monitor_tuning``: the rule's order, its mechanics on a small case,
and clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from jaxuwb.assessment import monitor_tuning as mt
from jaxuwb.control.safety import SafetyLayer
from jaxuwb.deploy.monitor import CollisionMonitor
from jaxuwb.sensing.proximity import ProximityRing


def _trial(col, fly, false, mle):
    return mt.MonitorTrial(SafetyLayer(), CollisionMonitor(), (col,), (fly,), (false,), (0.0,), (mle,))


def test_the_rule_prefers_fewer_collisions_then_few_false_stops_then_accuracy():
    safe_noisy = _trial(0.0, 0.0, 0.05, 10.0)
    safe_quiet = _trial(0.0, 0.0, 0.005, 12.0)
    unsafe = _trial(0.001, 0.0, 0.0, 8.0)
    assert min([unsafe, safe_noisy, safe_quiet], key=mt.monitor_key) is safe_quiet
    accurate = _trial(0.0, 0.0, 0.004, 11.0)
    assert min([safe_quiet, accurate], key=mt.monitor_key) is accurate


@pytest.mark.slow
def test_the_rule_runs_every_candidate_on_the_same_episodes():
    ring = ProximityRing()
    cands = [(SafetyLayer(margin=m), CollisionMonitor(stop=s)) for m, s in ((0.0, 0.05), (0.15, 0.10))]
    best, own, trials = mt.tune_monitor(ring, cands, n_episodes=2, methods=("GEO-IS",))
    assert best in cands and len(trials) == 2 and own == {"GEO-IS": best}  # one controller: its own is the best
    for t in trials:
        assert all(0.0 <= x <= 1.0 for x in (*t.collision_fraction, *t.false_stop_fraction, *t.stopped_fraction))
        assert t.false_stop_fraction[0] <= t.stopped_fraction[0] and np.isfinite(t.mle_cm[0])


def test_bad_tuning_inputs_are_clear_errors():
    with pytest.raises(ValueError, match="at least one candidate"):
        mt.tune_monitor(ProximityRing(), [])
    with pytest.raises(ValueError, match="ring must be a ProximityRing"):
        mt.tune_monitor(None, [(SafetyLayer(), CollisionMonitor())])
    with pytest.raises(ValueError, match="unknown ranging kind"):
        mt.tune_monitor(ProximityRing(), [(SafetyLayer(), CollisionMonitor())], kind="ideal")
