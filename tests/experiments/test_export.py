"""Tests of ``python -m experiments.export``."""

from __future__ import annotations

import pytest

from tests.helpers import run_python

onnx = pytest.importorskip("onnx", reason="the [deploy] extra")


@pytest.mark.slow
def test_export_cli(tmp_path):
    out = tmp_path / "aul_is.onnx"
    r = run_python("-m", "experiments.export", "AUL-IS", "--onnx", str(out))
    assert r.returncode == 0, r.stderr
    assert out.is_file() and "max |Δaction|" in r.stdout
    again = run_python("-m", "experiments.export", "aul-is", "--onnx", str(out))
    assert again.returncode == 2 and "--overwrite" in again.stderr and "Traceback" not in again.stderr
    missing = run_python("-m", "experiments.export", "no-such-policy", "--onnx", str(tmp_path / "x.onnx"))
    assert missing.returncode == 2 and "Traceback" not in missing.stderr
    assert not (tmp_path / "x.onnx").exists()


@pytest.mark.slow
def test_export_cli_unwritable_target(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = run_python("-m", "experiments.export", "aul-is", "--onnx", str(blocker / "p.onnx"))
    assert r.returncode == 2 and "could not write" in r.stderr and "Traceback" not in r.stderr
