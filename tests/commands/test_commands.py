"""Tests of the ``jaxuwb`` command (:mod:`jaxuwb.commands`): its usage, its errors, and that an
installed copy of the package, outside the checkout, trains with ``jaxuwb train --smoke``."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from jaxuwb import commands, tuned
from tests.helpers import ROOT


def test_the_usage_lists_every_command(capsys):
    with pytest.raises(SystemExit) as e:
        commands.main(["--help"])
    out = capsys.readouterr().out
    assert e.value.code == 0 and all(f"  {name}" in out for name in commands.COMMANDS)
    assert set(commands.COMMANDS) == {
        "train", "campaign", "evaluate", "export", "realtime", "layout", "fit-ranging", "gdop-maps", "safety"
    }  # fmt: skip


@pytest.mark.parametrize("argv, code", [([], 2), (["trian"], 2)])
def test_a_missing_or_unknown_command_is_a_usage_error(argv, code, capsys):
    with pytest.raises(SystemExit) as e:
        commands.main(argv)
    captured = capsys.readouterr()
    assert e.value.code == code and "usage: jaxuwb <command>" in captured.out + captured.err
    if argv:
        assert "unknown command 'trian'; valid: train, campaign" in captured.err


def test_a_command_usage_names_the_installed_program(capsys):
    with pytest.raises(SystemExit):
        commands.main(["export", "--help"])
    assert capsys.readouterr().out.startswith("usage: jaxuwb export")
    from jaxuwb.commands import _cli

    assert _cli.PROG is None  # restored: the same command run in-process afterwards reads its module's name


@pytest.mark.slow
def test_an_installed_copy_outside_the_checkout_trains(tmp_path):
    """``pip install .`` (its build backend fetched as pip does; the dependencies left out: this
    venv has them) into a folder of its own, then ``jaxuwb train --smoke`` from a folder with no
    checkout: the package, its shipped policies and tunings, and the console script are all in the
    install."""
    wheels, site = tmp_path / "wheels", tmp_path / "site"
    pip = [sys.executable, "-m", "pip", "-q", "--disable-pip-version-check"]
    subprocess.run([*pip, "wheel", "--no-deps", "-w", str(wheels), str(ROOT)], check=True)
    (wheel,) = wheels.glob("jaxuwb-*.whl")
    subprocess.run([*pip, "install", "--no-deps", "--target", str(site), str(wheel)], check=True)
    assert {p.name for p in (site / "jaxuwb" / "tunings").glob("*.json")} == {f"{n}.json" for n in tuned.names()}
    for folder in ("safety", "estimation/tracking"):  # the concept folders are packages of the install
        assert (site / "jaxuwb" / folder / "__init__.py").is_file(), folder
    assert not (site / "experiments").exists() and not (site / "studies").exists()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = dict(os.environ, PYTHONPATH=str(site))
    where = subprocess.run(
        [sys.executable, "-c", "import jaxuwb; print(jaxuwb.__file__)"], cwd=elsewhere, env=env, check=True,
        capture_output=True, text=True,
    )  # fmt: skip
    assert where.stdout.strip().startswith(str(site))
    script = site / "bin" / "jaxuwb"
    argv = [str(script)] if script.exists() else [sys.executable, "-m", "jaxuwb"]
    run = subprocess.run(
        [*argv, "train", "--smoke", "--out", "run", "--summary-realizations", "2"], cwd=elsewhere, env=env,
        capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert run.returncode == 0 and not run.stderr.strip().endswith("run"), run.stderr[-2000:]
    assert "ETA" in run.stdout and (elsewhere / "run" / "policy.npz").stat().st_size > 0
