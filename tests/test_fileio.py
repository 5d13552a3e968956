"""Tests of ``jaxuwb.fileio``."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.helpers import ROOT


def test_run_directory_claims(tmp_path):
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
    # a live process holding the lock keeps others out; a killed one's lock is taken over
    hold = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(tmp_path / "b")], stdout=subprocess.PIPE, text=True, cwd=ROOT
    )
    try:
        assert hold.stdout.readline().strip() == "held"
        with pytest.raises(fileio.RunDirError, match=f"in use by another run \\(pid {hold.pid}\\)"):
            with fileio.claim_dir(tmp_path / "b", resume=True):
                pass
    finally:
        hold.kill()  # SIGKILL: no clean-up runs
        hold.wait()
    assert (tmp_path / "b" / ".lock").exists() and (tmp_path / "b" / ".state.npz.999999.tmp").exists()
    (tmp_path / "b" / f".live.npz.{os.getpid()}.tmp").write_text("")  # a live process's write: kept
    with fileio.claim_dir(tmp_path / "b", resume=True) as d:
        assert sorted(p.name for p in d.iterdir()) == sorted([".lock", "kept.txt", f".live.npz.{os.getpid()}.tmp"])


HOLD = """
import sys, time
from jaxuwb import fileio
with fileio.claim_dir(sys.argv[1]) as d:
    (d / "kept.txt").write_text("1")
    (d / ".state.npz.999999.tmp").write_text("")  # a temporary its (dead) writer never renamed
    print("held", flush=True)
    time.sleep(60)
"""

RACE = """
import sys, time
from jaxuwb import fileio
time.sleep(max(0.0, float(sys.argv[2]) - time.time()))
try:
    with fileio.claim_dir(sys.argv[1]):
        t0 = time.time()
        time.sleep(0.3)
        t1 = time.time()
    print("won", t0, t1)
except fileio.RunDirError:
    print("lost")
"""


def test_one_claimant_wins_a_race_for_a_fresh_directory(tmp_path):
    import time

    for round_ in range(3):
        start = time.time() + 1.0
        procs = [
            subprocess.Popen(
                [sys.executable, "-c", RACE, str(tmp_path / f"r{round_}"), str(start)],
                stdout=subprocess.PIPE,
                text=True,
                cwd=ROOT,
            )
            for _ in range(4)
        ]
        results = [p.communicate(timeout=60)[0].split() for p in procs]
        held = sorted((float(r[1]), float(r[2])) for r in results if r[0] == "won")
        assert held and all(a[1] <= b[0] for a, b in zip(held, held[1:])), results  # never two at once


@pytest.mark.parametrize("name", ["under_a_file/run", "x" * 300, "nul\0byte"])
def test_unusable_output_directories_are_run_dir_errors(tmp_path, name):
    from jaxuwb import fileio

    (tmp_path / "under_a_file").write_text("")
    with pytest.raises(fileio.RunDirError, match="cannot use"):
        with fileio.claim_dir(tmp_path / name):
            pass


def test_cli_reports_an_unusable_out_as_a_usage_error(tmp_path, capsys):
    from jaxuwb.commands import train
    from studies import placement_bound

    (tmp_path / "f").write_text("")
    for main, args in ((placement_bound.main, []), (train.main, ["--smoke"])):
        with pytest.raises(SystemExit) as e:
            main([*args, "--out", str(tmp_path / "f" / "run")])
        assert e.value.code == 2 and "cannot use" in capsys.readouterr().err


@pytest.mark.parametrize(
    "text, want",
    [("gopigo3-dwm1001", "gopigo3-dwm1001"), ("/etc/passwd", "-etc-passwd"), ("../../x", "-..-x"), ("..", "unnamed")]
    + [("a b/c\0d", "a-b-c-d"), ("é" * 100, "-" * 64)],
)
def test_safe_name_is_one_path_component(text, want):
    from jaxuwb import fileio

    got = fileio.safe_name(text)
    assert got == want and "/" not in got and not got.startswith(".")
