"""Robot description files: the shipped examples, every validation, and their way into train and campaign."""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from jaxuwb.assessment import evaluation
from jaxuwb.control import policy
from jaxuwb.deploy import checkpoint
from jaxuwb.sensing.noise import RealisticNoise
from jaxuwb.sim import robot
from jaxuwb.sim.config import EnvConfig

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "robots").glob("*.toml"))


def test_examples_load():
    assert len(EXAMPLES) >= 2
    paper = robot.load(ROOT / "robots" / "paper.toml")
    assert paper.env_config().anchor_array.tolist() == EnvConfig().anchor_array.tolist()
    assert paper.env_config() == EnvConfig(anchors=((0.14, 0.175), (0.14, -0.175), (-0.14, 0.0)))
    square = robot.load(ROOT / "robots" / "square4.toml")
    env = square.env_config()
    assert env.n_anchors == 4 and env.footprint == (0.4, 0.3) and env.d_m == 0.4
    assert isinstance(env.noise, RealisticNoise) and env.noise.sigma == 0.04


def _write(tmp_path, text):
    p = tmp_path / "r.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text, says",
    [
        ('name = "x"\nwheels = 4\n', "unknown keys"),
        ("anchors = 'IS'\n", "'name'"),
        ('name = "x"\nanchors = [[0, 0], [1, 1]]\n', "at least 3"),
        ('name = "x"\nanchors = [[0, 0], [0.1, 0.1], [0.2, 0.2]]\n', "collinear"),
        ('name = "x"\nanchors = "pentagon"\n', "unknown anchor layout"),
        ('name = "x"\nanchors = [[0, 0], [0.1, "a"], [0.2, 0.0]]\n', "numbers"),
        ('name = "x"\nv_max = -0.5\n', "v_max"),
        ('name = "x"\nt_s = "fast"\n', "must be a number"),
        ('name = "x"\nfootprint = [0.3]\n', "footprint"),
        ('name = "x"\nfootprint = [0.3, 0.0]\n', "footprint"),
        ('name = "x"\nnoise = "perfect"\n', "'noise' must be one of"),
        ('name = "x"\nnoise = "realistic"\n[noise_params]\nsigmaa = 0.1\n', "unknown keys"),
        ('name = "x"\n[noise_params]\nsigma = -1\n', "sigma"),
        ('name = "x"\nactuation = "jerky"\n', "'actuation' must be one of"),
        ('name = "x"\n[actuation_params]\nlatency = 3\n', "latency"),
        ('name = "x"\nd_m = 0.01\n', "anchor lies inside"),
        ('name = "x"\nanchors = [[0.14, 0.175]\n', "not valid TOML"),
    ],
)
def test_bad_robot_files_are_clear_errors(tmp_path, text, says):
    with pytest.raises(ValueError, match=says):
        robot.load(_write(tmp_path, text)).env_config().loss_bounds()


def test_missing_robot_file():
    with pytest.raises(FileNotFoundError):
        robot.load(ROOT / "robots" / "nope.toml")


def test_controller_on_a_robot(tmp_path):
    square = robot.load(ROOT / "robots" / "square4.toml")
    sul = evaluation.controller("sul", None, robot=square)
    assert sul.name == "SUL-square-4-anchors" and sul.env.n_anchors == 4 and sul.env.footprint == (0.4, 0.3)
    assert evaluation.controller(sul.name, None, robot=square) is sul
    r = evaluation.evaluate("GEO", "circle", 0.85, 4, robot=square, noise=None, duration=3.0)
    assert np.isfinite(r.mu_cm)
    with pytest.raises(ValueError, match="with a robot description"):
        evaluation.controller("AUL-IS", robot=square)
    with checkpoint.locate("aul-is") as shipped:  # a checkpoint trained for the paper's robot
        shutil.copy(shipped, tmp_path / "is.npz")
    with pytest.raises(ValueError, match="another robot"):
        evaluation.controller(tmp_path / "is.npz", robot=square)


def test_train_and_campaign_take_a_robot_file(tmp_path):
    out = tmp_path / "run"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "experiments.train",
            "--smoke",
            "--robot",
            "robots/square4.toml",
            "--out",
            str(out),
            "--summary-realizations",
            "2",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    spec, _, extra = policy.read(out / "policy.npz")
    assert extra["robot"] == "square-4-anchors" and spec.env.n_anchors == 4 and spec.env.footprint == (0.4, 0.3)
    assert "under square-4-anchors's own ranging model" in (out / "summary.md").read_text()
    c = subprocess.run(
        [
            sys.executable,
            "-m",
            "experiments.campaign",
            "--robot",
            "robots/square4.toml",
            "--methods",
            "SUL",
            "GEO",
            str(out / "policy.npz"),
            "--realizations",
            "2",
            "--distances",
            "85",
            "--scenarios",
            "front",
            "circle",
            "--no-figures",
            "--out",
            str(tmp_path / "c"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert c.returncode == 0, c.stderr[-2000:]
    md = (tmp_path / "c" / "results.md").read_text()
    assert "GEO-square-4-anchors vs SUL-square-4-anchors" in md and "Robot: square-4-anchors" in md


def test_eval_result_names_the_resolved_method():
    square = robot.load(ROOT / "robots" / "square4.toml")
    assert evaluation.evaluate("sul", "front", 0.85, 2, robot=square, duration=1.0).method == "SUL-square-4-anchors"
    assert evaluation.evaluate("aul-is", "front", 0.85, 2, duration=1.0).method == "AUL-IS"
