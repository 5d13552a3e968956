"""Tests of ``jaxuwb.geometry.layout_design`` and the smooth body shadow it optimises through."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import jaxuwb as ju
from jaxuwb.geometry import layout_design as L
from jaxuwb.geometry import shadow
from jaxuwb.geometry.anchors import FOOTPRINT
from tests.helpers import FUZZ, grad_and_central_differences

SIDE = 0.35


def _sides(a):
    i, j = np.triu_indices(len(a), 1)
    return np.sort(np.linalg.norm(a[i] - a[j], axis=-1))


@pytest.mark.slow
def test_known_optimum_is_the_equilateral_triangle():
    """Anchors anywhere in a disk, the static objective (σ·GDOP over 0.7–2 m, every bearing): the
    optimiser finds the equilateral triangle inscribed in the disk, to 1 mm, from random starts."""
    mount = L.Mount(radius=SIDE / np.sqrt(3), placement="inside", min_spacing=0.0)
    region = L.ring()
    pts, w = jnp.asarray(region.points), jnp.asarray(region.weights)
    for how in L.REDUCTIONS:
        found = L.optimise(
            lambda a, how=how: L.reduce(L.gdop_error(pts, a, 0.05), w, how), mount, key=jax.random.key(3), n_starts=16
        )
        np.testing.assert_allclose(_sides(found.anchors), SIDE, atol=1e-3)
        assert (
            found.value
            <= float(L.reduce(L.gdop_error(pts, jnp.asarray(ju.anchors.EQ, jnp.float32), 0.05), w, how)) + 1e-6
        )


def test_four_anchors_in_the_box_go_to_the_corners():
    region = L.ring()
    pts, w = jnp.asarray(region.points), jnp.asarray(region.weights)
    found = L.optimise(
        lambda a: L.reduce(L.gdop_error(pts, a, 0.05), w, "mean"),
        L.Mount(),
        key=jax.random.key(0),
        n_anchors=4,
        n_starts=16,
    )
    got = found.anchors[np.lexsort(found.anchors.T)]
    want = np.asarray(ju.anchors.SQ)[np.lexsort(np.asarray(ju.anchors.SQ).T)]
    np.testing.assert_allclose(got, want, atol=1e-3)


@FUZZ
@given(
    x=st.floats(-1.0, 1.0),
    y=st.floats(-1.0, 1.0),
    placement=st.sampled_from(L.PLACEMENTS),
    disk=st.booleans(),
)
def test_projection_is_onto_the_mount_and_nearest(x, y, placement, disk):
    mount = L.Mount(radius=0.2 if disk else None, placement=placement)
    p = np.asarray(mount.project(jnp.array([[x, y]], jnp.float32)))[0]
    again = np.asarray(mount.project(jnp.asarray(p[None], jnp.float32)))[0]
    np.testing.assert_allclose(again, p, atol=1e-6)  # a projection is idempotent
    # the nearest of a dense sample of the mount is no nearer than the projection
    t = np.linspace(0, 1, 4001)
    if disk:
        th = 2 * np.pi * t
        dense = 0.2 * np.stack([np.cos(th), np.sin(th)], -1)
        if placement == "inside":
            dense = np.concatenate(
                [
                    dense,
                    np.stack(np.meshgrid(np.linspace(-0.2, 0.2, 81), np.linspace(-0.2, 0.2, 81)), -1).reshape(-1, 2),
                ]
            )
            dense = dense[np.hypot(*dense.T) <= 0.2 + 1e-9]
    else:
        hx, hy = np.asarray(FOOTPRINT) / 2
        edges = [np.stack([np.full_like(t, s * hx), hy * (2 * t - 1)], -1) for s in (-1, 1)]
        edges += [np.stack([hx * (2 * t - 1), np.full_like(t, s * hy)], -1) for s in (-1, 1)]
        dense = np.concatenate(edges)
        if placement == "inside":
            dense = np.concatenate(
                [dense, np.stack(np.meshgrid(np.linspace(-hx, hx, 57), np.linspace(-hy, hy, 71)), -1).reshape(-1, 2)]
            )
    best = np.min(np.linalg.norm(dense - [x, y], axis=-1))
    assert np.linalg.norm(p - [x, y]) <= best + 2e-3


def test_violation_and_shortfall():
    mount = L.Mount(min_spacing=0.1)
    assert mount.violation(ju.anchors.IS) < 1e-6
    assert mount.violation(ju.anchors.EQ) == pytest.approx(0.202 - 0.14, abs=1e-3)  # EQ's rear vertex is off the box
    close = np.array([[0.14, 0.175], [0.14, 0.125], [-0.14, 0.0]])
    assert mount.violation(close) == pytest.approx(0.05, abs=1e-6)
    np.testing.assert_allclose(np.asarray(mount.shortfall(jnp.asarray(close, jnp.float32))), [0.05, 0, 0], atol=1e-6)


def test_gdop_error_is_sigma_gdop_and_finite_when_collinear():
    pts = np.array([[0.85, 0.0], [0.0, 1.3], [-1.0, -1.0]], np.float32)
    got = np.asarray(L.gdop_error(jnp.asarray(pts), jnp.asarray(ju.anchors.IS, jnp.float32), 0.05))
    np.testing.assert_allclose(got, 0.05 * np.asarray(ju.gdop(pts, ju.anchors.IS)), rtol=1e-5)
    line = jnp.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]])
    assert np.all(np.isfinite(np.asarray(L.gdop_error(jnp.asarray(pts), line, 0.05))))
    g = jax.grad(lambda a: L.gdop_error(jnp.asarray(pts), a, 0.05).sum())(line)
    assert np.all(np.isfinite(np.asarray(g)))


def test_gradient_matches_finite_differences():
    region = L.hold_arc(0.6)
    pts, w = jnp.asarray(region.points), jnp.asarray(region.weights)
    f = jax.jit(lambda a: L.reduce(L.gdop_error(pts, a, 0.05), w, "worst"))
    a = jnp.asarray(ju.anchors.IS, jnp.float32) + jnp.array([[-0.01, 0.0], [0.0, 0.02], [0.03, -0.04]])
    g, fd = grad_and_central_differences(f, a)
    np.testing.assert_allclose(g, fd, rtol=0.02, atol=2e-4)


def test_regions_and_reduce():
    ring = L.ring(0.7, 2.0, 8, 48)
    assert ring.points.shape == (8 * 48, 2) and ring.weights.sum() == pytest.approx(1.0)
    r = np.hypot(*ring.points.T)
    assert r.min() == pytest.approx(0.7, abs=1e-6) and r.max() == pytest.approx(2.0, abs=1e-6)
    arc = L.hold_arc(0.6)
    assert np.all(np.abs(np.arctan2(arc.points[:, 1], arc.points[:, 0])) <= L.HOLD_HALF_ANGLE + 1e-6)
    e = jnp.asarray(np.linspace(1.0, 2.0, len(arc.weights)), jnp.float32)
    assert (
        float(L.reduce(e, jnp.asarray(arc.weights), "mean"))
        < float(L.reduce(e, jnp.asarray(arc.weights), "worst"))
        <= 2.0
    )
    with pytest.raises(ValueError, match="reduction"):
        L.reduce(e, jnp.asarray(arc.weights), "median")
    with pytest.raises(ValueError, match="ring"):
        L.ring(2.0, 1.0)


def test_grid_layouts_and_scan():
    mount = L.Mount()
    grid = L.grid_layouts(mount, 3, 0.07)
    assert len(grid) > 100
    i, j = np.triu_indices(3, 1)
    assert np.all(np.linalg.norm(grid[:, i] - grid[:, j], axis=-1) >= 0.1 - 1e-6)
    assert max(mount.violation(a) for a in grid[::17]) < 1e-6
    region = L.hold_arc(0.6)
    pts, w = jnp.asarray(region.points), jnp.asarray(region.weights)
    f = lambda a: L.reduce(L.gdop_error(pts, a, 0.05), w, "mean")  # noqa: E731
    v = L.scan(f, grid[:70], chunk=16)
    np.testing.assert_allclose(v, [float(f(jnp.asarray(a))) for a in grid[:70]], rtol=1e-5)
    with pytest.raises(ValueError, match="at most"):
        L.grid_layouts(L.Mount(placement="inside"), 4, 0.005)


def test_bad_mounts_and_settings_are_clear_errors():
    for kw, says in (
        (dict(placement="on top"), "placement"),
        (dict(footprint=(0.3, -1.0)), "footprint"),
        (dict(footprint=(0.3,)), "footprint"),
        (dict(radius=0.0), "radius"),
        (dict(min_spacing=float("nan")), "min_spacing"),
    ):
        with pytest.raises(ValueError, match=says):
            L.Mount(**kw)
    f = lambda a: jnp.sum(a)  # noqa: E731
    with pytest.raises(ValueError, match="n_anchors"):
        L.optimise(f, L.Mount(), key=jax.random.key(0), n_anchors=2)
    with pytest.raises(ValueError, match="init"):
        L.optimise(f, L.Mount(), key=jax.random.key(0), init=jnp.zeros((2, 2)))
    with pytest.raises(ValueError, match="do not fit on the mount"):  # anchors 1 m apart do not fit the box
        L.optimise(f, L.Mount(min_spacing=1.0), key=jax.random.key(0), n_starts=2, steps=2)
    with pytest.raises(ValueError, match="do not fit on the mount"):  # 4 × 0.4 m is more than the 1.26 m outline
        L.check_design(L.Mount(min_spacing=0.4), 4)
    with pytest.raises(ValueError, match="feasible"):  # 3 × 0.4 m fits the outline; two tiny steps do not reach it
        L.optimise(f, L.Mount(min_spacing=0.4), key=jax.random.key(0), n_starts=2, steps=2, learning_rate=1e-6)
    with pytest.raises(ValueError, match="objective is NaN or infinite"):  # not the spacing's fault
        L.optimise(lambda a: jnp.sum(a) * jnp.nan, L.Mount(), key=jax.random.key(0), n_starts=2, steps=2)
    for bad in ([[np.nan, 0.0], [0.0, 0.1], [0.1, 0.0]], np.zeros((3, 3))):
        with pytest.raises(ValueError, match="finite"):
            L.Mount().violation(bad)
    pts = np.array([[1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match="anchors"):
        L.gdop_error(pts, np.array([[np.nan, 0.0], [0.1, 0.0], [0.2, 0.1]]), 0.05)
    with pytest.raises(ValueError, match="sigma"):
        L.gdop_error(pts, ju.anchors.IS, -0.05)
    with pytest.raises(ValueError, match="n_anchors"):
        L.grid_layouts(L.Mount(), 2, 0.07)


@FUZZ
@given(
    a=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)),
    p=st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
)
def test_penetration_depth_agrees_with_the_hard_shadow_test(a, p):
    a, p = np.array([a]), np.array([p])
    depth = float(shadow.penetration_depth(p, a, FOOTPRINT)[0])
    hard = bool(shadow.line_of_sight_blocked(p, a, FOOTPRINT)[0])
    if abs(depth) > 1e-6:
        assert (depth > 0) == hard
    dj = float(shadow.penetration_depth(jnp.asarray(p, jnp.float32), jnp.asarray(a, jnp.float32), FOOTPRINT, xp=jnp)[0])
    assert dj == pytest.approx(depth, abs=1e-5)


@pytest.mark.slow
def test_shadow_weight_tends_to_the_hard_test_and_has_a_gradient():
    rng = np.random.default_rng(0)
    a, p = rng.uniform(-0.3, 0.3, (4000, 1, 2)), rng.uniform(-1.5, 1.5, (4000, 1, 2))
    hard = shadow.line_of_sight_blocked(p, a, FOOTPRINT)
    depth = shadow.penetration_depth(p, a, FOOTPRINT)
    clear = np.abs(depth) > 0.02  # four widths from the body's edge
    soft = shadow.shadow_weight(p, a, FOOTPRINT)
    np.testing.assert_allclose(soft[clear], hard[clear].astype(float), atol=0.02)
    g = jax.grad(lambda a: shadow.shadow_weight(jnp.array([[0.6, 0.0]]), a, FOOTPRINT, xp=jnp).sum())(
        jnp.array([[0.14, 0.175], [0.14, -0.175], [-0.14, 0.14]])
    )
    assert np.all(np.isfinite(np.asarray(g))) and np.abs(np.asarray(g)).max() > 0
