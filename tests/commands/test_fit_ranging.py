"""Tests of ``jaxuwb fit-ranging`` through the installed entry point (the fit and its command's
outputs and errors: tests/sensing/test_fitting.py)."""

from __future__ import annotations

import pytest

from jaxuwb import commands


def test_the_entry_point_names_the_command_in_its_usage(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        commands.main(["fit-ranging", "--data", str(tmp_path / "absent.csv"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "jaxuwb fit-ranging: error:" in err and "absent.csv" in err
    assert not (tmp_path / "o").exists()
