"""Tests of ``jaxuwb.estimation.tracking.filter``'s coordinated-turn model (numpy, float64): its
propagation is exact for a turning tag seen from a moving robot, its Jacobian is the propagation's
derivative, and with the turn switched off it is the constant-velocity model."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxuwb.estimation import estimators, tracking
from jaxuwb.estimation.tracking import Tracker, runner


def _rot(a: float) -> np.ndarray:
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


@pytest.mark.parametrize("tag_turn", [0.0, 1e-5, 0.4, -2.5])
def test_turn_propagation_is_exact_for_a_turning_tag(tag_turn):
    """World frame: the tag circles at ``tag_turn`` rad/s (a straight line at 0); the robot takes
    the simulator's Euler step (translate along its heading, then turn). The filter's propagated
    relative state is the true one."""
    dt, v, w = 0.1, 0.2, -0.3
    robot, heading = np.array([0.3, -0.2]), 0.7
    tag, vel = np.array([1.1, 0.4]), np.array([0.25, -0.1])
    # the truth over dt: the velocity turns at tag_turn, the position integrates it
    n = 20000
    ts = (np.arange(n) + 0.5) * dt / n
    tag1 = tag + sum(_rot(tag_turn * t) @ vel for t in ts) * (dt / n)
    vel1 = _rot(tag_turn * dt) @ vel
    robot1, heading1 = robot + v * dt * np.array([np.cos(heading), np.sin(heading)]), heading + w * dt
    rel = lambda pos, vl, r, h: np.concatenate([_rot(-h) @ (pos - r), _rot(-h) @ vl])  # noqa: E731
    mean = np.concatenate([rel(tag, vel, robot, heading), [tag_turn]])
    out, _ = tracking.turn_transition(mean, np.array([v * dt, 0.0]), w * dt, dt, 1.0, np)
    want = np.concatenate([rel(tag1, vel1, robot1, heading1), [tag_turn]])
    np.testing.assert_allclose(out, want, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(
    st.tuples(*[st.floats(-2.0, 2.0)] * 4),
    st.one_of(
        st.floats(-3.0, 3.0), st.floats(-1e-3, 1e-3), st.sampled_from([1.0, -1.0, 0.0])
    ),  # |ωΔt| = 0.1: the series' edge
    st.floats(-0.5, 0.5),
    st.floats(0.0, 0.3),
    st.sampled_from([0.0, 1.0]),
)
def test_turn_jacobian_is_the_derivative(pu, omega, dtheta, step, turning):
    mean = np.array([*pu, omega])
    d, dt = np.array([step, 0.0]), 0.1
    _, f = tracking.turn_transition(mean, d, dtheta, dt, turning, np)
    eps = 1e-6
    num = np.stack(
        [
            (
                tracking.turn_transition(mean + eps * e, d, dtheta, dt, turning, np)[0]
                - tracking.turn_transition(mean - eps * e, d, dtheta, dt, turning, np)[0]
            )
            / (2 * eps)
            for e in np.eye(5)
        ],
        -1,
    )
    np.testing.assert_allclose(f, num, atol=1e-7)


def test_without_the_turn_it_is_the_constant_velocity_model():
    mean = np.array([0.9, -0.3, 0.2, 0.1, 0.8])
    d, dtheta, dt = np.array([0.03, 0.0]), 0.05, 0.1
    out, f = tracking.turn_transition(mean, d, dtheta, dt, 0.0, np)
    f_cv, b_cv = tracking.transition(d, dtheta, dt, 1, np)
    np.testing.assert_allclose(out[:4], f_cv @ mean[:4] + b_cv, atol=1e-12)
    np.testing.assert_allclose(f[:4, :4], f_cv, atol=1e-12)
    assert out[4] == mean[4] and np.all(f[:4, 4] == 0)


@pytest.mark.slow
def test_the_turn_model_tracks_a_steady_turn():
    """A static robot, a tag circling it at 0.3 rad/s (1 m radius): the IMM with the coordinated
    turn follows it with less error than the constant-velocity pair, and learns the turn rate."""
    rng = np.random.default_rng(0)
    anchors = np.array([(0.14, 0.175), (0.14, -0.175), (-0.14, 0.0)])
    t = np.arange(301) * 0.1
    tag = np.stack([np.cos(0.3 * t), np.sin(0.3 * t)], -1)
    z = np.linalg.norm(tag[:, None] - anchors, axis=-1)[None] + rng.normal(0, 0.05, (64, 301, 3))
    track = estimators.Track(z, np.ones(z.shape, bool), np.zeros((64, 301, 2)), np.float32(0.1))
    base = dict(process_sigma=0.01, maneuver_sigma=0.1, imm_stay=0.99, turn_sigma=0.01)
    errors = {}
    for motion in ("imm", "imm-ct"):
        run = runner.run(track, anchors, Tracker(motion=motion, **base))
        errors[motion] = np.linalg.norm(np.asarray(run.mean[:, 100:, :2]) - tag[100:], axis=-1).mean()
    assert errors["imm-ct"] < 0.8 * errors["imm"], errors
    assert run.mean.shape == (64, 301, 5)
    np.testing.assert_allclose(np.asarray(run.mean[:, -1, 4]).mean(), 0.3, atol=0.05)  # its ω (rad/s)
