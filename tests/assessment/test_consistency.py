"""Tests of ``jaxuwb.assessment.consistency``: χ² bounds against scipy, and the NEES test on a
filter that is consistent by construction."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from jaxuwb.assessment import consistency


@pytest.mark.parametrize("p, dof", [(0.025, 200), (0.975, 200), (0.025, 150), (0.975, 300), (0.99, 3000)])
def test_chi2_quantile_matches_scipy(p, dof):
    assert consistency.chi2_quantile(p, dof) == pytest.approx(chi2.ppf(p, dof), rel=1e-3)


def test_the_textbook_bounds():
    lo, hi = consistency.bounds(100, 2)
    assert (round(lo, 2), round(hi, 2)) == (1.63, 2.41)
    lo, hi = consistency.bounds(50, 3)
    assert (round(lo, 2), round(hi, 2)) == (2.36, 3.72)
    with pytest.raises(ValueError, match="0 < p < 1"):
        consistency.chi2_quantile(1.5, 3)


def test_errors_drawn_from_their_covariance_pass_and_scaled_ones_fail():
    rng = np.random.default_rng(0)
    cov = np.array([[0.02, 0.005], [0.005, 0.01]])
    err = rng.multivariate_normal([0, 0], cov, size=(100, 300))
    covs = np.broadcast_to(cov, (100, 300, 2, 2))
    ok = consistency.check(consistency.nees(err, covs), 2)
    assert ok.low < ok.mean < ok.high and ok.inside > 0.9
    over = consistency.check(consistency.nees(err, covs / 2), 2)  # an over-confident filter
    assert over.mean > over.high and over.inside < 0.05
