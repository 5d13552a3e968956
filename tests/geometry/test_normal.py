"""``jaxuwb.geometry.normal``: HᵀH of range-only positioning against a numpy reference, both namespaces."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import jaxuwb as ju
from jaxuwb.geometry.normal import AT_ANCHOR_M2, normal_matrix

A = np.asarray(ju.anchors.SQ, np.float64)


def _reference(p: np.ndarray) -> np.ndarray:
    """HᵀH with H's rows the unit vectors anchor → tag."""
    h = (p - A) / np.linalg.norm(p - A, axis=-1, keepdims=True)
    return h.T @ h


@given(x=st.floats(-3.0, 3.0), y=st.floats(-3.0, 3.0))
def test_matches_the_matrix_product_in_numpy_and_jax(x, y):
    if np.min(np.linalg.norm(np.array([x, y]) - A, axis=-1)) < 1e-3:
        return  # at an anchor the unit vector is undefined: the clamp's business, tested below
    ref = _reference(np.array([x, y]))
    for xp, rtol in ((np, 1e-12), (jnp, 2e-4)):
        a = A if xp is np else jnp.asarray(A, jnp.float32)
        m = normal_matrix(xp.asarray(x), xp.asarray(y), a, xp=xp)
        got = np.array([[float(m.sxx), float(m.sxy)], [float(m.sxy), float(m.syy)]])
        np.testing.assert_allclose(got, ref, rtol=rtol, atol=rtol)
        np.testing.assert_allclose(np.asarray(m.dist, np.float64), np.linalg.norm([x, y] - A, axis=-1), rtol=rtol)
        assert not bool(m.at_anchor)


def test_at_an_anchor_it_is_finite_and_flagged():
    m = normal_matrix(np.array([A[0, 0], 1.0]), np.array([A[0, 1], 1.0]), A)
    assert m.at_anchor.tolist() == [True, False]
    assert np.all(np.isfinite(m.sxx)) and float(m.dist[0][0]) == np.sqrt(AT_ANCHOR_M2)
    np.testing.assert_allclose(m.sxx + m.syy, [A.shape[0] - 1, A.shape[0]], atol=1e-9)  # trace = N unit vectors
