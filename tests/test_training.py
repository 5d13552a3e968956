import dataclasses
import functools
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from experiments.train import SMOKE
from jaxuwb.control import policy
from jaxuwb.learning.training import TrainConfig, make_networks, train
from jaxuwb.sim.config import EnvConfig

ROOT = Path(__file__).resolve().parents[1]

TINY = dict(SMOKE, env=EnvConfig(episode_steps=50))


def test_factory_isolates_slices():
    nets = make_networks(33, 2, actor_size=30)
    kp, kq, ko = jax.random.split(jax.random.PRNGKey(0), 3)
    pp, qp = nets.policy_network.init(kp), nets.q_network.init(kq)
    obs = jax.random.normal(ko, (8, 33))
    act = jnp.tanh(obs[:, :2])
    other_priv = obs.at[:, 30:].set(jax.random.normal(kq, (8, 3)))
    other_actor = obs.at[:, :30].set(jax.random.normal(kp, (8, 30)))
    pol = lambda o: nets.policy_network.apply(None, pp, o)  # noqa: E731
    q = lambda o: nets.q_network.apply(None, qp, o, act)  # noqa: E731
    np.testing.assert_array_equal(pol(obs), pol(other_priv))
    np.testing.assert_array_equal(q(obs), q(other_actor))
    # and each does read its own slice
    assert not np.allclose(pol(obs), pol(other_actor))
    assert not np.allclose(q(obs), q(other_priv))
    with pytest.raises(ValueError):
        make_networks(33, 2, actor_size=33)


def test_one_draw_init_is_brax_lecun_uniform():
    """Same tree, shapes and distribution as flax's init of Brax's MLPs: kernels uniform in
    ±√(3/fan_in), biases zero."""
    from brax.training import networks

    nets = make_networks(33, 2, actor_size=30)
    flax_q = networks.make_q_network(3, 2, hidden_layer_sizes=(64, 64))
    ours, theirs = nets.q_network.init(jax.random.PRNGKey(0)), flax_q.init(jax.random.PRNGKey(0))
    assert jax.tree.structure(ours) == jax.tree.structure(theirs)
    for (path, w), v in zip(jax.tree_util.tree_flatten_with_path(ours)[0], jax.tree.leaves(theirs)):
        assert w.shape == v.shape and w.dtype == v.dtype
        if path[-1].key == "bias":
            assert not np.any(np.asarray(w))
        else:
            limit = np.sqrt(3.0 / w.shape[0])
            assert np.abs(w).max() <= limit and np.abs(w).max() > 0.9 * limit
            if w.size >= 4096:
                assert np.std(w) == pytest.approx(limit / np.sqrt(3), rel=0.05)
    p1, p2 = nets.policy_network.init(jax.random.PRNGKey(1)), nets.policy_network.init(jax.random.PRNGKey(2))
    assert not np.array_equal(p1["params"]["hidden_0"]["kernel"], p2["params"]["hidden_0"]["kernel"])


def test_evaluator_compiles_once():
    """Brax's first eval state is uncommitted; ours is committed, so later evals reuse the program."""
    from brax.training import acting
    from brax.training.agents.sac import networks as sac_networks

    from jaxuwb.learning.env import UWBEnv, wrap_for_training
    from jaxuwb.learning.training import _CommittedEvaluator, _one_eval_program

    with _one_eval_program():
        assert acting.Evaluator is _CommittedEvaluator
    assert acting.Evaluator is not _CommittedEvaluator
    env = UWBEnv(EnvConfig(episode_steps=5))
    nets = make_networks(33, 2, actor_size=30)
    make_policy = functools.partial(sac_networks.make_inference_fn(nets), deterministic=True)
    ev = _CommittedEvaluator(
        wrap_for_training(env),
        make_policy,
        num_eval_envs=4,
        episode_length=5,
        action_repeat=1,
        key=jax.random.PRNGKey(0),
    )
    params = jax.device_put((None, nets.policy_network.init(jax.random.PRNGKey(1))), jax.devices()[0])
    for _ in range(3):
        ev.run_evaluation(params, {})
    assert ev._generate_eval_unroll._cache_size() == 1


def test_presets():
    paper = TrainConfig.preset("paper")
    assert paper.policy_hidden == paper.q_hidden == (256, 256, 256)
    assert paper.learning_rate == 3e-4 and paper.discounting == 0.99 and paper.batch_size == 256
    assert TrainConfig.preset("default").policy_hidden == (64, 64)
    with pytest.raises(ValueError, match="default, paper"):
        TrainConfig.preset("huge")
    with pytest.raises(ValueError):
        TrainConfig(num_envs=0)


def test_same_seed_same_parameters():
    cfg = TrainConfig(**TINY)
    a, b = train(cfg), train(cfg)
    for x, y in zip(jax.tree.leaves(a.params), jax.tree.leaves(b.params)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    c = train(dataclasses.replace(cfg, seed=1))
    assert not all(
        np.array_equal(np.asarray(x), np.asarray(y))
        for x, y in zip(jax.tree.leaves(a.params), jax.tree.leaves(c.params))
    )
    assert all(np.isfinite(m["eval/episode_reward"]) for _, _, m in a.history)


def test_cli_tiny_run_writes_loadable_checkpoint(tmp_path):
    from experiments import train as cli

    out = cli.main(["--smoke", "--out", str(tmp_path / "run"), "--summary-realizations", "4"])
    for name in (
        "config.json",
        "policy.npz",
        "metrics.jsonl",
        "metrics.csv",
        "training_curve.png",
        "summary.md",
        "summary.json",
    ):
        assert (out / name).is_file(), name
    pol = policy.load(out / "policy.npz")
    a = pol(np.ones(30))
    assert a.shape == (2,) and np.all(np.abs(np.asarray(a)) <= 1)
    lines = (out / "metrics.jsonl").read_text().splitlines()
    assert len(lines) >= 2


def test_two_host_devices_tiny_run():
    code = (
        "import jax; assert len(jax.devices()) == 2\n"
        "from jaxuwb.sim.config import EnvConfig\n"
        "from jaxuwb.learning.training import TrainConfig, train\n"
        "from experiments.train import SMOKE\n"
        "r = train(TrainConfig(**SMOKE, env=EnvConfig(episode_steps=50)))\n"
        "import math; assert all(math.isfinite(m['eval/episode_reward']) for _, _, m in r.history)\n"
    )
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", PYTHONPATH=str(ROOT))
    subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=600)


def test_missing_and_corrupt_checkpoints(tmp_path):
    with pytest.raises(FileNotFoundError):
        policy.load(tmp_path / "nope.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a valid"):
        policy.load(bad)

    # right format, wrong shapes
    spec = policy.PolicySpec("IS", 10, 0.1, 0.5, 2.0, (8, 8))
    pol = policy.Policy(spec, None)
    params = pol.init_params(jax.random.PRNGKey(0))
    good = policy.save(tmp_path / "good.npz", spec, params)
    assert policy.load(good)(np.zeros(30)).shape == (2,)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:200])
    with pytest.raises(ValueError, match="not a valid"):
        policy.load(truncated)
    wrong = policy.save(tmp_path / "wrong.npz", dataclasses.replace(spec, hidden=(16, 16)), params)
    with pytest.raises(ValueError, match="do not match"):
        policy.load(wrong)


def test_wrong_observation_size():
    spec = policy.PolicySpec("IS", 10, 0.1, 0.5, 2.0, (8, 8))
    pol = policy.Policy(spec, policy.Policy(spec, None).init_params(jax.random.PRNGKey(0)))
    with pytest.raises(ValueError, match=r"\(\.\.\., 30\)"):
        pol(np.zeros(33))
    assert pol(np.zeros((5, 30))).shape == (5, 2)


def test_cli_several_seeds_write_a_seed_report(tmp_path):
    import csv

    from experiments import train as cli

    out = cli.main(["--smoke", "--seeds", "3", "1", "--out", str(tmp_path / "many"), "--summary-realizations", "2"])
    for s in (3, 1):
        assert (out / f"s{s}" / "policy.npz").is_file() and (out / f"s{s}" / "summary.md").is_file()
    with open(out / "seeds.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["seed"] for r in rows] == ["3", "1", "mean", "std", "min", "max"]
    assert sum(r["selected"] == "1" for r in rows) == 1
    for col in ("front_cm", "side_cm", "behind_cm", "line_cm", "circle_cm", "square_cm"):
        vals = [float(r[col]) for r in rows[:2]]
        assert float(rows[2][col]) == pytest.approx(np.mean(vals), abs=1e-3)
        assert float(rows[4][col]) == pytest.approx(min(vals), abs=1e-3)
    md = (out / "seeds.md").read_text()
    assert "mean ± std" in md and "min – max" in md and "Selected for shipping" in md


def test_shipping_rule_is_the_median_training_return():
    from experiments.train import select_seed

    recs = [
        dict(seed=s, final_eval_return=r, line_cm=m)
        for s, r, m in [(0, 280.0, 9.0), (1, 290.0, 12.0), (2, 285.0, 8.0), (3, 270.0, 7.0), (4, 288.0, 11.0)]
    ]
    assert select_seed(recs) == 2  # median return, whatever the evaluation numbers say
    assert select_seed(recs[:4]) == 0  # even count: the lower median (270, **280**, 285, 290)
    assert select_seed(recs[:1]) == 0


def test_paper_reward_stays_available():
    from experiments import train as cli

    cfg = TrainConfig.preset("default", reward="paper")
    assert cfg.env == EnvConfig() and cfg.env.loss.alpha == 10.0 and cfg.env.r_max == 3.0
    with pytest.raises(SystemExit):
        cli.main(["--reward", "nope"])
    with pytest.raises(SystemExit):
        cli.main(["--seed", "1", "--seeds", "2", "3"])


def test_resume_restores_the_whole_learner():
    """A run resumed from the state after epoch 1 goes on from it: gradient steps and the replay
    buffer continue (not a fresh init), and the step count ends where the full run's does."""
    from jaxuwb.learning import training

    cfg = TrainConfig(**dict(SMOKE, num_timesteps=2000, num_evals=5), env=EnvConfig(episode_steps=50))
    states = []
    full = train(cfg, on_state=states.append)
    first = states[0]
    assert [s.epochs for s in states] == [1, 2, 3, 4] and first.buffer_rows == first.step

    def grad_steps(s):
        return int(s.arrays["ts/.gradient_steps.lo"].ravel()[0])

    per_epoch = grad_steps(states[1]) - grad_steps(states[0])
    for saved, with_buffer in ((first, True), (first.without_buffer(), False)):
        after = []
        resumed = train(cfg, resume=saved, on_state=after.append)
        assert [h[0] for h in resumed.history] == [h[0] for h in full.history][2:]
        assert grad_steps(after[0]) == grad_steps(first) + per_epoch  # restored, not re-initialised
        prefill = training.prefill_steps(cfg)
        epoch = training.epoch_steps(cfg)
        expect_rows = (first.buffer_rows if with_buffer else 0) + prefill + epoch
        assert after[0].buffer_rows == min(expect_rows, cfg.max_replay_size)
    with pytest.raises(ValueError, match="nothing left"):
        train(cfg, resume=states[-1])


def test_sac_state_file_round_trip_and_corruption(tmp_path):
    from jaxuwb.learning import training

    st = training.SACState(7, 1, {"ts/.a": np.arange(3.0), "buf/.data": np.ones((1, 2, 3), np.float32)}, 2)
    training.save_state(tmp_path / "s.npz", st)
    back = training.load_state(tmp_path / "s.npz")
    assert (back.step, back.epochs, back.buffer_rows) == (7, 1, 2) and set(back.arrays) == set(st.arrays)
    np.testing.assert_array_equal(back.arrays["buf/.data"], st.arrays["buf/.data"])
    (tmp_path / "bad.npz").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="not a valid jaxuwb SAC state"):
        training.load_state(tmp_path / "bad.npz")
