"""``jaxuwb.sensing.proximity``: the ring's geometry against brute-force ray casting, its faults'
rates, numpy against JAX, and its config's checks."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.special import erfinv

from jaxuwb.sensing import proximity
from jaxuwb.sensing.proximity import ProximityRing

RING = ProximityRing(sigma=0.0, miss_prob=0.0, spurious_prob=0.0)


def _cast(ring: ProximityRing, tag: np.ndarray, rays: int = 4001) -> np.ndarray:
    """The nearest hit of ``rays`` rays spread over each sensor's cone on the TagBot's disk (inf: none)."""
    out = np.full(ring.n, np.inf)
    for i, (x, y, h) in enumerate(ring.mounts()):
        a = h + np.linspace(-ring.fov / 2, ring.fov / 2, rays)
        e = np.stack([np.cos(a), np.sin(a)], -1)
        c = tag - np.array([x, y])
        b = e @ c  # ray · centre
        disc = b * b - (c @ c - ring.tag_radius**2)
        t = np.where(disc >= 0, b - np.sqrt(np.maximum(disc, 0)), np.inf)
        t = np.where(t >= 0, t, np.where(disc >= 0, 0.0, np.inf))  # a sensor inside the disk touches it
        out[i] = t.min()
    return out


@given(r=st.floats(0.15, 2.5), th=st.floats(-math.pi, math.pi))
def test_the_return_is_the_nearest_point_of_the_tagbot_in_each_cone(r, th):
    tag = np.array([r * math.cos(th), r * math.sin(th)])
    d, seen = proximity.surface_distance(RING, tag)
    ref = _cast(RING, tag)
    ok = (ref >= RING.min_range) & (ref <= RING.max_range)
    np.testing.assert_array_equal(seen, ok)
    np.testing.assert_allclose(d[ok], ref[ok], atol=1e-4)
    assert np.all(d[~seen] == RING.max_range)


def test_a_tagbot_straight_ahead_reads_its_near_side():
    d, seen = proximity.surface_distance(RING, np.array([1.0, 0.0]))
    assert seen[0] and math.isclose(d[0], 1.0 - RING.mount_radius - RING.tag_radius, abs_tol=1e-12)
    assert not seen[RING.n // 2]  # the rear sensor faces away


def test_without_faults_a_reading_is_the_geometry():
    tag = np.array([0.5, 0.2])
    u = np.random.default_rng(0).uniform(size=(RING.n, proximity.DRAWS))
    reading = proximity.read(RING, tag, u)
    d, seen = proximity.surface_distance(RING, tag)
    np.testing.assert_array_equal(reading.ranges, d)
    np.testing.assert_array_equal(reading.hit, seen)
    assert reading.valid.all()


def test_each_fault_happens_at_its_rate():
    ring = ProximityRing(sigma=0.02, miss_prob=0.2, spurious_prob=0.05, dropout_prob=0.1)
    u = np.random.default_rng(1).uniform(size=(40_000, ring.n, proximity.DRAWS))
    ahead = proximity.read(ring, np.array([1.0, 0.0]), u)
    assert abs(ahead.hit[:, 0].mean() - (1 - 0.2 * 0.95)) < 0.01  # missed only if no ghost either
    assert abs(ahead.valid.mean() - 0.9) < 0.01
    clean = ahead.hit[:, 0] & (u[:, 0, 2] >= 0.05)
    err = ahead.ranges[clean, 0] - (1.0 - ring.mount_radius - ring.tag_radius)
    assert abs(err.std() - 0.02) < 0.001 and abs(err.mean()) < 0.001
    behind = ahead.hit[:, ring.n // 2]  # nothing in view: only ghosts
    assert abs(behind.mean() - 0.05) < 0.005
    ghosts = ahead.ranges[behind, ring.n // 2]
    assert ghosts.min() >= ring.min_range and ghosts.max() <= ring.max_range and abs(ghosts.mean() - 1.01) < 0.05


def test_numpy_and_jax_read_alike():
    ring = ProximityRing(sigma=0.02, miss_prob=0.1, spurious_prob=0.05)
    rng = np.random.default_rng(2)
    tags = rng.uniform(-1.5, 1.5, (256, 2))
    u = rng.uniform(size=(256, ring.n, proximity.DRAWS))
    a = proximity.read(ring, tags, u)
    b = proximity.read(ring, jnp.asarray(tags, jnp.float32), jnp.asarray(u, jnp.float32), xp=jnp)
    np.testing.assert_allclose(np.asarray(b.ranges), a.ranges, atol=2e-4)
    assert (np.asarray(b.hit) == a.hit).mean() > 0.999
    x = np.linspace(-0.999, 0.999, 2001)
    np.testing.assert_allclose(proximity._erfinv(x, np), erfinv(x), rtol=1e-6, atol=1e-6)


def test_explicit_poses_and_bad_configs():
    ring = ProximityRing(poses=((0.14, 0.0, 0.0), (-0.14, 0.0, math.pi)))
    assert ring.n == 2 and ring.mounts().shape == (2, 3)
    for fields, says in [
        (dict(n=0), "ProximityRing.n"),
        (dict(fov=0.0), "ProximityRing.fov"),
        (dict(min_range=2.0, max_range=1.0), "min_range"),
        (dict(miss_prob=1.5), "miss_prob"),
        (dict(poses=((0.0, 0.0),)), r"poses\[0\]"),
        (dict(tag_radius=float("nan")), "tag_radius"),
        (dict(dead=(8,)), r"ProximityRing.dead\[\]"),
        (dict(dead="front"), "list of sensor indices"),
        (dict(latency_steps=-1), "latency_steps"),
    ]:
        with pytest.raises(ValueError, match=says):
            ProximityRing(**fields)


def test_a_dead_sensor_never_gives_a_reading():
    ring = ProximityRing(dead=(2, 0, 2), miss_prob=0.0, spurious_prob=0.0)
    assert ring.dead == (0, 2)
    u = np.random.default_rng(0).uniform(size=(100, ring.n, proximity.DRAWS))
    valid = np.asarray(proximity.read(ring, np.array([0.5, 0.0]), u).valid)
    assert not valid[:, [0, 2]].any() and valid[:, [1, 3, 4, 5, 6, 7]].all()
