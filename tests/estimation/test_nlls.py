"""Tests of ``jaxuwb.estimation.nlls``."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import jaxuwb as ju
from tests.helpers import FUZZ, any_float, linear_init_numpy, mostly, names_one_of, noisy_problem, scipy_nlls


@FUZZ
@given(r=st.lists(mostly(st.floats(0.0, 5.0), any_float), min_size=3, max_size=3))
def test_nlls_clear_error_or_finite(r):
    try:
        res = ju.nlls(np.array(r, dtype=np.float64), ju.anchors.IS)
    except ValueError as e:
        names_one_of(e, "ranges")
        return
    assert np.all(np.isfinite(np.asarray(res.position)))


@pytest.mark.slow
@pytest.mark.parametrize("name, seed", [("IS", 11), ("EQ", 12), ("SQ", 14)])
def test_agrees_with_scipy_least_squares(name, seed):
    a = ju.anchors.LAYOUTS[name]
    _, d = noisy_problem(a, 1500, seed=seed)  # fixed seeds: hash() changes with PYTHONHASHSEED
    ref, ok = scipy_nlls(d, a, linear_init_numpy(d, a))
    res = ju.nlls(d, a)
    err = np.linalg.norm(np.asarray(res.position) - ref, axis=1)
    conv = np.asarray(res.converged)
    assert np.all(err[ok & conv] <= 1e-4)
    assert (ok & conv).mean() > 0.995  # it converges wherever scipy does, bar a handful far out
    assert np.all(np.isfinite(np.asarray(res.position)))


@given(st.floats(0.4, 3.0), st.floats(-np.pi, np.pi))
def test_noise_free_recovers_position(r, th):
    p = np.array([r * np.cos(th), r * np.sin(th)])
    d = np.linalg.norm(p - ju.anchors.IS, axis=-1)
    res = ju.nlls(d, ju.anchors.IS)
    np.testing.assert_allclose(res.position, p, atol=1e-4)
    assert bool(res.converged)


def test_initialisation_matches_numpy():
    from jaxuwb.estimation.trilateration import linear_init_weights

    _, d = noisy_problem(ju.anchors.SQ, 50, seed=3)
    w, c = linear_init_weights(jnp.asarray(ju.anchors.SQ), jnp)
    np.testing.assert_allclose(np.asarray(c) + (d**2) @ np.asarray(w).T, linear_init_numpy(d, ju.anchors.SQ), atol=1e-4)


def test_batched_shapes_and_vmap():
    _, d = noisy_problem(ju.anchors.IS, 24, seed=4)
    res = ju.nlls(d.reshape(2, 3, 4, 3), ju.anchors.IS)
    assert res.position.shape == (2, 3, 4, 2) and res.converged.shape == (2, 3, 4)
    v = jax.jit(jax.vmap(lambda r: ju.nlls(r, ju.anchors.IS).position))(jnp.asarray(d))
    np.testing.assert_allclose(v, np.asarray(res.position).reshape(24, 2), atol=1e-5)


@pytest.mark.parametrize(
    "bad, match", [([1.0, -0.1, 1.0], ">= 0"), ([1.0, np.nan, 1.0], "NaN"), ([1.0, np.inf, 1.0], "NaN or inf")]
)
def test_invalid_ranges_raise(bad, match):
    with pytest.raises(ValueError, match=match):
        ju.nlls(bad, ju.anchors.IS)


def test_wrong_shape_raises():
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        ju.nlls(np.ones((5, 4)), ju.anchors.IS)
    with pytest.raises(ValueError, match="iterations"):
        ju.nlls(np.ones(3), ju.anchors.IS, iterations=0)


def test_invalid_ranges_inside_jit_are_flagged_not_nan():
    bad = jnp.array([[1.0, jnp.nan, 1.0], [1.0, -1.0, 1.0], [jnp.inf, 1.0, 1.0], [1e9, 1.0, 1.0], [-jnp.inf, 0.0, 0.0]])
    good = jnp.array([[0.9, 0.9, 1.1]])
    res = jax.jit(lambda r: ju.nlls(r, ju.anchors.IS))(jnp.concatenate([bad, good]))
    assert np.all(np.isfinite(np.asarray(res.position)))
    assert not np.any(np.asarray(res.converged[:5]))
    assert bool(res.converged[5])


def test_traced_collinear_anchors_are_not_converged():
    import jaxuwb as ju

    collinear = jnp.array([[0.0, 0.0], [0.2, 0.0], [0.4, 0.0]])
    ranges = jnp.array([[1.0, 0.9, 0.85]])
    res = jax.jit(lambda r, a: ju.nlls(r, a))(ranges, collinear)
    assert not bool(res.converged[0]) and bool(np.all(np.isfinite(np.asarray(res.position))))
    dup = jnp.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.3]])
    assert not bool(jax.jit(lambda r, a: ju.nlls(r, a))(ranges, dup).converged[0])
    good = jax.jit(lambda r, a: ju.nlls(r, a))(
        jnp.asarray(np.linalg.norm(np.array([0.8, 0.1]) - ju.anchors.IS, axis=1))[None],
        jnp.asarray(ju.anchors.IS, jnp.float32),
    )
    assert bool(good.converged[0])
    np.testing.assert_allclose(np.asarray(good.position[0]), [0.8, 0.1], atol=1e-4)
