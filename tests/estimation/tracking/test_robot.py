"""Tests of ``jaxuwb.estimation.tracking.robot``: the robot's numpy filter."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

import jaxuwb as ju
from jaxuwb.assessment import evaluation
from jaxuwb.deploy import inference
from jaxuwb.estimation import estimators, tracking
from jaxuwb.estimation.tracking import robot, runner
from jaxuwb.sim.scenarios import scenario


def test_the_policy_module_serves_the_same_tracker():
    assert inference.TagTracker is robot.TagTracker


@pytest.mark.slow
def test_tag_tracker_is_the_simulators_filter():
    """The robot's numpy filter, stepped reading by reading, is the JAX filter over the whole track."""

    ctrl = evaluation.controller("GEO-IS", "realistic")
    r = evaluation.rollout(ctrl, scenario("circle", 0.85), 1, seed=5)
    sens = evaluation.sensing(ctrl.env)
    track = estimators.Track(r.ranges, r.valid, r.command, jnp.full(1, 0.1))
    ref = runner.run(track, ctrl.env.anchor_array, tracking.TUNED["realistic"], sens)
    z, valid = np.asarray(r.ranges, np.float64), np.asarray(r.valid)
    for i in range(1):
        onboard = robot.TagTracker(ctrl.env.anchor_array, "realistic", 0.1, sens.sequential, sens.footprint)
        got = []
        for k in range(150):  # half an episode, reading by reading
            reading = np.where(valid[i, k], z[i, k], np.nan)  # a lost range arrives as NaN
            got.append(onboard.step(reading, np.asarray(r.command[i, k]))[0])
        np.testing.assert_allclose(np.array(got), np.asarray(ref.mean[i, :150, :2]), atol=1e-4)


def test_tag_tracker_bad_input():
    t = robot.TagTracker(ju.anchors.IS)
    with pytest.raises(ValueError, match="every range valid"):
        t.step([0.8, np.nan, 0.9])
    with pytest.raises(ValueError, match="a reading has 3 ranges"):
        t.step([0.8, 0.9])
    t.step([0.8, 0.85, 1.1])
    with pytest.raises(ValueError, match=r"command\[0\] must be a finite number"):
        t.step([0.8, 0.85, 1.1], (np.nan, 0.0))
    with pytest.raises(ValueError, match="unknown filter tuning 'sonar'"):
        robot.TagTracker(ju.anchors.IS, "sonar")
    with pytest.raises(ValueError, match="need at least 3 anchors"):
        robot.TagTracker(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="collinear"):
        robot.TagTracker([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]])
    for t_s in (0.0, -0.1, float("nan")):
        with pytest.raises(ValueError, match="TagTracker.t_s"):
            robot.TagTracker(ju.anchors.IS, t_s=t_s)
    with pytest.raises(ValueError, match="footprint"):
        robot.TagTracker(ju.anchors.IS, footprint=(0.28, -1.0))
