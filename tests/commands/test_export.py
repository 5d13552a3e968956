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


def test_a_directory_or_an_existing_file_is_refused_in_process(tmp_path, capsys):
    from jaxuwb.commands import export

    (tmp_path / "taken.onnx").write_text("x")
    for target, says in ((tmp_path, "is a directory"), (tmp_path / "taken.onnx", "--overwrite")):
        with pytest.raises(SystemExit) as e:
            export.main(["aul-is", "--onnx", str(target)])
        assert e.value.code == 2 and says in capsys.readouterr().err
    assert (tmp_path / "taken.onnx").read_text() == "x"
