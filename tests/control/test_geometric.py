"""Tests of ``jaxuwb.control.geometric``."""

from __future__ import annotations

import numpy as np

from jaxuwb.assessment import evaluation


def test_geo_is_is_active_and_collision_free():
    geo = evaluation.evaluate("GEO-IS", "line", 0.85, n_realizations=50)
    static = evaluation.evaluate("SUL-IS", "line", 0.85, n_realizations=50)
    assert geo.mu_cm < static.mu_cm
    assert geo.collision_fraction == 0.0
    assert np.isfinite(geo.sigma_cm)
