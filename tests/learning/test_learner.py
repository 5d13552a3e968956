"""``jaxuwb.learning.learner``: Brax SAC's learner as functions of one seed's state (its agreement with
Brax's own ``sac.train``, seed for seed: tests/learning/test_seeds.py)."""

from __future__ import annotations

import numpy as np

from jaxuwb.learning import learner


def test_eval_metrics_are_reported_as_brax_s_evaluator_reports_them():
    class M:  # one seed's evaluation over 4 episodes
        episode_steps = np.array([300.0, 300.0, 150.0, 0.0])
        episode_metrics = {
            "reward": np.array([10.0, 20.0, 30.0, 40.0]),
            "dist_per_step": np.array([300.0, 0.0, 150.0, 5.0]),
        }

    out = learner.eval_metrics(M(), seconds=2.0, steps_per_unroll=1200, training={"training/sps": 9.0})
    assert out["eval/episode_reward"] == 25.0 and np.isclose(out["eval/episode_reward_std"], np.std([10, 20, 30, 40]))
    assert out["eval/episode_dist_per_step"] == np.mean([1.0, 0.0, 1.0, 5.0])  # per step: over each length, ≥ 1
    assert out["eval/avg_episode_length"] == 187.5 and out["eval/sps"] == 600.0 and out["training/sps"] == 9.0
    assert learner.EXPLORE == "exploration_noise"
