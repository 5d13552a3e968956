"""Tests of ``jaxuwb.geometry.anchors``."""

from __future__ import annotations

import numpy as np
import pytest

import jaxuwb as ju


def test_is_layout_matches_spec():
    np.testing.assert_allclose(ju.anchors.IS, [(0.14, 0.175), (0.14, -0.175), (-0.14, 0.0)])


def test_eq_layout_is_equilateral_centred_vertex_backwards():
    a = ju.anchors.EQ
    sides = [np.linalg.norm(a[i] - a[j]) for i, j in [(0, 1), (1, 2), (0, 2)]]
    np.testing.assert_allclose(sides, 0.35, atol=1e-12)
    np.testing.assert_allclose(a.mean(0), 0.0, atol=1e-12)
    assert a[2, 0] < 0 and a[2, 1] == 0.0


def test_named_layouts_are_valid_and_read_only():
    for name, a in ju.anchors.LAYOUTS.items():
        assert a.shape[1] == 2 and a.shape[0] >= 3, name
        with pytest.raises(ValueError):
            a[0, 0] = 1.0
        assert ju.anchors.get(name) is a


@pytest.mark.parametrize(
    "points, match",
    [
        ([(0, 0), (1, 0), (2, 0)], "collinear"),
        ([(0, 0), (1, 1), (2, 2), (3, 3)], "collinear"),
        ([(0, 0), (0, 0), (1, 1)], "duplicate"),
        ([(0, 0), (1, 0)], "at least 3"),
        ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], "shape"),
        ([(0, 0), (1, np.nan), (0, 1)], "finite"),
    ],
)
def test_bad_layouts_rejected(points, match):
    with pytest.raises(ValueError, match=match):
        ju.anchors.layout(points)


def test_unknown_layout_name_lists_valid_ones():
    with pytest.raises(ValueError, match="IS"):
        ju.anchors.get("XX")


def test_bad_layout_rejected_by_functions():
    with pytest.raises(ValueError, match="collinear"):
        ju.gdop([1.0, 1.0], [(0, 0), (1, 0), (2, 0)])
    with pytest.raises(ValueError, match="shape"):
        ju.nlls([1.0, 1.0], [(0, 0), (1, 0)])


def test_anchors_a_nanometre_apart_and_a_nanometre_mount_are_refused():
    """A layout, or a robot file, whose anchors lie 1 nm apart has no geometry: refused, not loaded."""
    from jaxuwb.geometry import layout_design

    with pytest.raises(ValueError, match="closer than 1 mm"):
        ju.anchors.layout(1e-9 * np.asarray(ju.anchors.IS) / 0.3)
    with pytest.raises(ValueError, match="closer than 1 mm"):
        ju.anchors.layout([(0.1, 0.0), (0.1, 0.0005), (-0.1, 0.1)])
    ju.anchors.layout([(0.1, 0.0), (0.1, 0.001), (-0.1, 0.1)])  # 1 mm is allowed
    with pytest.raises(ValueError, match="Mount"):
        layout_design.Mount(footprint=(1e-9, 1e-9))
