"""Tests of ``jaxuwb.geometry.gdop``."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, reject
from hypothesis import strategies as st

import jaxuwb as ju
from tests.helpers import FUZZ, any_float, gdop_numpy, mostly, names_one_of


def _finite_or_inf(x):
    """GDOP/loss are +inf at an anchor (documented), never NaN."""
    a = np.asarray(x)
    return not np.any(np.isnan(a))


@FUZZ
@given(x=mostly(st.floats(-4.0, 4.0), any_float), y=mostly(st.floats(-4.0, 4.0), any_float))
def test_gdop_and_loss_never_nan(x, y):
    for fn in (ju.gdop, ju.loss):
        try:
            out = fn([x, y], ju.anchors.IS)
        except ValueError as e:
            names_one_of(e, "p ")
            continue
        assert _finite_or_inf(out)


coord = st.floats(-4.0, 4.0, allow_nan=False)


@pytest.mark.parametrize("name", sorted(ju.anchors.LAYOUTS))
def test_matches_numpy_reference(name):
    a = ju.anchors.LAYOUTS[name]
    rng = np.random.default_rng(0)
    r = rng.uniform(0.3, 3.0, 2000)
    th = rng.uniform(-np.pi, np.pi, 2000)
    p = np.stack([r * np.cos(th), r * np.sin(th)], -1)
    np.testing.assert_allclose(ju.gdop(p, a), gdop_numpy(p, a), rtol=2e-4)


@given(coord, coord)
def test_lower_bound_three_anchors(x, y):
    for a in (ju.anchors.IS, ju.anchors.EQ, ju.anchors.RT):
        g = float(ju.gdop([x, y], a))
        assert g >= 2 / np.sqrt(3) * (1 - 1e-5)
        assert not np.isnan(g)


@given(
    st.lists(st.tuples(st.floats(0.05, 2.0), st.floats(0.3, 1.5)), min_size=3, max_size=6),
    st.floats(0.0, 2 * np.pi),
    coord,
    coord,
)
def test_lower_bound_any_layout(polar, turn, x, y):
    """Layouts drawn valid by construction (radii 0.05–2 m, bearings at least 0.3 rad apart), so
    every example reaches the bound; invalid layouts are test_anchors' business."""
    bearings = turn + np.cumsum([gap for _, gap in polar]) * (2 * np.pi - 0.3) / max(
        sum(g for _, g in polar), 2 * np.pi
    )
    try:  # a near-collinear draw within the layout check's tolerance is rare here (not 57 % of draws)
        a = ju.anchors.layout([(r * np.cos(t), r * np.sin(t)) for (r, _), t in zip(polar, bearings)])
    except ValueError:
        reject()
    g = float(ju.gdop([x, y], a))
    assert not np.isnan(g)
    assert g >= 2 / np.sqrt(len(a)) * (1 - 1e-4)


def test_eq_centre_attains_lower_bound():
    np.testing.assert_allclose(ju.gdop([0.0, 0.0], ju.anchors.EQ), 2 / np.sqrt(3), rtol=1e-5)


def test_inf_at_anchors_never_nan():
    g = np.asarray(ju.gdop(ju.anchors.IS, ju.anchors.IS))
    assert np.all(np.isposinf(g))


@given(coord, coord)
def test_gradient_finite_away_from_anchors(x, y):
    p = jnp.array([x, y], jnp.float32)
    if np.min(np.linalg.norm(np.asarray(p) - ju.anchors.IS, axis=1)) < 1e-2:
        return
    grad = jax.grad(lambda q: ju.gdop(q, ju.anchors.IS))(p)
    assert np.all(np.isfinite(np.asarray(grad)))


def test_broadcasts_jits_and_vmaps():
    p = np.zeros((4, 5, 2)) + [0.8, 0.1]
    assert ju.gdop(p, ju.anchors.IS).shape == (4, 5)
    f = jax.jit(jax.vmap(lambda q, a: ju.gdop(q, a), in_axes=(0, None)))
    np.testing.assert_allclose(
        f(p.reshape(20, 2), jnp.asarray(ju.anchors.IS)), ju.gdop(p, ju.anchors.IS).reshape(20), rtol=1e-6
    )


def test_bad_shapes():
    with pytest.raises(ValueError, match=r"\(\.\.\., 2\)"):
        ju.gdop(np.zeros((3, 3)), ju.anchors.IS)
    with pytest.raises(ValueError, match="NaN"):
        ju.gdop([np.nan, 0.0], ju.anchors.IS)


def test_float32_overflowing_positions_are_rejected():
    import jaxuwb as ju

    with pytest.raises(ValueError, match="float32"):
        ju.gdop([1e40, 0.0], ju.anchors.IS)
    assert np.isfinite(float(ju.gdop([1e5, 0.0], ju.anchors.IS)))
    with pytest.raises(ValueError, match="float32"):
        ju.nlls(np.array([1e40, 1.0, 1.0]), ju.anchors.IS)
