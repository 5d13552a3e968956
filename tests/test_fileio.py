"""Tests of ``jaxuwb.fileio``."""

from __future__ import annotations

import pytest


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
