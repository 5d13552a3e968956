"""Tests of ``jaxuwb.control.policy``."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from jaxuwb.control import policy
from jaxuwb.sim import config as C


def test_shipped_policies_load_and_act():
    for name in ("aul-is", "aul-eq", "AUL-IS-robust"):
        pol = policy.load(name)
        assert pol.spec.anchors == name.split("-")[1].upper()
        a = np.asarray(pol(np.full((4, 30), 0.9)))
        assert a.shape == (4, 2) and np.all(np.abs(a) <= 1)


def test_v1_checkpoints_still_load(tmp_path):
    import json

    spec = policy.PolicySpec("IS", 10, 0.1, 0.5, 2.0, (8, 8))
    params = policy.Policy(spec, None).init_params(jax.random.PRNGKey(0))
    leaves = {f"leaf_{i:03d}": np.asarray(x) for i, x in enumerate(jax.tree.leaves(params))}
    header = {
        "format": "jaxuwb-policy-v1",
        "spec": {"anchors": "IS", "history": 10, "t_s": 0.1, "v_max": 0.5, "omega_max": 2.0, "hidden": [8, 8]},
    }
    np.savez(tmp_path / "v1.npz", header=np.frombuffer(json.dumps(header).encode(), np.uint8), **leaves)
    pol = policy.load(tmp_path / "v1.npz")
    assert pol.spec.env is None and pol.spec.env_config() == C.EnvConfig()


def test_save_is_atomic(tmp_path):
    spec = policy.PolicySpec.from_env(C.EnvConfig(), (8, 8))
    params = policy.Policy(spec, None).init_params(jax.random.PRNGKey(0))
    path = policy.save(tmp_path / "p.npz", spec, params)
    before = path.read_bytes()
    with pytest.raises(TypeError):
        policy.save(path, spec, params, extra={"bad": object()})
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["p.npz"]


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


@pytest.mark.slow
def test_a_policy_trained_with_domain_randomisation_can_be_scored(tmp_path):
    from jaxuwb.assessment import evaluation
    from jaxuwb.sim.actuation import Actuation

    env = C.EnvConfig(
        noise="realistic",
        command_history=2,  # and one that sees its last commands: the rollout builds the same observation
        vary=C.EnvConfig(noise="realistic", v_max=0.6, actuation=Actuation(lag=0.2, latency=1), command_history=2),
    )
    spec = policy.PolicySpec.from_env(env, (8, 8))
    path = policy.save(tmp_path / "vary.npz", spec, policy.Policy(spec, None).init_params(jax.random.PRNGKey(0)))
    ctrl = evaluation.controller(path)
    assert ctrl.env.vary is None and not ctrl.env.terminate_on_collision  # scored on the nominal numbers
    assert ctrl.env.command_history == 2 and policy.load(path).spec.actor_size == 34
    for noise in (None, "paper", "miluv"):
        r = evaluation.evaluate(path, "line", 0.85, n_realizations=2, duration=2.0, noise=noise)
        assert np.isfinite(r.mu_cm)


def test_a_diverged_policy_is_never_written(tmp_path):
    spec = policy.PolicySpec.from_env(C.EnvConfig(), (8, 8))
    params = policy.Policy(spec, None).init_params(jax.random.PRNGKey(0))
    good = policy.save(tmp_path / "p.npz", spec, params)
    before = good.read_bytes()
    bad = jax.tree.map(lambda x: x * np.nan, params)
    with pytest.raises(ValueError, match="NaN or inf"):
        policy.save(good, spec, bad)
    assert good.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["p.npz"]
