"""Tests of ``jaxuwb.sim.scenarios``."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from jaxuwb.sim import scenarios as S
from jaxuwb.sim.scenarios import SCENARIOS, scenario
from tests.helpers import FUZZ, mostly, names_one_of


@FUZZ
@given(name=st.sampled_from(SCENARIOS), distance=mostly(st.floats(0.4, 3.0)), duration=mostly(st.floats(1.0, 60.0)))
def test_scenarios_validate(name, distance, duration):
    try:
        m = scenario(name, distance, duration)
    except ValueError as e:
        names_one_of(e, "distance", "duration")
        return
    for leaf in (m.origin, m.amplitude, m.frequency, m.waypoints, m.times):
        assert np.all(np.isfinite(np.asarray(leaf)))


def path(motion, times):
    return np.asarray(jax.vmap(lambda t: S.tag_position(motion, t))(jnp.asarray(times, jnp.float32)))


@pytest.mark.parametrize("d", [0.7, 0.85, 1.0, 1.5, 2.0])
def test_static_scenarios_never_move(d):
    for name, start in [("front", (d, 0)), ("side", (0, d)), ("behind", (-d, 0))]:
        np.testing.assert_allclose(
            path(S.scenario(name, d), np.linspace(0, 30, 31)), np.broadcast_to(start, (31, 2)), atol=1e-6
        )


def test_line_goes_two_metres_out_at_constant_speed():
    p = path(S.scenario("line", 0.85), np.linspace(0, 30, 61))
    np.testing.assert_allclose(p[0], (0.85, 0), atol=1e-6)
    np.testing.assert_allclose(p[-1], (2.85, 0), atol=1e-5)
    np.testing.assert_allclose(np.diff(p[:, 0]), 2.0 / 60, atol=1e-5)
    np.testing.assert_allclose(p[:, 1], 0, atol=1e-6)


@pytest.mark.parametrize("d", [0.7, 1.5])
def test_circle_closes_counter_clockwise_at_radius(d):
    t = np.linspace(0, 30, 121)
    p = path(S.scenario("circle", d), t)
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), d, atol=1e-5)
    np.testing.assert_allclose(p[0], p[-1], atol=1e-5)
    np.testing.assert_allclose(p[30], (0, d), atol=1e-5)  # t = 7.5 s: a quarter turn, counter-clockwise


def test_square_corners_in_order():
    p = path(S.scenario("square", 1.0), [0, 7.5, 15, 22.5, 30, 3.75])
    np.testing.assert_allclose(p[:5], [(1, 0), (2, 0), (2, 1), (1, 1), (1, 0)], atol=1e-5)
    np.testing.assert_allclose(p[5], (1.5, 0), atol=1e-5)


def test_paths_hold_after_the_episode():
    for name in S.SCENARIOS:
        m = S.scenario(name, 1.0)
        if name != "circle":
            np.testing.assert_allclose(path(m, [30.0]), path(m, [40.0]), atol=1e-5)


def test_unknown_scenario_and_bad_distance():
    with pytest.raises(ValueError, match="front, side, behind, line, circle, square"):
        S.scenario("spiral", 1.0)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="distance"):
            S.scenario("front", bad)
    with pytest.raises(ValueError):
        S.Scenario("spiral")


def test_training_motion_parameter_ranges_and_continuity():
    cfg = S.TrainingMotion()
    m = jax.vmap(cfg.sample)(jax.random.split(jax.random.PRNGKey(0), 4000))
    r = np.linalg.norm(np.asarray(m.origin), axis=1)
    assert r.min() >= 0.6 - 1e-6 and r.max() <= 1.0 + 1e-6
    bearing = np.arctan2(np.asarray(m.origin)[:, 1], np.asarray(m.origin)[:, 0])
    assert np.histogram(bearing, 8, (-np.pi, np.pi))[0].min() > 400  # uniform bearing
    for field, (lo, hi) in [("amplitude", cfg.amplitude), ("frequency", cfg.frequency), ("phase", (0, 2 * np.pi))]:
        v = np.asarray(getattr(m, field))
        assert v.min() >= lo - 1e-6 and v.max() <= hi + 1e-6 and v.max() - v.min() > 0.9 * (hi - lo), field
    # still for 10 s, then continuous at t' = 0 (no jump), then moving
    one = jax.tree.map(lambda x: x[0], m)
    p = path(one, [0.0, 5.0, 9.999, 10.0, 10.001, 20.0])
    np.testing.assert_allclose(p[:4], np.broadcast_to(np.asarray(one.origin), (4, 2)), atol=1e-5)
    assert np.linalg.norm(p[4] - p[3]) < 1e-3
    assert np.linalg.norm(p[5] - p[3]) > 1e-2


def test_bad_training_motion():
    with pytest.raises(ValueError):
        S.TrainingMotion(spawn=(1.0, 0.5))
    with pytest.raises(ValueError):
        S.TrainingMotion(still=-1.0)


def test_custom_motion_is_the_scenario_formula():
    import jax.numpy as jnp

    from jaxuwb.sim.scenarios import custom, scenario, tag_position

    # the line scenario, rebuilt through the public constructor
    line = custom((0.85, 0.0), waypoints=[(0, 0), (2.0, 0)], times=[0.0, 30.0])
    ref = scenario("line", 0.85)
    for t in (0.0, 7.5, 30.0, 40.0):
        np.testing.assert_allclose(tag_position(line, jnp.float32(t)), tag_position(ref, jnp.float32(t)), atol=1e-6)
    wave = custom((1.0, 0.0), amplitude=(0.5, 0.2), frequency=(0.1, 0.2), phase=(0.3, 0.0), still=2.0)
    t = 5.0
    expect = np.array([1.0, 0.0]) + np.array([0.5, 0.2]) * (
        np.sin(2 * np.pi * np.array([0.1, 0.2]) * (t - 2.0) + np.array([0.3, 0.0])) - np.sin([0.3, 0.0])
    )
    np.testing.assert_allclose(tag_position(wave, jnp.float32(t)), expect, atol=1e-5)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(origin=(0.0,)),
        dict(origin=(np.nan, 0.0)),
        dict(origin=(1.0, 0.0), frequency=(-0.1, 0.0)),
        dict(origin=(1.0, 0.0), waypoints=[(0, 0), (1, 0)]),
        dict(origin=(1.0, 0.0), waypoints=[(0, 0), (1, 0)], times=[1.0, 1.0]),
        dict(origin=(1.0, 0.0), waypoints=[(0, 0)] * 9, times=list(range(9))),
        dict(origin=(1.0, 0.0), still=-1.0),
        dict(origin=(1.0, 0.0), duration=0.0),
        dict(origin=None),
    ],
)
def test_custom_motion_rejects_bad_input(kwargs):
    from jaxuwb.sim.scenarios import custom

    with pytest.raises(ValueError):
        custom(**kwargs)
