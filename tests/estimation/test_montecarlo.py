"""Tests of ``jaxuwb.estimation.montecarlo``."""

from __future__ import annotations

import jax
import numpy as np
import pytest

import jaxuwb as ju


@pytest.mark.parametrize("bad", [np.nan, np.inf, -0.1, None, "x"])
def test_monte_carlo_rejects_bad_sigma(bad):
    with pytest.raises(ValueError, match="sigma"):
        ju.monte_carlo_gdop(np.array([[1.0, 0.0]]), ju.anchors.IS, key=__import__("jax").random.key(0), sigma=bad)


def circle(r, n=16):
    th = np.linspace(-np.pi, np.pi, n, endpoint=False)
    return np.stack([r * np.cos(th), r * np.sin(th)], -1)


@pytest.mark.parametrize("name", ["IS", "EQ", "SQ"])
def test_rmse_over_sigma_matches_analytic_gdop(name):
    a = ju.anchors.LAYOUTS[name]
    pts = np.concatenate([circle(0.5), circle(1.0)])
    sigma = 0.005  # σ·GDOP ≪ range: the linearised (CRLB) regime
    r = ju.monte_carlo_gdop(pts, a, key=jax.random.key(1), sigma=sigma, n_samples=4000)
    g = np.asarray(ju.gdop(pts, a))
    np.testing.assert_allclose(np.asarray(r.gdop), g, rtol=0.10)
    assert np.all(np.asarray(r.bias) < 0.2 * sigma * g)
    assert np.all(np.asarray(r.converged) > 0.99)


def test_mle_bias_gdop_consistent():
    pts = circle(0.8, 8)
    r = ju.monte_carlo_gdop(pts, ju.anchors.IS, key=jax.random.key(2), n_samples=2000)
    rms = 0.05 * np.asarray(r.gdop)
    # E‖e‖ ≤ sqrt(E‖e‖²) = sqrt(spread² + bias²)
    assert np.all(np.asarray(r.mle) <= np.sqrt(rms**2 + np.asarray(r.bias) ** 2) + 1e-6)
    assert np.all(np.asarray(r.mle) > 0.5 * rms)


def test_shapes_reproducibility_and_keys():
    pts = np.zeros((3, 5, 2)) + [1.0, 0.2]
    r1 = ju.monte_carlo_gdop(pts, ju.anchors.IS, key=jax.random.key(0), n_samples=64)
    r2 = ju.monte_carlo_gdop(pts, ju.anchors.IS, key=jax.random.key(0), n_samples=64)
    r3 = ju.monte_carlo_gdop(pts, ju.anchors.IS, key=jax.random.key(1), n_samples=64)
    assert all(f.shape == (3, 5) for f in r1)
    np.testing.assert_array_equal(r1.gdop, r2.gdop)
    assert not np.array_equal(np.asarray(r1.gdop), np.asarray(r3.gdop))
    legacy = ju.monte_carlo_gdop(pts, ju.anchors.IS, key=jax.random.PRNGKey(0), n_samples=64)
    assert np.all(np.isfinite(np.asarray(legacy.gdop)))


def test_large_grid_is_chunked_not_materialised():
    from jaxuwb.estimation.montecarlo import chunk_points

    assert chunk_points(1000) * 1000 <= 8192
    pts = np.random.default_rng(0).uniform(-2, 2, (5000, 2)) + [0.0, 3.0]
    r = ju.monte_carlo_gdop(pts, ju.anchors.IS, key=jax.random.key(0), n_samples=200)
    assert r.gdop.shape == (5000,) and np.all(np.isfinite(np.asarray(r.gdop)))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(sigma=0.0), "sigma"),
        (dict(sigma=-1.0), "sigma"),
        (dict(sigma=float("nan")), "sigma"),
        (dict(n_samples=1), "n_samples"),
        (dict(iterations=0), "iterations"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ju.monte_carlo_gdop(np.ones((2, 2)), ju.anchors.IS, key=jax.random.key(0), **kwargs)


def test_bad_points():
    with pytest.raises(ValueError, match="points"):
        ju.monte_carlo_gdop(np.ones((2, 3)), ju.anchors.IS, key=jax.random.key(0))
    with pytest.raises(ValueError, match="NaN"):
        ju.monte_carlo_gdop(np.array([[np.nan, 0.0]]), ju.anchors.IS, key=jax.random.key(0))
