"""Brax PPO and APG beside SAC (``--algo``): their configs, their networks, and a run of each
through the CLI into a run directory whose policy the numpy and ONNX runtimes execute."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxuwb.control import policy
from jaxuwb.learning import algorithms, apg, ppo
from jaxuwb.learning.networks import make_apg_networks, make_ppo_networks
from jaxuwb.sim.config import EnvConfig


def test_registry_names_every_trainer_and_rejects_others():
    assert set(algorithms.ALGORITHMS) == {"sac", "ppo", "apg"}
    assert algorithms.name_of(ppo.PPOConfig()) == "ppo" and algorithms.name_of(apg.APGConfig()) == "apg"
    with pytest.raises(ValueError, match="unknown algorithm 'td3'"):
        algorithms.config_class("td3")
    with pytest.raises(ValueError, match="not a trainer config"):
        algorithms.name_of(EnvConfig())


@pytest.mark.parametrize(
    "make, says",
    [
        (lambda: ppo.PPOConfig(num_envs=0), "num_envs must be an integer >= 1"),
        (lambda: ppo.PPOConfig(learning_rate=-1.0), "learning_rate"),
        (lambda: ppo.PPOConfig(discounting=1.5), "discounting"),
        (lambda: ppo.PPOConfig(policy_hidden=()), "must not be empty"),
        (lambda: ppo.PPOConfig(num_envs=48, batch_size=20, num_minibatches=2), "multiple of num_envs"),
        (lambda: ppo.PPOConfig(env="paper"), "must be an EnvConfig"),
        (lambda: ppo.PPOConfig.preset("paper"), "unknown PPO preset 'paper'"),
        (lambda: apg.APGConfig(num_envs=256), "while_loop"),
        (lambda: apg.APGConfig(env=EnvConfig(smooth=True)), "as designed"),
        (lambda: apg.APGConfig(seed=-1), "seed"),
        (lambda: apg.APGConfig.preset("massive"), "unknown APG preset 'massive'"),
    ],
)
def test_bad_configs_are_named(make, says):
    with pytest.raises(ValueError, match=says):
        make()


def test_presets_share_the_env_of_sacs_presets():
    """PPO's and APG's ``robust``/``drive`` envs are SAC's, built by the one preset_env."""
    from jaxuwb.learning.presets import TrainConfig

    for name in ("default", "robust", "drive"):
        sac = TrainConfig.preset(name, reward="blend").env
        assert ppo.PPOConfig.preset(name, reward="blend").env == sac
        assert apg.APGConfig.preset(name, reward="blend").env == sac


def test_step_counts_round_as_brax_rounds_them():
    c = ppo.PPOConfig(num_timesteps=100_000, num_evals=5)  # 5 120 env steps per training step
    assert c.step_size == 64 * 4 * 20 and c.total_steps() == 4 * 5 * 5120 >= 100_000
    a = apg.APGConfig(num_timesteps=100_000, num_evals=5)  # 2 048 per update, 49 updates → 12 per interval
    assert a.policy_updates == 49 and a.updates_per_epoch == 12 and a.total_steps() == 4 * 12 * 2048


@pytest.mark.slow
def test_the_critic_sees_only_the_privileged_state_and_the_actor_only_its_slice():
    env = EnvConfig()
    n, k = env.observation_size, env.actor_observation_size
    nets = make_ppo_networks(n, 2, actor_size=k, policy_hidden=(8,), value_hidden=(8,))
    pp, vp = nets.policy_network.init(jax.random.PRNGKey(0)), nets.value_network.init(jax.random.PRNGKey(1))
    obs = jax.random.uniform(jax.random.PRNGKey(2), (5, n))
    actor_changed = obs.at[:, :k].add(1.0)
    privileged_changed = obs.at[:, k:].add(1.0)
    value = lambda o: nets.value_network.apply(None, vp, o)  # noqa: E731
    act = lambda o: nets.policy_network.apply(None, pp, o)  # noqa: E731
    np.testing.assert_array_equal(value(obs), value(actor_changed))
    assert not np.allclose(value(obs), value(privileged_changed))
    np.testing.assert_array_equal(act(obs), act(privileged_changed))
    assert not np.allclose(act(obs), act(actor_changed))
    # the shipped layout: what policy.load and the numpy/ONNX runtimes read
    spec = policy.PolicySpec.from_env(env, (8,))
    assert jax.tree.map(jnp.shape, pp) == policy.param_shapes(spec)
    a = make_apg_networks(n, 2, actor_size=k, policy_hidden=(8,))
    assert jax.tree.map(jnp.shape, a.policy_network.init(jax.random.PRNGKey(0))) == policy.param_shapes(spec)
    with pytest.raises(ValueError, match="actor_size"):
        make_ppo_networks(n, 2, actor_size=n)


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "apg"])
def test_a_run_writes_the_run_directory_and_deploys(algo, tmp_path, capsys):
    """``--algo ppo|apg --smoke``: the run directory SAC's runs have, a policy.npz that
    policy.load reads, and the numpy and ONNX runtimes give the JAX policy's actions; the PPO
    run's actor sees the onboard filter and a phase clock, and its numpy observation builder runs
    the filter the checkpoint names (APG's gradient through the filter: tests/sim/test_smooth.py)."""
    from jaxuwb.commands import train as cli
    from jaxuwb.deploy import inference

    out = tmp_path / algo
    sees = ["--actor-sees", "filter", "--phase-steps", "20"] if algo == "ppo" else []
    cli.main(["--algo", algo, "--smoke", "--out", str(out), "--summary-realizations", "2", *sees])
    said = capsys.readouterr().out
    also = ", actor sees the filter, phase clock 20 steps" if sees else ""
    assert f"({algo.upper()} default{also}, seed 0)" in said and "ETA" in said
    for name in ("config.json", "policy.npz", "metrics.jsonl", "metrics.csv", "training_curve.png", "summary.md"):
        assert (out / name).stat().st_size > 0, name
    assert not (out / "sac_state.npz").exists()
    record = json.loads((out / "config.json").read_text())
    cfg = algorithms.config_class(algo)
    assert record["train"]["type"] == cfg.__name__
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    env = EnvConfig(episode_steps=50, onboard_filter=bool(sees), actor_sees="filter" if sees else "ranges")
    smoke = cfg.preset("default", **cli.SMOKES[algo], env=env)
    assert [r["step"] for r in rows] == [0, smoke.total_steps()]
    assert all(np.isfinite(r["eval_return"]) for r in rows)
    assert json.loads((out / "status.json").read_text())["state"] == "complete"

    jp = policy.load(out / "policy.npz")
    assert not jp.spec.env.smooth  # APG trained on the surrogate; the policy's env is the designed one
    x = np.random.default_rng(0).uniform(0.0, 3.0, (64, jp.spec.actor_size)).astype(np.float32)
    npol = inference.NumpyPolicy.load(out / "policy.npz")
    np.testing.assert_allclose(npol(x), np.asarray(jp(x)), atol=1e-5)
    inputs = npol.inputs()
    inputs.push([0.8, 0.9, 1.0])
    assert inputs.observation().shape == (jp.spec.actor_size,) == ((30 + 10 + 2 if sees else 30),)
    ort = pytest.importorskip("onnxruntime", reason="the [deploy] extra")
    from jaxuwb.deploy import onnx_export

    sess = ort.InferenceSession(str(onnx_export.export(out / "policy.npz", tmp_path / "p.onnx")))
    np.testing.assert_allclose(sess.run(["action"], {"observation": x})[0], np.asarray(jp(x)), atol=1e-5)


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--algo", "ppo", "--preset", "paper"], "--algo ppo has the presets default, robust, drive"),
        (["--algo", "apg", "--preset", "massive"], "--algo apg has the presets"),
        (["--algo", "ppo", "--resume", "runs/x"], "--resume continues a SAC run"),
        (["--algo", "apg", "--steps", "3000", "--evals", "50"], "--evals 50 is too many"),
        (["--algo", "dqn"], "invalid choice"),
        (["--horizon", "64"], "--horizon is APG's"),
        (["--algo", "apg", "--horizon", "0"], "--horizon must be in"),
        (["--algo", "ppo", "--exploration-correlation", "0.9"], "--exploration-correlation is SAC's"),
        (["--exploration-correlation", "1.0"], "--exploration-correlation must be in [0, 1)"),
        (["--phase-steps", "0"], "--phase-steps must be in"),
        (["--actor-sees", "truth"], "invalid choice"),
    ],
)
def test_algo_cli_errors(argv, says, tmp_path, capsys):
    from jaxuwb.commands import train as cli

    with pytest.raises(SystemExit) as e:
        cli.main(argv + ([] if "--resume" in argv else ["--out", str(tmp_path / "run")]))
    assert e.value.code == 2 and says in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_the_preset_sweep_writes_its_table(tmp_path, capsys):
    from studies import tune_trainers

    out = tune_trainers.main(["--algo", "ppo", "--smoke", "--out", str(tmp_path / "sweep")])
    text = (out / "sweep.md").read_text()
    assert "final_eval_return" in text and text.count("**") >= 2  # the best row marked
    rows = (out / "sweep.csv").read_text().splitlines()
    assert len(rows) == 2 and rows[0].startswith("num_timesteps,")
