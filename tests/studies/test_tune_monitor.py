"""Tests of ``studies.tune_monitor``: its grid, a small run's tables, and its errors (the rule
itself: tests/safety/test_tuning.py)."""

from __future__ import annotations

import pytest

from jaxuwb.safety import barrier
from studies import tune_monitor
from tests.helpers import ROOT


def test_the_grid_lowers_the_margin_and_varies_the_monitor():
    for kind in ("realistic", "miluv"):
        cands = tune_monitor.candidates(kind)
        assert len(cands) == 3 * 3 * 2
        margins = sorted({layer.margin for layer, _ in cands})
        assert (
            margins == sorted(tune_monitor.MARGINS[kind])
            and margins[0] < barrier.TUNED[kind].margin
            or kind == "realistic"
        )
        assert all(layer.estimate == barrier.TUNED[kind].estimate for layer, _ in cands)


@pytest.mark.slow
def test_a_small_run_writes_its_tables(tmp_path, capsys):
    chosen = tune_monitor.main(
        ["--robot", str(ROOT / "robots" / "anchorbot-tof.toml"), "--episodes", "2", "--kinds", "realistic",
         "--methods", "GEO-IS", "--out", str(tmp_path / "t")]
    )  # fmt: skip
    assert set(chosen) == {"realistic"} and chosen["realistic"] in tune_monitor.candidates("realistic")
    md = (tmp_path / "t" / "tuning.md").read_text()
    assert md.count("**(chosen)**") == 1 and "ETA" in capsys.readouterr().out
    assert len((tmp_path / "t" / "tuning.csv").read_text().splitlines()) == 1 + 18  # one controller: a row a trial
    assert "GEO-IS's own" in md


def test_a_robot_without_a_ring_is_a_usage_error(tmp_path, capsys):
    path = tmp_path / "bare.toml"
    path.write_text((ROOT / "robots" / "anchorbot-tof.toml").read_text().split("[proximity]")[0])
    with pytest.raises(SystemExit) as e:
        tune_monitor.main(["--robot", str(path), "--out", str(tmp_path / "o")])
    assert e.value.code == 2 and "no [proximity] table" in capsys.readouterr().err


def test_an_unknown_tuning_controller_is_a_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        tune_monitor.main(["--robot", str(ROOT / "robots" / "anchorbot-tof.toml"), "--methods", "NOPE",
                           "--out", str(tmp_path / "o")])  # fmt: skip
    assert e.value.code == 2 and "unknown method 'NOPE'" in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_the_shipped_ring_tunings_are_grid_members_and_name_their_run():
    from jaxuwb import tuned
    from jaxuwb.safety import monitor

    record = tuned.record("ring")
    (run,) = record["runs"]
    assert ".tune_monitor " in run["command"] and "anchorbot-tof.toml" in run["command"] and run["commit"]
    assert sorted(run["kinds"]) == sorted(monitor.TUNED) == ["miluv", "realistic"]
    for kind, pair in monitor.TUNED.items():
        grid = tune_monitor.candidates(kind)
        assert pair in grid and all(own in grid for own in monitor.TUNED_FOR[kind].values())
        assert monitor.tuned_pair("a policy the rule never saw", kind) == pair
        assert monitor.tuned_pair("aul-is-robust", kind) == monitor.TUNED_FOR[kind]["AUL-IS-robust"]
    # a kind the ring's rule has not run: the barrier's own tuning and the default monitor
    assert monitor.tuned_pair("GEO-IS", "paper") == (barrier.tuned("GEO-IS", "paper"), monitor.CollisionMonitor())
    with pytest.raises(ValueError, match="unknown ranging kind"):
        monitor.tuned_pair("GEO-IS", "ideal")
