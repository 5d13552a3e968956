"""Tests of ``jaxuwb.geometry.loss``."""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import jaxuwb as ju
from jaxuwb.geometry.loss import alpha_for_minimum
from jaxuwb.sim import config as C
from tests.helpers import FUZZ, gdop_numpy, mostly, names_one_of


@FUZZ
@given(alpha=mostly(st.floats(0.0, 50.0)), c1=mostly(st.floats(-2.0, 2.0)), k1=mostly(st.floats(-5.0, 5.0)))
def test_loss_params_validate(alpha, c1, k1):
    try:
        p = ju.LossWeights(alpha, c1, k1)
    except ValueError as e:
        names_one_of(e, "LossWeights.alpha", "LossWeights.c1", "LossWeights.k1")
        return
    assert all(math.isfinite(v) for v in (p.alpha, p.c1, p.k1))


@FUZZ
@given(distance=mostly(st.floats(0.45, 2.0)))
def test_alpha_for_minimum_clear_error_or_positive(distance):
    try:
        a = alpha_for_minimum(ju.anchors.IS, distance)
    except ValueError as e:
        names_one_of(e, "distance")
        return
    assert math.isfinite(a) and a > 0


def test_matches_formula():
    a = ju.anchors.IS
    rng = np.random.default_rng(1)
    p = rng.uniform(-2, 2, (500, 2))
    d = np.linalg.norm(p[:, None] - a, axis=-1)
    expect = gdop_numpy(p, a) + 10.0 * (0.51 * np.exp(-3.152 * d)).sum(-1)
    np.testing.assert_allclose(ju.loss(p, a), expect, rtol=2e-4)
    np.testing.assert_allclose(ju.short_range_error(0.0), 0.51)


def test_is_minimum_unique_and_in_front():
    b = ju.loss_bounds(ju.anchors.IS)
    x, y = b.argmin
    assert x > 0 and abs(y) < 0.01
    assert 0.8 <= x <= 0.9  # design §4: about 0.85 m
    np.testing.assert_allclose(ju.gdop([x, y], ju.anchors.IS), 3.0, atol=0.05)
    # unique: of the grid's local minima, only the global one is within 0.1 of ℓ_min
    # (the next basins, behind-left and behind-right, are ~0.15 higher)
    from scipy.ndimage import minimum_filter

    region = ju.AdmissibleRegion()
    ticks = np.arange(-region.r_max, region.r_max + region.resolution / 2, region.resolution)
    xx, yy = np.meshgrid(ticks, ticks, indexing="ij")
    grid = np.array(ju.loss(np.stack([xx, yy], -1), ju.anchors.IS))
    r = np.hypot(xx, yy)
    grid[(r < region.d_min) | (r > region.r_max)] = np.inf
    local = (grid == minimum_filter(grid, size=5)) & np.isfinite(grid)
    near_best = local & (grid < b.min + 0.1)
    assert near_best.sum() == 1
    assert (xx[near_best][0], yy[near_best][0]) == pytest.approx((x, y), abs=1e-9)
    pts = region.grid()
    values = np.asarray(ju.loss(pts, ju.anchors.IS))
    assert b.min == pytest.approx(values.min())
    assert b.max == pytest.approx(values.max())


def test_scaled_loss_in_unit_interval_on_admissible_region():
    pts = ju.AdmissibleRegion().grid()[::37]
    s = np.asarray(ju.scaled_loss(pts, ju.anchors.IS))
    assert s.min() >= -1e-6 and s.max() <= 1 + 1e-6
    b = ju.loss_bounds(ju.anchors.IS)
    assert float(ju.scaled_loss(b.argmin, ju.anchors.IS)) == pytest.approx(0.0, abs=1e-6)


def test_bounds_cached_per_layout():
    assert ju.loss_bounds(ju.anchors.EQ) is ju.loss_bounds(np.array(ju.anchors.EQ))
    assert ju.loss_bounds(ju.anchors.EQ) != ju.loss_bounds(ju.anchors.IS)


def test_mle_floor_at_loss_minimum():
    """design §4: holding the tag at the IS optimum gives an MLE of about 12.4 cm at σ = 5 cm."""

    b = ju.loss_bounds(ju.anchors.IS)
    r = ju.monte_carlo_gdop(np.array([b.argmin]), ju.anchors.IS, key=jax.random.key(0), n_samples=20000)
    assert float(r.mle[0]) == pytest.approx(0.124, abs=0.004)


def test_bad_region():
    with pytest.raises(ValueError):
        ju.AdmissibleRegion(d_min=3.0, r_max=1.0)


@pytest.mark.parametrize("layout", ["IS", "EQ"])
@pytest.mark.parametrize("distance", [0.5, 0.6, 0.85])
def test_alpha_for_minimum_places_the_grid_minimum(layout, distance):
    a = ju.anchors.get(layout)
    alpha = alpha_for_minimum(a, distance)
    b = ju.loss_bounds(a, ju.LossWeights(alpha=alpha))
    assert b.argmin[0] == pytest.approx(distance, abs=0.011) and abs(b.argmin[1]) < 0.011


def test_alpha_for_minimum_matches_the_paper_value():
    # design §4: α = 10 puts the IS minimum at about 0.85 m
    assert alpha_for_minimum(ju.anchors.IS, 0.85) == pytest.approx(10.0, rel=0.02)
    # farther minima need a heavier short-range term
    alphas = [alpha_for_minimum(ju.anchors.IS, x) for x in (0.5, 0.6, 0.7, 0.85)]
    assert alphas == sorted(alphas)
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(ValueError):
            alpha_for_minimum(ju.anchors.IS, bad)


def test_eq_argmin_is_in_the_front_sector():
    x, y = ju.loss_bounds(ju.anchors.EQ).argmin
    assert x > 0 and abs(np.arctan2(y, x)) < np.pi / 4
    assert abs(y) < 0.011


def test_region_touching_an_anchor_is_rejected():
    with pytest.raises(ValueError, match="anchor lies inside"):
        ju.loss_bounds(ju.anchors.IS, region=ju.AdmissibleRegion(d_min=0.1))
    with pytest.raises(ValueError, match="inside the collision distance"):  # an EnvConfig refuses it up front
        C.EnvConfig(d_m=0.1)
    for bad in (np.nan, np.inf, -1.0):
        with pytest.raises(ValueError):
            ju.AdmissibleRegion(d_min=bad)
        with pytest.raises(ValueError):
            ju.LossWeights(alpha=bad)
