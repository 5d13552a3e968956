"""Issue-11 regressions: crafted checkpoints, bad values, bounded resources, adversarial soaks."""

import io
import json
import zipfile

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxuwb.control import policy
from jaxuwb.sim import config as C


def _good(tmp_path):
    spec = policy.PolicySpec.from_env(C.EnvConfig(), (8, 8))
    params = policy.Policy(spec, None).init_params(jax.random.PRNGKey(0))
    return policy.save(tmp_path / "good.npz", spec, params), spec, params


def _rewrite(src, dst, edit):
    """Copy npz ``src`` to ``dst`` with ``edit(name, bytes) -> bytes`` applied to each member."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            zout.writestr(info.filename, edit(info.filename, zin.read(info)))
    return dst


def _npy(arr) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    return buf.getvalue()


def test_zip_bomb_is_rejected_before_decompressing(tmp_path):
    good, _, _ = _good(tmp_path)
    # a leaf of 200 MiB of zeros compresses to a few hundred kB
    huge = _npy(np.zeros(50 << 20, np.float32))
    bomb = _rewrite(good, tmp_path / "bomb.npz", lambda n, b: huge if n == "leaf_000.npy" else b)
    assert bomb.stat().st_size < 2 << 20
    import resource

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(ValueError, match="bytes"):
        policy.load(bomb)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 100_000  # kB: nothing big was allocated


def test_leaf_declaring_a_huge_shape_is_a_value_error(tmp_path):
    good, _, _ = _good(tmp_path)

    def lie(name, b):
        if name != "leaf_000.npy":
            return b
        buf = io.BytesIO()  # a .npy header declaring 10¹² float32s, followed by the 8 real ones
        np.lib.format.write_array_header_1_0(
            buf, {"descr": "<f4", "fortran_order": False, "shape": (1_000_000, 1_000_000)}
        )
        return buf.getvalue() + np.zeros(8, np.float32).tobytes()

    with pytest.raises(ValueError, match="more than it holds|not a valid"):
        policy.load(_rewrite(good, tmp_path / "liar.npz", lie))


@pytest.mark.parametrize(
    "leaf",
    [
        np.full((30, 8), np.nan, np.float32),
        np.ones((30, 8), np.int32),
        np.ones((30, 8), np.complex64),
        np.array(["x"] * 240).reshape(30, 8),
    ],
)
def test_bad_parameter_values_are_rejected(tmp_path, leaf):
    good, _, _ = _good(tmp_path)
    bad = _rewrite(good, tmp_path / "bad.npz", lambda n, b: _npy(leaf) if n == "leaf_000.npy" else b)
    with pytest.raises(ValueError, match="not a valid"):
        policy.load(bad)


@pytest.mark.parametrize("header", [[1, 2], "text", {"format": "jaxuwb-policy-v2", "spec": [1]}, {"format": "other"}])
def test_malformed_headers_are_value_errors(tmp_path, header):
    good, _, _ = _good(tmp_path)
    blob = _npy(np.frombuffer(json.dumps(header).encode(), np.uint8))
    bad = _rewrite(good, tmp_path / "hdr.npz", lambda n, b: blob if n == "header.npy" else b)
    with pytest.raises(ValueError, match="not a valid"):
        policy.load(bad)


def test_soak_adversarial_actions_stay_finite():
    """≥ 10⁵ env steps with NaN, ±inf, huge and random actions: every observation and reward
    finite, NaN steps counted, episodes still reset fresh."""
    from jaxuwb.learning.env import UWBEnv, wrap_for_training

    n_envs, steps = 128, 800  # 102,400 env steps
    env = wrap_for_training(UWBEnv(C.EnvConfig(episode_steps=100)))
    key = jax.random.PRNGKey(7)

    @jax.jit
    def soak(key):
        state = env.reset(jax.random.split(key, n_envs))

        def body(s, k):
            k1, k2 = jax.random.split(k)
            a = jax.random.uniform(k1, (n_envs, 2), minval=-3, maxval=3)
            pick = jax.random.randint(k2, (n_envs, 2), 0, 5)
            a = jnp.select([pick == 0, pick == 1, pick == 2, pick == 3], [jnp.nan, jnp.inf, -jnp.inf, 1e30], a)
            s = env.step(s, a)
            ok = jnp.all(jnp.isfinite(s.obs)) & jnp.all(jnp.isfinite(s.reward))
            return s, (ok, s.metrics["nan_action"].sum(), s.obs[:, 30:32])

        _, (ok, nan_count, tags) = jax.lax.scan(body, state, jax.random.split(key, steps))
        return ok, nan_count, tags

    ok, nan_count, tags = soak(key)
    assert bool(np.all(np.asarray(ok)))
    assert 0 < int(np.asarray(nan_count).sum()) < n_envs * steps
    # episodes of 100 steps reset to fresh spawns: many distinct starting tag positions
    starts = np.asarray(tags)[99::100].reshape(-1, 2)
    assert len(np.unique(np.round(starts, 4), axis=0)) > 0.9 * len(starts)


def test_traced_collinear_anchors_are_not_converged():
    import jaxuwb as ju

    collinear = jnp.array([[0.0, 0.0], [0.2, 0.0], [0.4, 0.0]])
    ranges = jnp.array([[1.0, 0.9, 0.85]])
    res = jax.jit(lambda r, a: ju.nlls(r, a))(ranges, collinear)
    assert not bool(res.converged[0]) and bool(np.all(np.isfinite(np.asarray(res.position))))
    dup = jnp.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.3]])
    assert not bool(jax.jit(lambda r, a: ju.nlls(r, a))(ranges, dup).converged[0])
    good = jax.jit(lambda r, a: ju.nlls(r, a))(
        jnp.asarray(np.linalg.norm(np.array([0.8, 0.1]) - ju.anchors.IS, axis=1))[None],
        jnp.asarray(ju.anchors.IS, jnp.float32),
    )
    assert bool(good.converged[0])
    np.testing.assert_allclose(np.asarray(good.position[0]), [0.8, 0.1], atol=1e-4)


def test_evaluate_is_chunked_and_bounded(monkeypatch):
    from jaxuwb.assessment import evaluation as E

    whole = E.evaluate("SUL-IS", "circle", 0.85, n_realizations=10, seed=2)
    monkeypatch.setattr(E, "CHUNK", 4)  # 10 realizations in 3 padded chunks: same numbers
    chunked = E.evaluate("SUL-IS", "circle", 0.85, n_realizations=10, seed=2)
    assert chunked.mu_cm == pytest.approx(whole.mu_cm, rel=1e-6) and chunked.p95_cm == pytest.approx(
        whole.p95_cm, rel=1e-6
    )
    with pytest.raises(ValueError, match="n_realizations must be <="):
        E.evaluate("SUL-IS", "line", 0.85, n_realizations=10**6)
    assert E.evaluate("SUL-IS", "line", 0.85, n_realizations=np.int64(3)).n_realizations == 3


def test_run_directory_claims(tmp_path):
    import subprocess

    from jaxuwb import fileio

    with fileio.claim_dir(tmp_path / "a") as d:
        (d / "x.txt").write_text("1")
        assert (d / ".lock").is_file()
    assert not (tmp_path / "a" / ".lock").exists()
    with pytest.raises(fileio.RunDirError, match="--overwrite"):
        with fileio.claim_dir(tmp_path / "a"):
            pass
    assert (tmp_path / "a" / "x.txt").read_text() == "1"  # refused: nothing touched
    with fileio.claim_dir(tmp_path / "a", overwrite=True) as d:
        assert [p.name for p in d.iterdir()] == [".lock"]
    (tmp_path / "f").write_text("")
    with pytest.raises(fileio.RunDirError, match="not a directory"):
        with fileio.claim_dir(tmp_path / "f"):
            pass
    # a live process holding the lock keeps others out; a dead one's lock is taken over
    live = subprocess.Popen(["sleep", "30"])
    try:
        (tmp_path / "b").mkdir()
        (tmp_path / "b" / ".lock").write_text(str(live.pid))
        with pytest.raises(fileio.RunDirError, match="in use"):
            with fileio.claim_dir(tmp_path / "b"):
                pass
    finally:
        live.kill()
        live.wait()
    with fileio.claim_dir(tmp_path / "b"):
        pass


def test_sigterm_leaves_a_consistent_run_directory(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "experiments.train", "--smoke", "--steps", "40000", "--evals", "40", "--out", str(out)],
        cwd=root,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.time() + 300
        while time.time() < deadline:
            try:
                if json.loads((out / "status.json").read_text())["step"] > 0:
                    break
            except (OSError, ValueError):
                pass
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=120) == 130
    finally:
        proc.kill()
    status = json.loads((out / "status.json").read_text())
    assert status["state"] == "interrupted" and 0 < status["step"] < 40000
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert rows[-1]["step"] == status["step"]
    spec, _, extra = policy.read(out / "policy.npz")
    assert extra["steps"] == status["step"] and extra["state"] == "interrupted"
    assert policy.load(out / "policy.npz")(np.zeros(30)).shape == (2,)
    assert not (out / ".lock").exists() and not [p for p in os.listdir(out) if p.endswith(".tmp")]
    from jaxuwb.learning import training

    state = training.load_state(out / "sac_state.npz")  # the whole learner, with the buffer on interrupt
    assert state.step == status["step"] and state.buffer_rows > 0
    assert any("q_optimizer_state" in k for k in state.arrays) and "ts/.alpha_params" in state.arrays

    # ... and --resume finishes the run in the same directory
    done = subprocess.run(
        [sys.executable, "-m", "experiments.train", "--resume", str(out), "--summary-realizations", "2"],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"from step {status['step']:,}" in done.stdout and "replay buffer restored" in done.stdout
    final = json.loads((out / "status.json").read_text())
    assert final["state"] == "complete" and final["step"] == 40000
    steps = [json.loads(line)["step"] for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert steps == sorted(set(steps)) and steps[-1] == 40000 and status["step"] in steps
    assert policy.read(out / "policy.npz")[2]["steps"] == 40000
    again = subprocess.run(
        [sys.executable, "-m", "experiments.train", "--resume", str(out)],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert again.returncode == 2 and "already finished" in again.stderr and "Traceback" not in again.stderr


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--summary-realizations", "0"], "--summary-realizations"),
        (["--seed", str(2**64)], "seeds must be"),
        (["--steps", "30000", "--evals", "1000"], "--evals 1000 is too many"),
        (["--steps", "1000"], "replay warm-up"),
        (["--steps", "0"], "num_timesteps"),
        (["--anchors", "XY"], "unknown anchor layout"),
        (["--robot", "robots/paper.toml", "--anchors", "IS"], "not both"),
        (["--robot", "no/such/robot.toml"], "no robot description file"),
    ],
)
def test_train_cli_validates_before_writing_anything(argv, says, tmp_path, capsys):
    from experiments import train as cli

    with pytest.raises(SystemExit) as e:
        cli.main(argv + ["--out", str(tmp_path / "run")])
    assert e.value.code == 2 and says in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--resume", "no/such/run"], "not a resumable run directory"),
        (["--resume", "robots", "--steps", "5000"], "drop --steps"),
        (["--resume", "robots", "--out", "x"], "drop --out"),
    ],
)
def test_resume_cli_errors(argv, says, capsys):
    from experiments import train as cli

    with pytest.raises(SystemExit) as e:
        cli.main(argv)
    assert e.value.code == 2 and says in capsys.readouterr().err


@pytest.mark.parametrize("distance", ["0.85", "1e30", "35", "nan"])
def test_campaign_rejects_distances_outside_the_valid_range(distance, tmp_path, capsys):
    from experiments import campaign

    with pytest.raises(SystemExit) as e:
        campaign.main(["--distances", distance, "--out", str(tmp_path / "c"), "--realizations", "2"])
    assert e.value.code == 2 and "collision" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_float32_overflowing_positions_are_rejected():
    import jaxuwb as ju

    with pytest.raises(ValueError, match="float32"):
        ju.gdop([1e40, 0.0], ju.anchors.IS)
    assert np.isfinite(float(ju.gdop([1e5, 0.0], ju.anchors.IS)))
    with pytest.raises(ValueError, match="float32"):
        ju.nlls(np.array([1e40, 1.0, 1.0]), ju.anchors.IS)


def test_two_train_runs_in_one_process_report_their_own_policies(tmp_path):
    """Run 2 into run 1's directory (--overwrite): its summary is run 2's policy's, not a cached run 1."""
    from experiments import train as cli
    from jaxuwb.assessment import evaluation

    out = tmp_path / "run"
    cli.main(["--smoke", "--out", str(out), "--summary-realizations", "3", "--seed", "0"])
    first = json.loads((out / "summary.json").read_text())
    cli.main(["--smoke", "--out", str(out), "--summary-realizations", "3", "--seed", "1", "--overwrite"])
    second = json.loads((out / "summary.json").read_text())
    assert first != second
    again = evaluation.evaluate(out / "policy.npz", "line", 0.85, n_realizations=3)
    assert next(r for r in second if r["scenario"] == "line")["policy_mu_cm"] == pytest.approx(again.mu_cm)
