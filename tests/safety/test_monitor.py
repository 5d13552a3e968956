"""``jaxuwb.safety.monitor``: the collision monitor's zones, its timeout, numpy against JAX, and the
property that it never lets through a faster command than it was given."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from jaxuwb.safety import monitor
from jaxuwb.safety.monitor import ZONES, CollisionMonitor
from jaxuwb.sensing.proximity import ProximityReading, ProximityRing
from tests.helpers import FUZZ, any_float, mostly

RING = ProximityRing()
MOUNTS = RING.mounts()
D_M, V_MAX = 0.35, 0.5
MON = CollisionMonitor()


def _state(ahead: float | None) -> monitor.MonitorState:
    """The ring after one reading that sees a return ``ahead`` m in front of the front sensor (None: nothing)."""
    ranges = np.full(RING.n, RING.max_range)
    hit = np.zeros(RING.n, bool)
    if ahead is not None:
        ranges[0], hit[0] = ahead, True
    return monitor.observe(monitor.start(RING.n), ProximityReading(ranges, hit, np.ones(RING.n, bool)))


def _limit(state, v, w, xp=np):
    out, zone = monitor.limit(MON, state, MOUNTS, xp.asarray([v, w]), D_M, V_MAX, xp=xp)
    return np.asarray(out), ZONES[int(zone)]


def test_the_zones_from_far_to_near():
    gap = lambda g: g + D_M - RING.mount_radius  # noqa: E731 — a return g m beyond the collision disk
    assert _limit(_state(None), 0.5, 1.0) == (pytest.approx([0.5, 1.0]), "none")
    out, zone = _limit(_state(gap(1.5)), 0.5, 0.0)
    assert zone == "none" and out[0] == 0.5  # beyond the approach horizon's reach
    out, zone = _limit(_state(gap(0.5)), 0.5, 0.0)
    assert zone == "approach" and 0 < out[0] < 0.5
    out, zone = _limit(_state(gap(0.2)), 0.5, 0.0)
    assert zone in ("approach", "slowdown") and out[0] <= MON.slowdown_ratio * V_MAX + 1e-12
    # the stop zone: nothing towards the return; turning in place and backing away pass
    assert _limit(_state(gap(0.02)), 0.5, 1.0) == (pytest.approx([0.0, 1.0]), "stop")
    assert _limit(_state(gap(0.02)), -0.3, 0.0) == (pytest.approx([-0.3, 0.0]), "stop")
    back = dataclasses.replace(MON, retreat=0.8)  # and with a retreat the robot backs off on its own
    out, zone = monitor.limit(back, _state(gap(0.02)), MOUNTS, np.asarray([0.5, 1.0]), D_M, V_MAX)
    assert zone == 3 and out == pytest.approx([-0.8 * V_MAX, 1.0])


def test_backing_away_or_turning_in_place_is_let_through():
    near = _state(0.10 + D_M - RING.mount_radius)  # 10 cm beyond the disk, ahead: slowdown, no stop
    out, zone = _limit(near, -0.5, 0.0)  # backing away from a return is not slowed
    assert out[0] == pytest.approx(-0.5) and zone == "none"
    out, zone = _limit(near, 0.5, 0.0)  # driving at it is
    assert out[0] <= MON.slowdown_ratio * V_MAX + 1e-12 and zone in ("approach", "slowdown")
    out, _ = _limit(near, 0.0, 1.5)
    assert out == pytest.approx([0.0, 1.5])


def test_a_quiet_ring_stops_the_robot_and_a_dead_sensor_does_not():
    state = _state(None)
    lost = ProximityReading(np.full(RING.n, RING.max_range), np.zeros(RING.n, bool), np.zeros(RING.n, bool))
    for _ in range(MON.timeout_steps - 1):
        state = monitor.observe(state, lost)
    assert _limit(state, 0.5, 0.0)[1] == "none"
    assert _limit(monitor.observe(state, lost), 0.5, 0.0) == (pytest.approx([0.0, 0.0]), "timeout")
    one_dead = ProximityReading(lost.ranges, lost.hit, np.arange(RING.n) > 0)
    for _ in range(2 * MON.timeout_steps):
        state = monitor.observe(state, one_dead)
    assert _limit(state, 0.5, 0.0)[1] == "none"
    assert _limit(monitor.start(RING.n), 0.5, 0.0)[1] == "timeout"  # nothing read yet: no motion


def test_numpy_and_jax_agree():
    rng = np.random.default_rng(0)
    for _ in range(20):
        reading = ProximityReading(
            rng.uniform(0.02, 2.0, RING.n), rng.uniform(size=RING.n) < 0.3, rng.uniform(size=RING.n) < 0.9
        )
        state = monitor.observe(_state(None), reading)
        cmd = rng.uniform([-0.5, -2.0], [0.5, 2.0])
        a, za = monitor.limit(MON, state, MOUNTS, cmd, D_M, V_MAX)
        js = monitor.MonitorState(*(jnp.asarray(x) for x in state))
        b, zb = monitor.limit(
            MON, js, jnp.asarray(MOUNTS, jnp.float32), jnp.asarray(cmd, jnp.float32), D_M, V_MAX, xp=jnp
        )
        np.testing.assert_allclose(np.asarray(b), a, atol=1e-5)
        assert int(za) == int(zb)
        # the numbers as traced params (the simulator's, so a tuning grid shares one program) act alike
        c, zc = monitor.limit(
            MON.numbers(jnp), js, jnp.asarray(MOUNTS, jnp.float32), jnp.asarray(cmd, jnp.float32), D_M, V_MAX, xp=jnp
        )
        np.testing.assert_allclose(np.asarray(c), a, atol=1e-5)
        assert int(zc) == int(za)


@FUZZ
@given(
    ranges=st.lists(mostly(st.floats(0.0, 2.5), any_float), min_size=RING.n, max_size=RING.n),
    hit=st.lists(st.booleans(), min_size=RING.n, max_size=RING.n),
    v=mostly(st.floats(-0.5, 0.5), any_float),
    w=mostly(st.floats(-2.0, 2.0), any_float),
)
def test_never_faster_and_never_reversed(ranges, hit, v, w):
    """Whatever the ring reads and whatever the command: a finite command no faster than the one given,
    in the same direction, and (0, 0) for a non-finite one."""
    r = np.asarray([float(x) if isinstance(x, (int, float, np.floating)) else np.nan for x in ranges])
    state = monitor.observe(_state(None), ProximityReading(r, np.asarray(hit), np.ones(RING.n, bool)))
    vv, ww = (float(x) if isinstance(x, (int, float, np.floating)) else np.nan for x in (v, w))
    with np.errstate(all="ignore"):
        out, zone = monitor.limit(MON, state, MOUNTS, np.array([vv, ww]), D_M, V_MAX)
    assert np.all(np.isfinite(out))
    if np.isfinite(vv) and np.isfinite(ww):
        assert abs(out[0]) <= abs(vv) + 1e-12 and abs(out[1]) <= abs(ww) + 1e-12
        assert out[0] * vv >= 0 and out[1] * ww >= 0
    else:
        assert list(out) == [0.0, 0.0] and ZONES[int(zone)] == "invalid"


def test_bad_configs_name_their_field():
    for fields, says in [
        (dict(stop=-0.1), "CollisionMonitor.stop"),
        (dict(stop=0.3, slowdown=0.1), "slowdown"),
        (dict(decel=0.0), "decel"),
        (dict(timeout_steps=0), "timeout_steps"),
        (dict(slowdown_ratio=2.0), "slowdown_ratio"),
    ]:
        with pytest.raises(ValueError, match=says):
            CollisionMonitor(**fields)
