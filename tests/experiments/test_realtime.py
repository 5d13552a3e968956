"""Tests of ``python -m experiments.realtime``."""

from __future__ import annotations

import pytest

onnx = pytest.importorskip("onnx", reason="the [deploy] extra")


def test_realtime_loop(tmp_path):
    from experiments import realtime

    log = tmp_path / "ticks.csv"
    stats = realtime.main(["--seconds", "3", "--no-sleep", "--log", str(log)])
    assert stats["ticks"] == 30 and stats["misses"] == 0
    assert 0 < stats["median_us"] <= stats["p99_us"] <= stats["max_us"]
    assert stats["mle_cm"] < 100 and stats["mle_filter_cm"] < 100
    long = realtime.main(["--seconds", "30", "--no-sleep"])
    assert long["mle_filter_cm"] < 0.9 * long["mle_cm"]  # the filter beats the per-step fix on the robot too
    assert len(log.read_text().splitlines()) == 31
    onnx_stats = realtime.main(["--seconds", "3", "--no-sleep", "--backend", "onnx"])
    assert onnx_stats["mle_cm"] == pytest.approx(stats["mle_cm"], abs=1.0)


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--seconds", "0"], "--seconds"),
        (["--policy", "no-such-policy"], "no policy checkpoint"),
        (["--log", "/no/such/dir/ticks.csv"], "--log"),
        (["--onnx", "missing.onnx", "--backend", "onnx"], "--onnx"),
    ],
)
def test_realtime_cli_errors(argv, says, capsys):
    from experiments import realtime

    with pytest.raises(SystemExit) as e:
        realtime.main(argv)
    assert e.value.code == 2 and says in capsys.readouterr().err
