"""Tests of ``jaxuwb.assessment.rollouts``: what a rollout records, and the inputs it refuses."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from jaxuwb.assessment import rollouts as E
from jaxuwb.control.methods import controller
from jaxuwb.sim import actuation as A
from jaxuwb.sim.scenarios import scenario


@pytest.mark.slow
def test_odometry_is_what_the_wheels_executed_and_the_filter_propagates_with_it():
    ideal = controller("AUL-IS")
    r = E.rollout(ideal, scenario("square", 0.85), 4, duration=5.0)
    np.testing.assert_array_equal(np.asarray(r.odometry), np.asarray(r.command))  # an ideal robot executes its command
    # a lagging, late, limited (slip-free) drive train: the odometry integrates to the true path, the command does not
    drive = A.Actuation(lag=0.15, accel_max=1.0, alpha_max=4.0, latency=1)
    ctrl = controller("AUL-IS", actuation=drive)
    r = E.rollout(ctrl, scenario("square", 0.85), 4, duration=5.0)
    odo, cmd, pose = (np.asarray(x, np.float64) for x in (r.odometry, r.command, r.pose))
    t_s = ctrl.env.t_s
    step = (
        lambda vw: (
            pose[:, :-1]
            + t_s
            * np.stack(  # noqa: E731
                [vw[:, 1:, 0] * np.cos(pose[:, :-1, 2]), vw[:, 1:, 0] * np.sin(pose[:, :-1, 2]), vw[:, 1:, 1]], -1
            )
        )
    )
    np.testing.assert_allclose(step(odo), pose[:, 1:], atol=1e-4)
    assert np.abs(step(cmd) - pose[:, 1:]).max() > 1e-3
    # the filter reads the odometry: with the bare command instead it does worse
    real = controller("AUL-IS", "realistic", "realistic")
    r = E.rollout(real, scenario("line", 0.85), 64, estimator="ekf")
    blind = E.reestimate(real, r._replace(odometry=None), "ekf")
    assert float(np.mean(r.error)) < 0.95 * float(np.mean(blind.error))


def test_rollout_batch_refuses_numbers_no_robot_has():
    import dataclasses

    import jax.numpy as jnp

    ctrl = controller("SUL-IS", "realistic")
    p = ctrl.env.params()
    motions = jax.tree.map(lambda x: jnp.asarray(x)[None], scenario("front", 0.85))
    keys = jax.random.split(jax.random.PRNGKey(0), 1)
    for bad, says in (
        (dataclasses.replace(p, t_s=np.float32(np.nan)), "t_s"),
        (dataclasses.replace(p, t_s=np.float32(1e-6)), "t_s"),
        (dataclasses.replace(p, noise=dataclasses.replace(p.noise, sigma=np.float32(-0.1))), "sigma"),
        (dataclasses.replace(p, noise=dataclasses.replace(p.noise, dropout_prob=np.float32(1.5))), "dropout_prob"),
    ):
        with pytest.raises(ValueError, match=says):
            E.rollout_batch(ctrl, motions, keys, duration=1.0, env_params=bad)
    r = E.rollout_batch(ctrl, motions, keys, duration=1.0, env_params=p)  # the good numbers run
    assert np.all(np.isfinite(np.asarray(r.estimate)))


def test_rollout_refuses_an_empty_batch():
    ctrl = controller("SUL-IS")
    for n in (0, -3, 2.0):
        with pytest.raises(ValueError, match="n_realizations must be an integer"):
            E.rollout(ctrl, scenario("front", 0.85), n)
    with pytest.raises(ValueError, match="at least one TagMotion"):
        E.rollout_cells(ctrl, [], 4)
