"""One device and two forced host devices give the same Monte-Carlo result."""

import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np

import jaxuwb as ju

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = """
import sys, numpy as np, jax, jaxuwb as ju
assert len(jax.devices()) == 2, jax.devices()
pts = np.load(sys.argv[1])
r = ju.monte_carlo_gdop(pts, ju.anchors.IS, key=jax.random.key(7), n_samples=300)
np.save(sys.argv[2], np.stack([np.asarray(f) for f in r]))
"""


def test_two_host_devices_match_one(tmp_path):
    assert len(jax.devices()) == 1
    pts = np.random.default_rng(0).uniform(-2.0, 2.0, (101, 2)).astype(np.float32)
    np.save(tmp_path / "pts.npy", pts)
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", PYTHONPATH=str(ROOT))
    subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path / "pts.npy"), str(tmp_path / "out.npy")],
        env=env,
        check=True,
        timeout=300,
    )
    two = np.load(tmp_path / "out.npy")
    one = np.stack(
        [np.asarray(f) for f in ju.monte_carlo_gdop(pts, ju.anchors.IS, key=jax.random.key(7), n_samples=300)]
    )
    np.testing.assert_allclose(two, one, rtol=1e-5, atol=1e-7)
