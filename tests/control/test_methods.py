"""Tests of ``jaxuwb.control.methods``."""

from __future__ import annotations

import dataclasses
import shutil

import jax
import numpy as np
import pytest

from jaxuwb.assessment import evaluation
from jaxuwb.assessment import evaluation as E
from jaxuwb.commands import campaign
from jaxuwb.control import methods, policy
from jaxuwb.deploy import checkpoint
from jaxuwb.sim import config as C
from jaxuwb.sim import robot
from jaxuwb.sim.scenarios import scenario
from tests.helpers import ROOT


def test_method_and_scenario_names_round_trip():
    for m in evaluation.METHODS:
        assert evaluation.controller(m).name == m
    rows = campaign.run_cells(["SUL-IS"], [85.0], 2, log=lambda *_: None)
    assert [r["scenario"] for r in rows] == list(campaign.SCENARIOS)


def test_bad_names():
    with pytest.raises(ValueError, match="unknown method 'AUL-XX'; valid: ") as err:
        E.evaluate("AUL-XX", "line", 0.85, n_realizations=2)
    listed = str(err.value).split("valid: ")[1]
    for name in ("SUL-EQ", "SUL-IS", "AUL-EQ", "AUL-IS", "GEO-IS", "AUL-IS-robust", "checkpoint path"):
        assert listed.count(name + ",") + listed.count(name + " ") == 1, name  # each valid name once
    with pytest.raises(ValueError, match="front, side"):
        E.evaluate("SUL-IS", "spiral", 0.85, n_realizations=2)
    with pytest.raises(ValueError, match="distance"):
        E.evaluate("SUL-IS", "line", -1.0, n_realizations=2)
    with pytest.raises(ValueError, match="n_realizations"):
        E.evaluate("SUL-IS", "line", 0.85, n_realizations=0)
    with pytest.raises(ValueError, match="got the controller 'SUL-IS'; score a built controller with"):
        E.evaluate(E.controller("SUL-IS"), "line", 0.85, n_realizations=2)


@pytest.mark.slow
def test_checkpoint_stores_its_env_and_evaluation_uses_it(tmp_path):
    env = C.EnvConfig(t_s=0.2, v_max=0.3, history=5).with_reward("aligned")
    spec = policy.PolicySpec.from_env(env, (8, 8))
    params = policy.Policy(spec, None).init_params(jax.random.PRNGKey(0))
    path = policy.save(tmp_path / "p.npz", spec, params)
    assert policy.load(path).spec.env == env
    ctrl = evaluation.controller(path)
    assert ctrl.env == dataclasses.replace(env, terminate_on_collision=False)
    # the rollout length follows duration / t_s, not episode_steps
    r = evaluation.rollout(ctrl, scenario("front", 0.85), 2)
    assert r.tag.shape[1] == 151
    r = evaluation.rollout(ctrl, scenario("front", 0.85, 12.0), 2, duration=12.0)
    assert r.tag.shape[1] == 61


def test_rewritten_checkpoint_is_read_again(tmp_path):
    env = C.EnvConfig()
    spec = policy.PolicySpec.from_env(env, (8, 8))
    net = policy.Policy(spec, None)
    path = tmp_path / "p.npz"
    policy.save(path, spec, net.init_params(jax.random.PRNGKey(0)))
    a = evaluation.evaluate(path, "line", 0.85, n_realizations=4)
    policy.save(path, spec, jax.tree.map(lambda x: x * 0, net.init_params(jax.random.PRNGKey(1))))
    b = evaluation.evaluate(path, "line", 0.85, n_realizations=4)
    assert a.mu_cm != b.mu_cm
    # zero weights → zero action → the static twin's numbers
    assert b.mu_cm == pytest.approx(evaluation.evaluate("SUL-IS", "line", 0.85, n_realizations=4).mu_cm, rel=1e-5)


def test_controller_on_a_robot(tmp_path):
    square = robot.load(ROOT / "robots" / "square4.toml")
    sul = evaluation.controller("sul", None, robot=square)
    assert sul.name == "SUL-square-4-anchors" and sul.env.n_anchors == 4 and sul.env.footprint == (0.4, 0.3)
    assert evaluation.controller(sul.name, None, robot=square) is sul
    r = evaluation.evaluate("GEO", "circle", 0.85, 4, robot=square, noise=None, duration=3.0)
    assert np.isfinite(r.mu_cm)
    with pytest.raises(
        ValueError,
        match=r"for robot 'square-4-anchors'; valid: GEO, GEO-filter, GEO-tracking, GEO-weave, SUL or a checkpoint",
    ):
        evaluation.controller("AUL-IS", robot=square)
    with pytest.raises(ValueError, match="or with a robot description GEO, GEO-filter, GEO-tracking, GEO-weave, SUL"):
        evaluation.controller("SUL")  # a robot method needs the robot
    with checkpoint.locate("aul-is") as shipped:  # a checkpoint trained for the paper's robot
        shutil.copy(shipped, tmp_path / "is.npz")
    with pytest.raises(ValueError, match="another robot"):
        evaluation.controller(tmp_path / "is.npz", robot=square)


def test_a_controller_carries_the_method_its_tunings_are_filed_under():
    from jaxuwb.safety import barrier, shielding

    ctrl = methods.controller("aul-is-robust", "realistic")
    assert ctrl.tuned_as == "AUL-IS-robust"
    renamed = ctrl._replace(name="my policy")  # a name is a label: the tuning follows the method
    assert shielding.shielded(renamed).shield == barrier.TUNED_FOR["realistic"]["AUL-IS-robust"]
    hand_built = methods.Controller("AUL-IS-robust", ctrl.env, ctrl.act, ctrl.params)
    assert shielding.shielded(hand_built).shield == barrier.TUNED["realistic"]  # no method: the tuning for any
