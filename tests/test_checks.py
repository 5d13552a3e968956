"""Tests of ``jaxuwb._checks``."""

from __future__ import annotations

import numpy as np
import pytest

from jaxuwb import _checks


def test_number_helper():
    assert _checks.number("x", np.float32(0.5), minimum=0.0, strict=True) == 0.5
    for bad in (None, "1", 1 + 2j, True, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="x must"):
            _checks.number("x", bad)
    with pytest.raises(ValueError, match=r"\(0, inf\)"):
        _checks.number("x", 0.0, minimum=0.0, strict=True)
    assert _checks.integer("n", np.int64(3), minimum=1) == 3
