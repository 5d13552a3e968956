"""``experiments._cli.claimed``: a command that fails after claiming ``--out`` never leaves a silent half."""

from __future__ import annotations

import argparse
import errno

import pytest

from jaxuwb.commands import _cli


def _args(out, overwrite=False):
    return argparse.Namespace(out=out, overwrite=overwrite)


@pytest.mark.parametrize(
    "error", [ValueError("a bad log\nsecond line"), OSError(errno.ENOSPC, "No space left on device")]
)
def test_bad_input_or_a_refused_write_removes_what_the_run_wrote(tmp_path, error, capsys):
    ap = _cli.parser("demo", None)
    for out, existed in ((tmp_path / "new", False), (tmp_path / "empty", True)):
        if existed:
            out.mkdir()
        with pytest.raises(SystemExit) as e:
            with _cli.claimed(ap, _args(out)):
                (out / "half.csv").write_text("a,b\n")
                (out / "sub").mkdir()
                raise error
        err = capsys.readouterr().err
        assert e.value.code == 2 and "nothing was kept" in err and "second line" not in err
        assert out.exists() == existed and (not existed or list(out.iterdir()) == [])


def test_an_interrupt_leaves_the_partial_run_marked(tmp_path):
    ap = _cli.parser("demo", None)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        with _cli.claimed(ap, _args(out)):
            (out / "half.csv").write_text("a,b\n")
            raise KeyboardInterrupt
    assert (out / "half.csv").exists() and "KeyboardInterrupt" in (out / _cli.INCOMPLETE).read_text()


def test_a_run_that_finishes_keeps_its_files(tmp_path):
    ap = _cli.parser("demo", None)
    with _cli.claimed(ap, _args(tmp_path / "ok")) as out:
        (out / "results.csv").write_text("a\n")
    assert sorted(p.name for p in out.iterdir()) == ["results.csv"]


def test_counts_and_ranging_lists_are_checked_where_they_are_parsed(capsys):
    import argparse

    from jaxuwb.commands import _cli

    ap = argparse.ArgumentParser(prog="x")
    ap.add_argument("--n", type=_cli.count(2, 10), default=3)
    _cli.add_noises(ap, ["paper"], ["paper", "realistic"])
    assert ap.parse_args(["--n", "10", "--noise", "REALISTIC", "paper"]).noise == ["realistic", "paper"]
    for argv, says in ((["--n", "1"], "must be in [2, 10], got 1"), (["--n", "x"], "not an integer"),
                       (["--noise", "lab"], "invalid choice")):  # fmt: skip
        with pytest.raises(SystemExit) as e:
            ap.parse_args(argv)
        assert e.value.code == 2 and says in capsys.readouterr().err
