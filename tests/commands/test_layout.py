"""``python -m experiments.layout``: its files, the robot file it writes, bad arguments."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from jaxuwb.commands import layout
from jaxuwb.sim import robot as robot_file
from tests.helpers import ROOT

SMALL = ["--starts", "4", "--steps", "30", "--samples", "16", "--grid", "0.07"]


@pytest.mark.slow
def test_layout_writes_a_robot_file_tables_and_maps(tmp_path):
    out = layout.main(["--objective", "active", "--out", str(tmp_path / "a"), *SMALL])
    names = {p.name for p in out.iterdir()}
    assert {"layout.toml", "layout.md", "layout.csv", "layout.json", "layout.png"} <= names
    rec = json.loads((out / "layout.json").read_text())
    bot = robot_file.load(out / "layout.toml")
    np.testing.assert_allclose(bot.env_config().anchor_array, rec["anchors"], atol=1e-9)
    assert bot.footprint == (0.28, 0.35) and rec["picked"] in rec["candidates"]
    assert rec["settings"]["form"] == "monte_carlo"  # the active use's default: the analytic form misjudges it
    assert any(name.startswith("grid best") for name in rec["candidates"])
    md = (out / "layout.md").read_text()
    for name in ("optimised", "IS", "EQ", "RT", "static analytic", "active MC MLE"):
        assert name in md


@pytest.mark.slow
def test_layout_four_anchors_on_a_robot_file(tmp_path):
    out = layout.main(
        [
            "--anchors",
            "4",
            "--objective",
            "static",
            "--noise",
            "realistic",
            "--robot",
            str(ROOT / "robots" / "square4.toml"),
            "--no-figures",
            "--out",
            str(tmp_path / "b"),
            *SMALL,
        ]
    )
    bot = robot_file.load(out / "layout.toml")
    assert bot.n_anchors == 4 and bot.footprint == (0.40, 0.30) and bot.noise.sigma == 0.04
    assert "SQ" in (out / "layout.md").read_text() and not (out / "layout.png").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["--grid", "0"],
        ["--starts", "0"],
        ["--min-spacing", "-1"],
        ["--hold-distance", "-0.6"],
        ["--anchors", "5"],
        ["--robot", "nowhere.toml"],
    ],
)
def test_bad_arguments_are_usage_errors(tmp_path, argv):
    with pytest.raises(SystemExit) as e:
        layout.main([*argv, "--out", str(tmp_path / "c")])
    assert e.value.code == 2


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--grid", "0.005", "--objective", "active"], "layouts of 3 on a 0.005 m grid"),
        (["--min-spacing", "5"], "do not fit on the mount"),
        (["--min-spacing", "0.4", "--anchors", "4"], "do not fit on the mount"),
    ],
)
def test_a_design_that_cannot_run_is_refused_before_out_is_claimed(tmp_path, argv, says, capsys):
    """Inside the CLI's own ranges, but impossible on this mount: exit 2, one line, nothing written."""
    with pytest.raises(SystemExit) as e:
        layout.main([*argv, "--out", str(tmp_path / "c")])
    assert e.value.code == 2 and says in capsys.readouterr().err and not (tmp_path / "c").exists()


def test_a_robot_whose_footprint_passes_its_collision_distance_is_refused_first(tmp_path, capsys):
    wide = dataclasses.replace(robot_file.Robot(name="wide"), footprint=(0.8, 0.6))
    (tmp_path / "wide.toml").write_text(robot_file.to_toml(wide, "a footprint past d_m"))
    with pytest.raises(SystemExit) as e:
        layout.main(["--robot", str(tmp_path / "wide.toml"), "--out", str(tmp_path / "c")])
    assert e.value.code == 2 and "beyond its collision distance" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()
