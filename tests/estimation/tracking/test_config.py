"""``jaxuwb.estimation.tracking.config``: the filter's config, its numbers and the one tuning per ranging kind."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from jaxuwb.estimation import tracking
from jaxuwb.estimation.tracking.config import TUNED, Tracker, TrackerParams, tuning_of


def test_params_are_float32_in_field_order_and_structure_is_read_from_the_config():
    config = Tracker(motion="imm-ct", offset_sigma=0.03, reset_after=5)
    p = config.params()
    assert isinstance(p, TrackerParams) and all(np.asarray(v).dtype == np.float32 for v in p)
    assert float(p.offset_sigma) == np.float32(0.03) and float(p.reset_after) == 5.0
    assert config.shape == dict(order=1, models=3, turn=True, offsets=True)
    assert Tracker(motion="ca").shape == dict(order=2, models=1, turn=False, offsets=False)
    assert Tracker(motion="ct").turning == 1.0 and Tracker(motion="imm-ct").turning == 0.0


def test_each_ranging_kind_has_its_tuning_by_name_in_any_case():
    assert set(TUNED) == {"paper", "realistic", "miluv"}
    for kind, config in TUNED.items():
        assert tuning_of(kind.upper()) is config and tuning_of(config) is config
    assert TUNED["realistic"].offsets and not TUNED["paper"].offsets  # biases are estimated where they exist
    with pytest.raises(ValueError, match="unknown filter tuning 'sonar'"):
        tuning_of("sonar")
    with pytest.raises(ValueError, match="tuning must be a Tracker"):
        tuning_of(3)


def test_a_bad_config_names_its_field():
    with pytest.raises(ValueError, match="unknown motion model"):
        Tracker(motion="spline")
    with pytest.raises(ValueError, match="Tracker.range_bias"):
        Tracker(range_bias=2.0)
    with pytest.raises(ValueError, match="Tracker.reset_after"):
        Tracker(reset_after=1.5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        TUNED["paper"].gate = 1.0  # the shipped tunings cannot be changed in place
    assert tracking.GATE_95 < tracking.GATE_99 and tracking.GATE2_99 < tracking.GATE2_999
