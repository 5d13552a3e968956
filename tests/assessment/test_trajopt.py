"""The open-loop floor (``jaxuwb.assessment.trajopt``) and ``python -m studies.floor``."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest

from jaxuwb.assessment import evaluation, trajopt
from jaxuwb.control.methods import controller
from jaxuwb.sim.actuation import ACTUATIONS
from jaxuwb.sim.scenarios import scenario
from studies import floor as floor_cli


def test_an_open_loop_controller_executes_its_actions_in_turn():
    env = controller("GEO-IS", "paper").env
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (10, 2)).astype(np.float32)
    r = evaluation.rollout(trajopt.open_loop(env, actions), scenario("line", 0.85, 1.0), 2, duration=1.0)
    np.testing.assert_allclose(
        np.asarray(r.command)[:, 1:], np.broadcast_to(actions * [env.v_max, env.omega_max], (2, 10, 2)), rtol=1e-6
    )
    pose = np.zeros(3)  # the unicycle in numpy (float64), integrated by hand
    for v, w in actions * [env.v_max, env.omega_max]:
        pose = pose + env.t_s * np.array([v * np.cos(pose[2]), v * np.sin(pose[2]), w])
    np.testing.assert_allclose(np.asarray(r.pose)[0, -1], pose, atol=1e-5)
    np.testing.assert_array_equal(np.asarray(r.pose)[0], np.asarray(r.pose)[1])  # the same path in every realization


def test_open_loop_refuses_bad_sequences():
    env = controller("GEO-IS", "paper").env
    with pytest.raises(ValueError, match=r"shape \(T, 2\)"):
        trajopt.open_loop(env, np.zeros((10, 3)))
    with pytest.raises(ValueError, match="finite and in"):
        trajopt.open_loop(env, np.full((10, 2), 1.5))
    with pytest.raises(ValueError, match="finite and in"):
        trajopt.open_loop(env, np.full((10, 2), np.nan))
    with pytest.raises(ValueError, match=r"needs \(10, 2\)"):  # 5 actions for a 1 s rollout
        evaluation.rollout(trajopt.open_loop(env, np.zeros((5, 2))), scenario("line", 0.85, 1.0), 1, duration=1.0)
    slipping = dataclasses.replace(env, actuation=ACTUATIONS["realistic"])
    with pytest.raises(ValueError, match="deterministic robot"):
        trajopt.optimise(slipping, scenario("line", 0.85, 1.0), np.zeros((10, 2)), progress=None)
    with pytest.raises(ValueError, match="FloorConfig.iterations"):
        trajopt.FloorConfig(iterations=0)


def test_holding_is_the_mean_distance_and_the_bearing_spread():
    t = np.arange(101) * 0.1
    bearing = np.radians(30.0) * np.sin(2 * np.pi * t / 2.5)  # two whole periods from 5 s on
    tag = 0.8 * np.stack([np.cos(bearing), np.sin(bearing)], -1)
    d, sd = evaluation.holding(tag[None], 0.1, 5.0)
    assert d == pytest.approx(0.8)
    assert sd == pytest.approx(np.degrees(bearing[50:]).std(), rel=1e-5)
    assert sd == pytest.approx(30.0 / np.sqrt(2), rel=0.02)  # a sine's standard deviation
    with pytest.raises(ValueError, match="none from 12"):
        evaluation.holding(tag, 0.1, 12.0)


@pytest.mark.slow
def test_the_floor_command_optimises_and_scores_on_the_same_realizations(tmp_path, capsys):
    out = floor_cli.main(["--smoke", "--noises", "paper", "--scenarios", "line", "--out", str(tmp_path / "floor")])
    printed = capsys.readouterr().out
    assert "ETA" in printed and "floor ÷ GEO-IS-tracking" in printed
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [r["method"] for r in rows] == ["floor", "GEO-IS-tracking", "GEO-IS-weave", "AUL-IS-robust"]
    for r in rows:
        assert np.isfinite(float(r["mu_cm"])) and float(r["mu_cm"]) > 0
    actions = np.load(out / "actions.npz")["paper/line"]
    assert actions.shape == (30, 2) and np.abs(actions).max() <= 1.0  # a 3 s smoke episode at 0.1 s
    assert np.load(out / "actions.npz")["paper/line/objective"].shape == (2,)
    for name in ("floor.png", "objective.png"):
        assert (out / name).stat().st_size > 10_000
    assert (out / "results.md").exists()
    # the floor as scored is the sequence in actions.npz, on the evaluation's realizations
    motion = scenario("line", 0.85, 3.0)
    env = controller("GEO-IS-tracking", "paper").env
    again = trajopt.score(trajopt.open_loop(env, actions), motion, 4, duration=3.0, hold_after=1.5)
    assert again.stats.mu_cm == pytest.approx(float(rows[0]["mu_cm"]), rel=1e-4)


@pytest.mark.slow
def test_optimise_keeps_the_best_iterate_of_a_falling_objective():
    env = controller("GEO-IS-tracking", "paper").env  # the paper's ranging: the cheaper program to differentiate
    motion = scenario("line", 0.85, 2.0)
    start = trajopt.start_actions("GEO-IS-tracking", "paper", motion, env, 2.0)
    assert start.shape == (20, 2)
    config = trajopt.FloorConfig(realizations=2, iterations=6, chunk=3, learning_rate=0.02)
    f = trajopt.optimise(env, motion, start, config, progress=None)
    assert f.history.shape == (6, 3) and np.all(np.isfinite(f.history))
    assert f.history[f.best, 0] == f.history[:, 0].min() and f.history[:, 0].min() < f.history[0, 0]
    # the kept actions' objective is the best one recorded (the same keys, the same program)
    keys = trajopt.optimisation_keys(config)
    err, hit = trajopt.objective_terms(f.actions, motion, keys, trajopt._differentiable(env), config)
    assert float(err + config.collision_weight * hit) == pytest.approx(float(f.history[f.best, 0]), rel=1e-4)
