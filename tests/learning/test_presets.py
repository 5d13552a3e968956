"""Tests of ``jaxuwb.learning.presets``."""

from __future__ import annotations

import numpy as np
import pytest

from jaxuwb.learning.training import TrainConfig
from jaxuwb.sim import actuation as A
from jaxuwb.sim import config as C
from jaxuwb.sim.config import EnvConfig


def test_presets_pick_their_reward():
    assert TrainConfig.preset("default").env == C.EnvConfig().with_reward("aligned")
    assert TrainConfig.preset("paper").env == C.EnvConfig()
    assert TrainConfig.preset("default", reward="paper").env == C.EnvConfig()
    eq = TrainConfig.preset("default", env=C.EnvConfig(anchors="EQ", history=5))
    assert eq.env.anchors == "EQ" and eq.env.history == 5 and eq.env.r_max == C.ALIGNED_R_MAX


def test_robust_preset():
    from jaxuwb.learning.training import ROBUST_MOTION, TrainConfig
    from jaxuwb.sensing.noise import RandomizedNoise

    cfg = TrainConfig.preset("robust")
    assert isinstance(cfg.env.noise, RandomizedNoise) and cfg.env.actuation == A.Actuation()
    assert cfg.env.motion == ROBUST_MOTION and ROBUST_MOTION.spawn == (0.6, 2.5)
    peak = 2 * np.pi * ROBUST_MOTION.frequency[1] * ROBUST_MOTION.amplitude[1]
    assert np.hypot(peak, peak) <= 0.45
    assert cfg.env.loss_bounds().argmin[0] == pytest.approx(C.ALIGNED_HOLD_DISTANCE, abs=0.011)


def test_drive_preset_varies_the_drive_train_alone():
    """The drive preset is the robust one with every episode's actuation drawn between the two ends
    of DRIVE_TRAINS and an actor that sees its last DRIVE_COMMANDS commands: its ``vary`` differs
    from it in the actuation only, so the reward's numbers and the ranging are not randomised twice."""
    import dataclasses

    from jaxuwb.learning import presets

    robust, drive = TrainConfig.preset("robust"), TrainConfig.preset("drive")
    env = drive.env
    assert env.command_history == presets.DRIVE_COMMANDS > 0
    assert env.actor_observation_size == 30 + 2 * env.command_history
    assert (env.actuation, env.vary.actuation) == presets.DRIVE_TRAINS
    assert dataclasses.replace(env.vary, actuation=env.actuation) == dataclasses.replace(env, vary=None)
    assert dataclasses.replace(env, actuation=A.Actuation(), command_history=0, vary=None) == robust.env
    lo, hi = presets.DRIVE_TRAINS
    assert (lo.lag, hi.lag, lo.slip, hi.slip, lo.latency, hi.latency) == (0.0, 0.3, 0.0, 0.05, 0, 1)
    real = A.ACTUATIONS["realistic"]
    assert hi.accel_max <= real.accel_max <= lo.accel_max and hi.alpha_max <= real.alpha_max <= lo.alpha_max
    assert env.actuated and env.slipping and drive.network_factory().keywords["actor_size"] == 36
    assert TrainConfig.preset("drive", command_history=0).env.actor_observation_size == 30
    assert TrainConfig.preset("robust", command_history=2).env.command_history == 2


def test_presets():
    paper = TrainConfig.preset("paper")
    assert paper.policy_hidden == paper.q_hidden == (256, 256, 256)
    assert paper.learning_rate == 3e-4 and paper.discounting == 0.99 and paper.batch_size == 256
    assert TrainConfig.preset("default").policy_hidden == (64, 64)
    with pytest.raises(ValueError, match="default, paper, robust, drive"):
        TrainConfig.preset("huge")
    with pytest.raises(ValueError):
        TrainConfig(num_envs=0)


def test_paper_reward_stays_available():
    from jaxuwb.commands import train as cli

    cfg = TrainConfig.preset("default", reward="paper")
    assert cfg.env == EnvConfig() and cfg.env.loss.alpha == 10.0 and cfg.env.r_max == 3.0
    with pytest.raises(SystemExit):
        cli.main(["--reward", "nope"])
    with pytest.raises(SystemExit):
        cli.main(["--seed", "1", "--seeds", "2", "3"])
    for bad in ("-1", "101", "two"):
        with pytest.raises(SystemExit):
            cli.main(["--command-history", bad])


def test_massive_preset_is_the_default_env_with_thousands_of_envs():
    from jaxuwb.learning.presets import MASSIVE

    cfg = TrainConfig.preset("massive")
    assert cfg.env == TrainConfig.preset("default").env
    assert cfg.num_envs == MASSIVE["num_envs"] >= 2048 and cfg.batch_size == MASSIVE["batch_size"]
    assert cfg.policy_hidden == TrainConfig().policy_hidden
    # the replay buffer holds the whole run: Brax's queue rolls its whole buffer on every insert once full
    assert cfg.max_replay_size >= cfg.num_timesteps
    assert TrainConfig.preset("massive", seed=3, num_timesteps=10**6).num_timesteps == 10**6
