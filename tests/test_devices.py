"""Scale: the library on two local devices (``--xla_force_host_platform_device_count=2``),
held against one device. One fresh interpreter runs the Monte-Carlo map, a training run and
seeds side by side (``jaxuwb.learning.seeds``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import jax
import numpy as np
import pytest

import jaxuwb as ju
from jaxuwb.assessment import evaluation
from jaxuwb.learning.presets import SMOKE
from jaxuwb.learning.training import TrainConfig, train
from jaxuwb.sim.config import EnvConfig
from tests.helpers import ROOT

TINY = TrainConfig(**SMOKE, env=EnvConfig(episode_steps=50))

SCRIPT = """
import json, sys, numpy as np, jax, jaxuwb as ju
from jaxuwb.control import policy
from jaxuwb.learning.training import train
from tests.test_devices import TINY
assert len(jax.devices()) == 2, jax.devices()
tmp = sys.argv[1]
r = ju.monte_carlo_gdop(np.load(tmp + "/pts.npy"), ju.anchors.IS, key=jax.random.key(7), n_samples=300)
np.save(tmp + "/mc.npy", np.stack([np.asarray(f) for f in r]))
states = []
result = train(TINY, on_state=states.append)
ts = {k: v for k, v in states[-1].arrays.items() if k.startswith("ts/")}
np.savez(tmp + "/ts.npz", **{str(i): ts[k] for i, k in enumerate(sorted(ts))})
policy.save(tmp + "/policy.npz", policy.PolicySpec.from_env(TINY.env, TINY.policy_hidden), result.params[1])
json.dump({"keys": sorted(ts), "steps": [h[0] for h in result.history],
           "returns": [m["eval/episode_reward"] for _, _, m in result.history]}, open(tmp + "/run.json", "w"))
from jaxuwb.learning import seeds
side = seeds.train_seeds(TINY, [3, 0, 7])  # three seeds on two devices: padded to four, two a device
json.dump({str(s): [h[2]["eval/episode_reward"] for h in r.history] for s, r in side.items()},
          open(tmp + "/seeds.json", "w"))
"""


@pytest.mark.slow
def test_two_host_devices_match_one(tmp_path):
    assert len(jax.devices()) == 1
    pts = np.random.default_rng(0).uniform(-2.0, 2.0, (101, 2)).astype(np.float32)
    np.save(tmp_path / "pts.npy", pts)
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", PYTHONPATH=str(ROOT))
    subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], env=env, cwd=ROOT, check=True, timeout=600)

    # the Monte-Carlo map, sharded over two devices, is the one-device map
    one = np.stack(
        [np.asarray(f) for f in ju.monte_carlo_gdop(pts, ju.anchors.IS, key=jax.random.key(7), n_samples=300)]
    )
    np.testing.assert_allclose(np.load(tmp_path / "mc.npy"), one, rtol=1e-5, atol=1e-7)

    # training: Brax SAC splits the envs over the devices and averages the gradients, so the
    # numbers differ from one device's; the schedule, the learner's layout and its finiteness do not,
    # and the two replicas stay identical (the averaged gradient keeps them in step)
    two = json.loads((tmp_path / "run.json").read_text())
    states = []
    single = train(TINY, on_state=states.append)
    ts1 = {k: v for k, v in states[-1].arrays.items() if k.startswith("ts/")}
    assert two["steps"] == [h[0] for h in single.history]
    assert two["keys"] == sorted(ts1)
    with np.load(tmp_path / "ts.npz") as z:
        ts2 = {k: z[str(i)] for i, k in enumerate(two["keys"])}
    for k in two["keys"]:
        assert ts2[k].shape == (2,) + ts1[k].shape[1:] and ts2[k].dtype == ts1[k].dtype, k
        np.testing.assert_array_equal(ts2[k][0], ts2[k][1], err_msg=k)
        assert np.all(np.isfinite(ts2[k])), k
    assert all(np.isfinite(two["returns"]))
    # seeds side by side, sharded over the two devices: seed 0 is the one-device, one-seed run
    side = json.loads((tmp_path / "seeds.json").read_text())
    assert sorted(side) == ["0", "3", "7"]
    curve = [m["eval/episode_reward"] for _, _, m in single.history]
    assert side["0"][0] == pytest.approx(curve[0], rel=1e-6, abs=1e-6)
    assert side["0"][-1] == pytest.approx(curve[-1], rel=1e-3, abs=1e-2)
    # the policy trained on two devices is an ordinary checkpoint: one device scores it
    scored = evaluation.evaluate(tmp_path / "policy.npz", "line", 0.85, n_realizations=4)
    assert np.isfinite(scored.mu_cm) and scored.mu_cm > 0
