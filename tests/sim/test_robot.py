"""Tests of ``jaxuwb.sim.robot``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from jaxuwb.sensing.noise import RealisticNoise
from jaxuwb.sim import robot
from jaxuwb.sim.config import EnvConfig
from tests.helpers import FUZZ, ROOT, any_float, junk, names_one_of

_robot_value = st.one_of(
    junk,
    st.lists(st.lists(any_float, max_size=3), max_size=5),
    st.lists(any_float, max_size=3),
    st.dictionaries(st.sampled_from(["sigma", "dropout_prob", "latency", "x"]), junk, max_size=2),
)


def _robot_keys():
    from jaxuwb.sim import robot

    return robot.KEYS


@FUZZ
@given(data=st.dictionaries(st.sampled_from([*_robot_keys(), "wheels"]), _robot_value, max_size=6))
def test_robot_descriptions_are_a_robot_or_a_value_error(data):
    """Any TOML-shaped table: a valid Robot whose config builds its loss bounds, or one clear ValueError."""
    from jaxuwb.sim import robot

    data.setdefault("name", "fuzz")
    try:
        r = robot.from_dict(data, "fuzz.toml")
        r.env_config().loss_bounds()
    except ValueError as e:
        assert str(e).startswith("fuzz.toml: "), e  # the file, then the key it is about
        names_one_of(e, "unknown keys", *data)


EXAMPLES = sorted((ROOT / "robots").glob("*.toml"))


def _write(tmp_path, text):
    p = tmp_path / "r.toml"
    p.write_text(text)
    return p


def test_examples_load():
    assert len(EXAMPLES) >= 2
    paper = robot.load(ROOT / "robots" / "paper.toml")
    assert paper.env_config().anchor_array.tolist() == EnvConfig().anchor_array.tolist()
    assert paper.env_config() == EnvConfig(anchors=((0.14, 0.175), (0.14, -0.175), (-0.14, 0.0)))
    square = robot.load(ROOT / "robots" / "square4.toml")
    env = square.env_config()
    assert env.n_anchors == 4 and env.footprint == (0.4, 0.3) and env.d_m == 0.4
    assert isinstance(env.noise, RealisticNoise) and env.noise.sigma == 0.04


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
        ('name = "x"\nd_m = 0.1\n', "inside the collision distance"),
        ('name = "x"\nd_m = 1e-9\n', "d_m"),
        ('name = "x"\nt_s = 1e-9\n', "t_s"),
        ('name = "x"\nt_s = 1e-6\n', "t_s"),
        ('name = "x"\nv_max = 1e30\n', "v_max"),
        ('name = "x"\nomega_max = 1e9\n', "omega_max"),
        (
            'name = "x"\nanchors = ['
            + ", ".join(f"[{0.2 * np.cos(k / 3):.4f}, {0.2 * np.sin(k / 3):.4f}]" for k in range(17))
            + "]\n",
            "at most 16",
        ),
        ('name = "x"\nanchors = [[0.14, 0.175]\n', "not valid TOML"),
        ('name = "x"\nextra = ' + "[" * 20_000 + "]" * 20_000 + "\n", "nested"),
        ('name = "x"\n[a.b.c.d.e.f.g.h]\nv = 1\n', "nested deeper"),
        ('name = "x"\n# ' + "x" * 70_000 + "\n", "at most"),
    ],
)
def test_bad_robot_files_are_clear_errors(tmp_path, text, says):
    with pytest.raises(ValueError, match=says):
        robot.load(_write(tmp_path, text)).env_config().loss_bounds()


def test_missing_robot_file():
    with pytest.raises(FileNotFoundError):
        robot.load(ROOT / "robots" / "nope.toml")


def test_to_toml_reads_back_as_the_same_robot(tmp_path):
    import dataclasses

    from jaxuwb.sim.actuation import Actuation

    custom = dataclasses.replace(
        robot.load(ROOT / "robots" / "square4.toml"),
        name='quote "me"',
        anchors=((0.2, 0.15), (0.2, -0.15), (-0.123457, 0.0)),  # micrometres: what a robot file keeps
        actuation=Actuation(lag=0.1, latency=1),
    )
    for bot in (robot.load(ROOT / "robots" / "paper.toml"), custom):
        path = tmp_path / "bot.toml"
        path.write_text(robot.to_toml(bot, "made by a test\nsecond line"))
        assert robot.load(path) == bot
    # a float32 design's noise is not written out: anchors are kept to the micrometre
    noisy = dataclasses.replace(custom, anchors=((0.14, 0.17500000000000002), (0.14, -0.175), (-0.1234567891, 0.0)))
    text = robot.to_toml(noisy)
    assert "[0.14, 0.175]" in text and "-0.123457" in text and "0.17500000000000002" not in text


def test_a_robot_file_carries_a_proximity_ring_and_writes_it_back(tmp_path):
    import dataclasses
    import tomllib

    from jaxuwb.sensing.proximity import ProximityRing

    bot = robot.load(ROOT / "robots" / "anchorbot-tof.toml")
    assert bot.proximity == ProximityRing() and bot.env_config().proximity == bot.proximity
    assert robot.load(ROOT / "robots" / "paper.toml").proximity is None  # the paper's robot keeps none
    posed = dataclasses.replace(bot, proximity=ProximityRing(poses=((0.14, 0.0, 0.0), (-0.14, 0.0, 3.0)), sigma=0.02))
    for b in (bot, posed):
        assert robot.from_dict(tomllib.loads(robot.to_toml(b))) == b
    base = {"name": "x"}
    for table, says in [
        ("bogus", "must be a table"),
        ({"n": 0}, "ProximityRing.n"),
        ({"colour": 1}, "unknown keys"),
        ({"fov": "wide"}, "fov must be a number"),
        ({"poses": [[0.1, 0.0]]}, r"poses\[0\]"),
        ({"poses": "ring"}, "poses must be a list"),
    ]:
        with pytest.raises(ValueError, match=says):
            robot.from_dict({**base, "proximity": table}, "x.toml")
