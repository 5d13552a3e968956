"""Tests of ``jaxuwb.configio``: the config registry and JSON round trips."""

from __future__ import annotations

import dataclasses
import json

import pytest

from jaxuwb import configio
from jaxuwb.geometry.loss import LossWeights
from jaxuwb.sensing.noise import RealisticNoise
from jaxuwb.sim.config import EnvConfig


def test_round_trip_is_equal_and_hashable():
    cfg = EnvConfig(noise=RealisticNoise(sigma=0.07), loss=LossWeights(alpha=4.0), anchors=((0, 0), (0.3, 0), (0, 0.3)))
    back = configio.from_dict(json.loads(json.dumps(configio.to_dict(cfg))), expect="EnvConfig")
    assert back == cfg and hash(back) == hash(cfg)


def test_a_renamed_class_still_reads_its_old_name():
    """Checkpoints written before the Foo / FooParams convention store ``LossParams``."""
    assert configio.from_dict({"type": "LossParams", "alpha": 3.0, "c1": 0.51, "k1": -3.152}) == LossWeights(alpha=3.0)
    assert configio.to_dict(LossWeights())["type"] == "LossWeights"


def test_only_registered_classes_are_rebuilt():
    @dataclasses.dataclass(frozen=True)
    class NotRegistered:
        x: int = 0

    with pytest.raises(ValueError, match="expected a config of type"):
        configio.from_dict({"type": "NotRegistered", "x": 1})
    with pytest.raises(ValueError, match="expected a config of type EnvConfig, got 'LossWeights'"):
        configio.from_dict(configio.to_dict(LossWeights()), expect="EnvConfig")
    with pytest.raises(ValueError, match="unknown fields"):
        configio.from_dict({"type": "LossWeights", "alpha": 1.0, "evil": 1})
    with pytest.raises(ValueError, match="expected a config object"):
        configio.from_dict([1, 2])
    assert "EnvConfig" in configio.registered() and "LossParams" not in configio.registered()


def test_register_refuses_a_second_class_under_one_name():
    @dataclasses.dataclass(frozen=True)
    class EnvConfig:  # noqa: F811 — a different class of the same name
        pass

    with pytest.raises(ValueError, match="registered twice"):
        configio.register()(EnvConfig)
    with pytest.raises(TypeError, match="not a dataclass"):
        configio.register()(int)
