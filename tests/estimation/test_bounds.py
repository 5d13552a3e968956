"""Tests of ``jaxuwb.estimation.bounds``: every entry point of the tracking filter — ``runner.run``, the
robot's ``TagTracker``, ``Tracker``, ``Sensing`` and the onboard filter's ``tracking.step`` — takes
the same physical bounds: a range no radio reports counts as lost, odometry and periods beyond a
robot's are a ``ValueError``, and a tuning never overflows the float32 that runs it."""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import jaxuwb as ju
from jaxuwb.deploy import inference
from jaxuwb.estimation import bounds, estimators, layout_objectives, tracking
from jaxuwb.estimation.tracking import Tracker, runner
from tests.helpers import FUZZ, any_float, mostly, names_one_of

ANCHORS = np.asarray(ju.anchors.IS, np.float64)
#: no restart rule: a lost range then changes nothing but its own update
NO_RESETS = Tracker(motion="imm", process_sigma=0.03, maneuver_sigma=0.3, range_sigma=0.08, gate=6.635)
#: a tag 0.8 m ahead, 0.1 m left, with the ranges it gives; T = 6 steps, one track
TAG = np.array([0.8, 0.1])
TRUE = np.linalg.norm(TAG - ANCHORS, axis=-1)
T = 6


def _track(ranges=None, valid=None, command=None, t_s=0.1) -> estimators.Track:
    ranges = np.tile(TRUE, (1, T, 1)) if ranges is None else ranges
    valid = np.ones(ranges.shape, bool) if valid is None else valid
    command = np.zeros(ranges.shape[:-1] + (2,)) if command is None else command
    return estimators.Track(ranges, valid, command, np.full(ranges.shape[:-2], t_s) if np.ndim(t_s) == 0 else t_s)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, -0.5, 1e6, 1e30])
def test_a_range_no_radio_reports_counts_as_lost_in_every_filter(bad):
    """Flagged valid or not, a NaN, ±inf, negative or beyond-1-km range is skipped: the JAX run and
    the numpy tracker both equal the run where that range is flagged lost."""
    z = np.tile(TRUE, (1, T, 1))
    z[0, 3, 1] = bad
    run = runner.run(_track(z), ANCHORS, NO_RESETS)
    lost = np.ones(z.shape, bool)
    lost[0, 3, 1] = False
    ref = runner.run(_track(np.where(lost, z, 0.0), lost), ANCHORS, NO_RESETS)
    assert np.all(np.isfinite(np.asarray(run.mean))) and np.all(np.isfinite(np.asarray(run.cov)))
    np.testing.assert_array_equal(np.asarray(run.mean), np.asarray(ref.mean))
    assert int(run.used[0, 3]) == 2
    robot = inference.TagTracker(ANCHORS, NO_RESETS)
    for k in range(T):
        p, cov = robot.step(z[0, k])
        assert np.all(np.isfinite(p)) and np.all(np.isfinite(cov))
    np.testing.assert_allclose(p, np.asarray(run.mean[0, -1, :2]), atol=1e-4)


def test_a_lost_range_blocks_the_restart_until_a_usable_reading():
    """The restart rule restarts from a reading's own fix: never from one that lacks a range."""
    tuned = tracking.TUNED["realistic"]  # restarts after 5 rejected readings
    z = np.tile(TRUE, (1, 12, 1))
    z[0, 1:, :] = np.linalg.norm(np.array([2.0, -1.0]) - ANCHORS, axis=-1)  # the tag jumps: readings gated
    z[0, 5:8, 0] = np.nan  # the fifth rejected reading and two more lack a range
    run = runner.run(_track(z), ANCHORS, tuned)
    reset = np.asarray(run.reset[0])
    assert np.all(np.isfinite(np.asarray(run.mean)))
    assert not reset[:8].any() and reset[8:].any()  # restarted at the first full reading after


@pytest.mark.slow
def test_the_onboard_filter_step_skips_a_bad_range():
    """``tracking.step`` under jax.numpy (the simulator's onboard filter) skips it too."""
    config = tracking.TUNED["realistic"]
    params = config.params()
    a = jnp.asarray(ANCHORS, jnp.float32)
    state = tracking.begin(jnp.asarray(TRUE, jnp.float32), a, params, **config.shape, xp=jnp)
    static = dict(sequential=False, resets=True, footprint=None, xp=jnp, loop=runner.fori)
    step = jax.jit(lambda z, valid: tracking.step(state, z, valid, jnp.zeros(2), 0.1, a, params, **static)[1])
    z = jnp.asarray([TRUE[0], np.nan, 1e9], jnp.float32)
    out = step(z, jnp.ones(3, bool))
    ref = step(z.at[1:].set(0.0), jnp.array([True, False, False]))
    np.testing.assert_array_equal(np.asarray(out.mean), np.asarray(ref.mean))
    assert np.all(np.isfinite(np.asarray(out.cov))) and int(out.used) == 1


@pytest.mark.parametrize("t_s", [0.0, -0.1, np.nan, np.inf, 1e-4, 100.0])
def test_a_period_no_robot_runs_is_refused(t_s):
    with pytest.raises(ValueError, match=r"track.t_s \(the control period\)"):
        runner.run(_track(t_s=t_s), ANCHORS, "paper")
    with pytest.raises(ValueError, match="TagTracker.t_s"):
        inference.TagTracker(ANCHORS, t_s=t_s)


@pytest.mark.parametrize("odometry", [(np.nan, 0.0), (0.0, np.inf), (1e30, 0.0), (0.0, -1e3), (11.0, 0.0)])
def test_odometry_no_robot_produces_is_refused_by_both_filters(odometry):
    """The JAX and numpy filters agree: odometry beyond a ground robot's is a ValueError."""
    command = np.zeros((1, T, 2))
    command[0, 2] = odometry
    with pytest.raises(ValueError, match="track.command"):
        runner.run(_track(command=command), ANCHORS, "realistic")
    robot = inference.TagTracker(ANCHORS, "realistic")
    robot.step(TRUE)
    with pytest.raises(ValueError, match="command"):
        robot.step(TRUE, odometry)


@pytest.mark.parametrize("odometry", [("0.1", "0.0"), (True, 0.0), np.array(["a", "b"]), (None, 0.0), "fast"])
def test_odometry_that_is_not_numbers_is_refused(odometry):
    robot = inference.TagTracker(ANCHORS, "paper")
    robot.step(TRUE)
    with pytest.raises(ValueError, match="command"):
        robot.step(TRUE, odometry)


def test_the_fastest_odometry_a_robot_sends_is_accepted():
    robot = inference.TagTracker(ANCHORS, "paper")
    robot.step(TRUE)
    p, _ = robot.step(TRUE, (bounds.MAX_SPEED, -bounds.MAX_TURN_RATE))
    assert np.all(np.isfinite(p))


def test_a_first_reading_without_every_range_is_refused():
    z = np.tile(TRUE, (1, T, 1))
    z[0, 0, 2] = np.inf
    with pytest.raises(ValueError, match="first reading starts the filter"):
        runner.run(_track(z), ANCHORS, "paper")


def test_a_malformed_track_is_a_clear_error():
    good = _track()
    cases = {
        "track must be an estimators.Track": (np.zeros((T, 3)),),
        r"track.ranges must be \(\.\.\., T >= 1, 3\)": (_track(np.zeros((1, 0, 3))),),
        "track.valid must have the ranges' shape": (good._replace(valid=np.ones((1, T, 2), bool)),),
        "track.command must be": (good._replace(command=np.zeros((1, T, 3))),),
        "track.t_s must broadcast": (good._replace(t_s=np.full(4, 0.1)),),
    }
    for message, (track,) in cases.items():
        with pytest.raises(ValueError, match=message):
            runner.run(track, ANCHORS, "paper")
    with pytest.raises(ValueError, match="sensing must be an estimators.Sensing"):
        runner.run(good, ANCHORS, "paper", "realistic")


@pytest.mark.parametrize(
    "field, value",
    [
        ("range_sigma", 1e39),
        ("range_sigma", 1e-50),
        ("process_sigma", 1e30),
        ("init_speed", np.float64(1e300)),
        ("gate", 1e20),
        ("offset_tau", np.inf),
        ("reset_after", 10**9),
        ("imm_stay", 1 - 1e-12),
    ],
)
def test_a_tuning_that_overflows_float32_is_refused(field, value):
    with pytest.raises(ValueError, match=f"Tracker.{field}"):
        Tracker(**{field: value})


@FUZZ
@given(
    range_sigma=st.floats(bounds.MIN_SIGMA, bounds.MAX_TUNING),
    process_sigma=st.floats(0.0, bounds.MAX_TUNING),
    init_speed=st.floats(bounds.MIN_SIGMA, bounds.MAX_TUNING),
)
def test_every_accepted_tuning_runs_in_finite_float32(range_sigma, process_sigma, init_speed):
    p = Tracker(range_sigma=range_sigma, process_sigma=process_sigma, init_speed=init_speed).params()
    values = np.array([float(v) for v in p], np.float32)
    assert np.all(np.isfinite(values)) and np.all(np.isfinite(values * values))
    assert float(p.range_sigma) ** 2 > 0 and float(p.init_speed) ** 2 > 0


def test_tag_tracker_takes_only_a_bool_for_sequential():
    for bad in ("no", 1, None):
        with pytest.raises(ValueError, match="sequential must be a bool"):
            inference.TagTracker(ANCHORS, sequential=bad)


def test_sensing_checks_its_body():
    for bad in ((0.28, -1.0), (np.nan, 0.3), "box"):
        with pytest.raises(ValueError, match="Sensing.footprint"):
            estimators.Sensing(footprint=bad)


def test_anchor_counts_are_bounded_where_an_anchor_array_enters():
    """17 anchors or 1 000: a clear error at once, not a minutes-long compile or gigabytes."""
    from jaxuwb import _checks

    ring = (
        0.2
        * np.c_[
            np.cos(np.linspace(0, 2 * np.pi, 1000, endpoint=False)),
            np.sin(np.linspace(0, 2 * np.pi, 1000, endpoint=False)),
        ]
    )
    t0 = time.perf_counter()
    for n in (_checks.MAX_ANCHORS + 1, 1000):
        many = ring[:: max(1, 1000 // n)][:n]
        with pytest.raises(ValueError, match=f"at most {_checks.MAX_ANCHORS} anchors"):
            inference.TagTracker(many)
        with pytest.raises(ValueError, match=f"at most {_checks.MAX_ANCHORS} anchors"):
            ju.anchors.layout(many)
        with pytest.raises(ValueError, match=f"3 <= N <= {_checks.MAX_ANCHORS}"):
            layout_objectives.score(layout_objectives.LayoutObjective(), many)
        with pytest.raises(ValueError, match="n_anchors"):
            layout_objectives.objective_fn(layout_objectives.LayoutObjective(), n_anchors=n)
    assert time.perf_counter() - t0 < 30.0
    ju.anchors.layout(ring[:: 1000 // 16][:16])  # the bound itself is accepted


@FUZZ
@given(
    value=mostly(st.floats(0.3, 3.0), any_float),
    odometry=mostly(st.floats(-0.5, 0.5), any_float),
    period=mostly(st.just(0.1), any_float),
    flag=st.booleans(),
)
def test_fuzz_ekf_run_is_finite_or_a_named_error(value, odometry, period, flag):
    """A range, an odometry entry and the period drawn from valid values most of the time and from
    nasty floats otherwise: the run is finite, or the error names the track field at fault."""
    z = np.tile(TRUE, (1, T, 1))
    z[0, 2, 0] = value
    valid = np.ones(z.shape, bool)
    valid[0, 2, 0] = flag
    command = np.zeros((1, T, 2))
    command[0, 3, 1] = odometry
    try:
        run = runner.run(_track(z, valid, command, period), ANCHORS, "realistic")
    except ValueError as e:
        names_one_of(e, "track.command", "track.t_s")
        return
    assert np.all(np.isfinite(np.asarray(run.mean))) and np.all(np.isfinite(np.asarray(run.cov)))


@FUZZ
@given(
    reading=st.lists(mostly(st.floats(0.2, 3.0), any_float), min_size=3, max_size=3),
    v=mostly(st.floats(-0.5, 0.5)),
    w=mostly(st.floats(-2.0, 2.0)),
)
def test_fuzz_tag_tracker_is_finite_or_a_named_error(reading, v, w):
    """The robot's filter, started on a good reading, then fed one drawn reading and odometry: a
    finite estimate, or an error that names what was wrong."""
    robot = inference.TagTracker(ANCHORS, "realistic")
    robot.step(TRUE)
    try:
        p, cov = robot.step(reading, (v, w))
    except ValueError as e:
        names_one_of(e, "command", "range")
        return
    assert np.all(np.isfinite(p)) and np.all(np.isfinite(cov))
