"""Deployment: numpy-only inference, ONNX export checked against ONNX Runtime, the 10 Hz loop."""

import subprocess
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxuwb as ju
from jaxuwb.control import policy
from jaxuwb.deploy import checkpoint, inference

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted(checkpoint.SHIPPED)


def _run(*args, **kw):
    return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=300, **kw)


def test_numpy_inference_runs_without_jax():
    """With jax, flax and brax made unimportable, a shipped policy loads, acts and trilaterates."""
    code = (
        "import sys\n"
        "for m in ('jax', 'jaxlib', 'flax', 'brax', 'optax'): sys.modules[m] = None\n"
        "import numpy as np\n"
        "from jaxuwb.deploy.inference import NumpyPolicy, RangeHistory, trilaterate\n"
        "p = NumpyPolicy.load('AUL-IS')\n"
        "h = RangeHistory(p.n_anchors, p.history)\n"
        "h.push([0.8, 0.9, 1.0])\n"
        "v, w = p.command(h.observation())\n"
        "pos, ok = trilaterate(h.latest, p.anchors)\n"
        "assert abs(v) <= p.v_max and abs(w) <= p.omega_max and pos.shape == (2,)\n"
        "print('ok')\n"
    )
    r = _run("-c", code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "ok"


@pytest.mark.parametrize("name", SHIPPED)
def test_numpy_policy_matches_jax_policy(name):
    jp, npol = policy.load(name), inference.NumpyPolicy.load(name)
    x = np.random.default_rng(0).uniform(0.0, 3.0, (512, npol.input_size)).astype(np.float32)
    np.testing.assert_allclose(npol(x), np.asarray(jp(x)), atol=1e-5)  # float32, another summation order
    assert npol.anchors.shape == (3, 2) and npol.history == jp.spec.history and npol.t_s == jp.spec.t_s


@settings(max_examples=30, deadline=None)
@given(
    x=st.floats(-2.0, 2.0),
    y=st.floats(-2.0, 2.0),
    noise=st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3),
)
def test_numpy_trilateration_matches_nlls(x, y, noise):
    a = ju.anchors.IS
    p = np.array([x, y])
    if np.min(np.linalg.norm(p - a, axis=-1)) < 0.2:
        return  # near an anchor the two solvers may stop at different local minima
    d = np.maximum(np.linalg.norm(p - a, axis=-1) + np.array(noise), 0.0)
    ref = ju.nlls(jnp.asarray(d, jnp.float32), a)
    pos, ok = inference.trilaterate(d, a)
    if bool(ref.converged) and ok:
        np.testing.assert_allclose(pos, np.asarray(ref.position), atol=2e-4)


def test_numpy_trilateration_converges_where_nlls_does():
    """The batch companion of the property test above: its comparison is conditional on both
    solvers converging, so check that they do on nearly every problem (and agree there)."""
    rng = np.random.default_rng(0)
    a = ju.anchors.IS
    p = rng.uniform(-2.0, 2.0, (3000, 2))
    p = p[np.min(np.linalg.norm(p[:, None] - a, axis=-1), axis=1) >= 0.2]
    d = np.maximum(np.linalg.norm(p[:, None] - a, axis=-1) + rng.uniform(-0.05, 0.05, (len(p), 3)), 0.0)
    ref = ju.nlls(jnp.asarray(d, jnp.float32), a)
    pos, ok = inference.trilaterate(d, a)
    both = np.asarray(ref.converged) & ok
    assert both.mean() > 0.99
    np.testing.assert_allclose(pos[both], np.asarray(ref.position)[both], atol=2e-4)


def test_trilateration_bad_input():
    a = ju.anchors.IS
    pos, ok = inference.trilaterate(np.array([[0.5, np.nan, 0.7], [0.5, -1.0, 0.7], [0.8, 0.9, 1.0]]), a)
    assert np.all(np.isfinite(pos)) and ok.tolist() == [False, False, True]
    with pytest.raises(ValueError, match="shape"):
        inference.trilaterate(np.ones(4), a)
    with pytest.raises(ValueError, match="anchors"):
        inference.trilaterate(np.ones(2), a[:2])


def test_range_history_holds_lost_ranges_and_flags_them():
    h = inference.RangeHistory(3, 4)
    h.push([1.0, np.nan, 2.0])
    assert not h.ready
    with pytest.raises(ValueError, match="anchor"):
        h.observation()
    flags = h.push([1.1, 1.5, None])
    assert h.ready and flags.tolist() == [False, False, True]
    obs = h.observation().reshape(4, 3)
    np.testing.assert_allclose(obs[0], [1.1, 1.5, 2.0])  # the lost range holds its last valid value
    np.testing.assert_allclose(obs[1], [1.0, 1.5, 2.0])  # the first valid value filled the anchor's slots
    np.testing.assert_allclose(obs[3], [1.0, 1.5, 2.0])
    h.push([-0.1, np.inf, 2.5])
    np.testing.assert_allclose(h.latest, [1.1, 1.5, 2.5])
    with pytest.raises(ValueError, match="3 ranges"):
        h.push([1.0, 2.0])
    with pytest.raises(ValueError):
        inference.RangeHistory(2, 4)


def test_numpy_policy_rejects_bad_observations():
    p = inference.NumpyPolicy.load("aul-is")
    with pytest.raises(ValueError, match="shape"):
        p(np.ones(7))
    with pytest.raises(ValueError, match="NaN"):
        p(np.full(30, np.nan))
    with pytest.raises(ValueError, match="one observation"):
        p.command(np.ones((2, 30)))


def test_corrupt_checkpoint_is_rejected_by_the_numpy_reader(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a valid"):
        inference.NumpyPolicy.load(bad)
    with pytest.raises(FileNotFoundError):
        inference.NumpyPolicy.load(tmp_path / "missing.npz")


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
        got = sess.run(["action"], {"ranges": x})[0]
        assert got.shape == (batch, 2)
        np.testing.assert_allclose(got, np.asarray(jp(x)), atol=1e-5)
    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert '"history": 10' in props["jaxuwb_spec"]


def test_export_cli(tmp_path):
    out = tmp_path / "aul_is.onnx"
    r = _run("-m", "experiments.export", "AUL-IS", "--onnx", str(out))
    assert r.returncode == 0, r.stderr
    assert out.is_file() and "max |Δaction|" in r.stdout
    again = _run("-m", "experiments.export", "aul-is", "--onnx", str(out))
    assert again.returncode == 2 and "--overwrite" in again.stderr and "Traceback" not in again.stderr
    missing = _run("-m", "experiments.export", "no-such-policy", "--onnx", str(tmp_path / "x.onnx"))
    assert missing.returncode == 2 and "Traceback" not in missing.stderr
    assert not (tmp_path / "x.onnx").exists()


def test_realtime_loop(tmp_path):
    from experiments import realtime

    log = tmp_path / "ticks.csv"
    stats = realtime.main(["--seconds", "3", "--no-sleep", "--log", str(log)])
    assert stats["ticks"] == 30 and stats["misses"] == 0
    assert 0 < stats["median_us"] <= stats["p99_us"] <= stats["max_us"]
    assert stats["mle_cm"] < 100
    assert len(log.read_text().splitlines()) == 31
    onnx_stats = realtime.main(["--seconds", "3", "--no-sleep", "--backend", "onnx"])
    assert onnx_stats["mle_cm"] == pytest.approx(stats["mle_cm"], abs=1.0)


def test_export_needs_no_jax(tmp_path):
    code = (
        "import sys\n"
        "for m in ('jax', 'jaxlib', 'flax', 'brax', 'optax'): sys.modules[m] = None\n"
        "from jaxuwb import onnx_export\n"
        f"onnx_export.export('aul-eq', {str(tmp_path / 'eq.onnx')!r})\n"
    )
    r = _run("-c", code)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "eq.onnx").stat().st_size > 1000


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--seconds", "0"], "--seconds"),
        (["--policy", "no-such-policy"], "no policy checkpoint"),
        (["--log", "/no/such/dir/ticks.csv"], "--log"),
        (["--onnx", "missing.onnx", "--backend", "onnx"], "--onnx"),
    ],
)
def test_realtime_cli_errors(argv, says, capsys):
    from experiments import realtime

    with pytest.raises(SystemExit) as e:
        realtime.main(argv)
    assert e.value.code == 2 and says in capsys.readouterr().err


def test_export_cli_unwritable_target(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = _run("-m", "experiments.export", "aul-is", "--onnx", str(blocker / "p.onnx"))
    assert r.returncode == 2 and "could not write" in r.stderr and "Traceback" not in r.stderr


def test_numpy_range_bound_is_the_library_bound():
    from jaxuwb import _checks

    assert inference.MAX_RANGE == _checks.MAX_COORDINATE
    h = inference.RangeHistory(3, 2)
    h.push([1.0, 1.0, 1.0])
    assert h.push([1e40, 2.0, 3e6]).tolist() == [True, False, True]
    np.testing.assert_allclose(h.latest, [1.0, 2.0, 1.0])
