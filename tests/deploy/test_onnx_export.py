"""Tests of ``jaxuwb.deploy.onnx_export``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from jaxuwb.control import policy
from jaxuwb.deploy import checkpoint
from tests.helpers import run_python

SHIPPED = sorted(checkpoint.SHIPPED)


onnx = pytest.importorskip("onnx", reason="the [deploy] extra")


ort = pytest.importorskip("onnxruntime", reason="the [deploy] extra")


@pytest.mark.parametrize("name", SHIPPED)
def test_onnx_model_matches_the_jax_policy(name, tmp_path):
    from jaxuwb.deploy import onnx_export

    out = onnx_export.export(name, tmp_path / "p.onnx")
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    jp = policy.load(name)
    rng = np.random.default_rng(1)
    for batch in (1, 7, 1000):
        x = rng.uniform(0.0, 3.0, (batch, jp.spec.actor_size)).astype(np.float32)
        got = sess.run(["action"], {"observation": x})[0]
        assert got.shape == (batch, 2)
        np.testing.assert_allclose(got, np.asarray(jp(x)), atol=1e-5)
    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert '"history": 10' in props["jaxuwb_spec"]


def test_a_commanding_policy_exports_with_its_commands(tmp_path):
    """An actor that sees its last K commands exports with the wider input and K in its metadata."""
    import jax

    from jaxuwb.deploy import onnx_export
    from jaxuwb.sim.config import EnvConfig

    spec = policy.PolicySpec.from_env(EnvConfig(command_history=2), (8, 8))
    path = policy.save(tmp_path / "k.npz", spec, policy.Policy(spec, None).init_params(jax.random.PRNGKey(0)))
    out = onnx_export.export(path, tmp_path / "k.onnx")
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    assert sess.get_inputs()[0].name == onnx_export.INPUT and sess.get_inputs()[0].shape[1] == 34
    x = np.random.default_rng(2).uniform(-1.0, 3.0, (9, 34)).astype(np.float32)
    np.testing.assert_allclose(sess.run(["action"], {"observation": x})[0], np.asarray(policy.load(path)(x)), atol=1e-5)
    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert '"command_history": 2' in props["jaxuwb_spec"]


def test_a_filter_seeing_policy_exports_with_its_filter(tmp_path):
    """An actor that sees the onboard filter and a phase clock exports with the wider input (ranges,
    then the belief's 7 + N, then the clock's 2) and names the filter it needs in its metadata."""
    import jax

    from jaxuwb.deploy import onnx_export
    from jaxuwb.sim.config import EnvConfig

    env = EnvConfig(noise="realistic", onboard_filter=True, actor_sees="filter", phase_steps=20)
    spec = policy.PolicySpec.from_env(env, (8, 8))
    path = policy.save(tmp_path / "f.npz", spec, policy.Policy(spec, None).init_params(jax.random.PRNGKey(1)))
    out = onnx_export.export(path, tmp_path / "f.onnx")
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    assert sess.get_inputs()[0].shape[1] == 30 + 10 + 2 == env.actor_observation_size
    x = np.random.default_rng(3).uniform(-2.0, 3.0, (5, 42)).astype(np.float32)
    np.testing.assert_allclose(sess.run(["action"], {"observation": x})[0], np.asarray(policy.load(path)(x)), atol=1e-5)
    meta = json.loads({p.key: p.value for p in onnx.load(str(out)).metadata_props}["jaxuwb_spec"])
    assert meta["actor_sees"] == "filter" and meta["phase_steps"] == 20
    assert meta["filter"]["tuning"]["type"] == "Tracker" and meta["filter"]["sequential"] is True


def test_export_needs_no_jax(tmp_path):
    code = (
        "import sys\n"
        "for m in ('jax', 'jaxlib', 'flax', 'brax', 'optax'): sys.modules[m] = None\n"
        "from jaxuwb.deploy import onnx_export\n"
        f"onnx_export.export('aul-eq', {str(tmp_path / 'eq.onnx')!r})\n"
    )
    r = run_python("-c", code)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "eq.onnx").stat().st_size > 1000
