import numpy as np
import pytest

import jaxuwb as ju
from tests.test_gdop import gdop_numpy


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
    import jax

    b = ju.loss_bounds(ju.anchors.IS)
    r = ju.monte_carlo_gdop(np.array([b.argmin]), ju.anchors.IS, key=jax.random.key(0), n_samples=20000)
    assert float(r.mle[0]) == pytest.approx(0.124, abs=0.004)


def test_bad_region():
    with pytest.raises(ValueError):
        ju.AdmissibleRegion(d_min=3.0, r_max=1.0)
