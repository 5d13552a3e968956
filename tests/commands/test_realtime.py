"""Tests of ``python -m experiments.realtime``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from tests.helpers import FUZZ, mostly, names_one_of


def _log(path) -> np.ndarray:
    return np.genfromtxt(path, delimiter=",", names=True)


def test_realtime_loop(tmp_path):
    from jaxuwb.commands import realtime

    log = tmp_path / "ticks.csv"
    stats = realtime.main(["--seconds", "3", "--no-sleep", "--log", str(log)])
    assert stats["ticks"] == 30 and stats["median_us"] > 0
    assert stats["mle_cm"] < 100 and stats["mle_filter_cm"] < 100
    rows = _log(log)
    assert len(rows) == 30 and np.all(np.isfinite(rows["v_mps"])) and np.all(np.abs(rows["v_mps"]) <= 0.5)
    long = realtime.main(["--seconds", "30", "--no-sleep"])
    assert long["mle_filter_cm"] < 0.9 * long["mle_cm"]  # the filter beats the per-step fix on the robot too


def test_onnx_backend_drives_the_robot_as_numpy_does(tmp_path, monkeypatch):
    pytest.importorskip("onnxruntime", reason="the [deploy] extra")
    import tempfile

    from jaxuwb.commands import realtime

    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    realtime.main(["--seconds", "3", "--no-sleep", "--log", str(tmp_path / "np.csv")])
    realtime.main(["--seconds", "3", "--no-sleep", "--backend", "onnx", "--log", str(tmp_path / "onnx.csv")])
    assert list(scratch.iterdir()) == []  # the model it exported for the run is gone with it
    a, b = _log(tmp_path / "np.csv"), _log(tmp_path / "onnx.csv")
    for col in ("v_mps", "omega_radps", "x_m", "y_m"):
        np.testing.assert_allclose(a[col], b[col], atol=1e-4)


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--seconds", "0"], "--seconds"),
        (["--seconds", "0.01"], "shorter than one control period"),
        (["--seed", "-1"], "seed"),
        (["--policy", "no-such-policy"], "no policy checkpoint"),
        (["--log", "/no/such/dir/ticks.csv"], "--log"),
        (["--onnx", "missing.onnx", "--backend", "onnx"], "--onnx"),
    ],
)
def test_realtime_cli_errors(argv, says, capsys):
    from jaxuwb.commands import realtime

    with pytest.raises(SystemExit) as e:
        realtime.main(argv)
    assert e.value.code == 2 and says in capsys.readouterr().err


def test_a_log_the_disk_refuses_is_one_line_not_a_traceback(capsys):
    """/proc takes no new files, even from root: the write at the end fails and says so."""
    from jaxuwb.commands import realtime

    with pytest.raises(SystemExit) as e:
        realtime.main(["--seconds", "0.3", "--no-sleep", "--log", "/proc/jaxuwb-ticks.csv"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "--log /proc/jaxuwb-ticks.csv" in err and "Traceback" not in err


def test_realtime_refuses_to_overwrite_a_log_or_run_a_wrong_model(tmp_path, capsys):
    pytest.importorskip("onnxruntime", reason="the [deploy] extra")
    from jaxuwb.commands import realtime
    from jaxuwb.deploy import onnx_export

    kept = tmp_path / "model.onnx"
    kept.write_bytes(b"precious")
    with pytest.raises(SystemExit):
        realtime.main(["--seconds", "1", "--no-sleep", "--log", str(kept)])
    assert kept.read_bytes() == b"precious" and "never overwritten" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # a file that is not a model
        realtime.main(["--seconds", "1", "--no-sleep", "--backend", "onnx", "--onnx", str(kept)])
    assert "not an ONNX model" in capsys.readouterr().err
    other = onnx_export.export("aul-eq", tmp_path / "eq.onnx")
    with pytest.raises(SystemExit):  # the EQ robot's model driving the IS robot
        realtime.main(["--seconds", "1", "--no-sleep", "--backend", "onnx", "--onnx", str(other)])
    assert "another policy" in capsys.readouterr().err


_SECONDS = (["0.3", "1"], ["0", "-1", "nan", "inf", "1e9", "abc", "", "0.01"])
_SEEDS = (["0", "7"], ["-1", "1.5", "x", str(2**64)])
_POLICIES = (["aul-is", "AUL-IS-robust"], ["no-such", "robots/paper.toml", ""])
_BACKENDS = (["numpy"], ["cuda", ""])
_LOGS = (["new", None], ["exists", "no-dir"])


def _flag(good_and_bad):
    good, bad = good_and_bad
    return mostly(st.sampled_from(good), st.sampled_from(bad))  # the success path about one time in eight


@FUZZ
@given(seconds=_flag(_SECONDS), seed=_flag(_SEEDS), policy=_flag(_POLICIES), backend=_flag(_BACKENDS), log=_flag(_LOGS))
def test_fuzzed_realtime_command_lines_run_or_name_the_flag(seconds, seed, policy, backend, log):
    """Any mix of good and bad flag values: one usage error (exit 2) naming the flag, or a run
    with finite numbers and a log of one row per tick."""
    import contextlib
    import io
    import tempfile
    from pathlib import Path

    from jaxuwb.commands import realtime

    with tempfile.TemporaryDirectory() as d:
        path = {"new": Path(d) / "t.csv", "exists": Path(d) / "old.csv", "no-dir": Path(d) / "x" / "t.csv"}.get(log)
        if log == "exists":
            path.write_text("keep\n")
        argv = ["--no-sleep", "--seconds", seconds, "--seed", seed, "--policy", policy, "--backend", backend]
        argv += [] if path is None else ["--log", str(path)]
        err = io.StringIO()
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                stats = realtime.main(argv)
        except SystemExit as e:
            text = err.getvalue()
            assert e.code == 2 and "Traceback" not in text, text
            last = text.strip().splitlines()[-1]
            assert last.startswith("python -m experiments.realtime: error: "), text
            names_one_of(SystemExit(last), "--seconds", "--seed", "seed", "--policy", "policy", "--backend", "--log")
            if log == "exists":
                assert path.read_text() == "keep\n"  # never overwritten
            event("refused")
            return
        event("ran")
        assert all(np.isfinite(stats[k]) for k in ("median_us", "mle_cm", "mle_filter_cm", "final_distance_m"))
        if path is not None:
            assert len(_log(path)) == stats["ticks"] >= 1


def test_the_loop_imports_no_jax_and_runs_a_proximity_ring():
    """As the robot runs it, in a fresh process: numpy alone, with the ring's monitor after the policy."""
    from tests.helpers import run_python

    r = run_python("-m", "experiments.realtime", "--seconds", "3", "--no-sleep", "--ring")
    assert r.returncode == 0, r.stderr
    assert "JAX imported: False" in r.stdout and "the ring's monitor acted on" in r.stdout
