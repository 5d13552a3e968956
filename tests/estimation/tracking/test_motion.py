"""``jaxuwb.estimation.tracking.motion``: the filter's motion models against the kinematics they stand for."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from jaxuwb.estimation.tracking import motion


def _rot(a: float) -> np.ndarray:
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


@given(
    px=st.floats(-3, 3),
    py=st.floats(-3, 3),
    ux=st.floats(-1, 1),
    uy=st.floats(-1, 1),
    v=st.floats(-0.5, 0.5),
    w=st.floats(-2, 2),
)
def test_constant_velocity_step_is_the_tags_motion_seen_from_the_moving_robot(px, py, ux, uy, v, w):
    """x' = F x + b: a tag moving at u, seen from a robot that drives v·Δt ahead and turns ω·Δt."""
    dt = 0.1
    f, b = motion.transition(np.array([v * dt, 0.0]), w * dt, dt)
    x1 = f @ np.array([px, py, ux, uy]) + b
    r = _rot(-w * dt)  # world → the robot's new frame
    want_p = r @ (np.array([px, py]) + dt * np.array([ux, uy]) - np.array([v * dt, 0.0]))
    np.testing.assert_allclose(x1[:2], want_p, atol=1e-12)
    np.testing.assert_allclose(x1[2:], r @ np.array([ux, uy]), atol=1e-12)
    fj, bj = motion.transition(jnp.array([v * dt, 0.0], jnp.float32), jnp.float32(w * dt), jnp.float32(dt), xp=jnp)
    np.testing.assert_allclose(np.asarray(fj), f, atol=1e-5)
    np.testing.assert_allclose(np.asarray(bj), b, atol=1e-5)


def test_acceleration_blocks_and_offsets_pass_through():
    f, b = motion.transition(np.zeros(2), 0.0, 0.5, order=2, n_off=3)
    assert f.shape == (9, 9) and b.shape == (9,)
    np.testing.assert_allclose(f[:2, 4:6], 0.125 * np.eye(2))  # Δt²/2 of the acceleration into the position
    np.testing.assert_allclose(f[6:, 6:], np.eye(3))
    assert not np.any(f[6:, :6]) and not np.any(f[:6, 6:])
    assert (
        motion.motion_shape(4) == (1, False)
        and motion.motion_shape(5) == (1, True)
        and motion.motion_shape(6) == (2, False)
    )


@given(w=st.floats(-1.5, 1.5), ux=st.floats(-1, 1), uy=st.floats(-1, 1))
def test_the_coordinated_turn_turns_the_velocity_and_its_jacobian_is_the_derivative(w, ux, uy):
    dt = 0.1
    mean = np.array([0.8, 0.1, ux, uy, w])
    out, f = motion.turn_transition(mean, np.zeros(2), 0.0, dt, 1.0)
    np.testing.assert_allclose(out[2:4], _rot(w * dt) @ mean[2:4], atol=1e-12)
    h = 1e-6
    for k in range(5):
        e = np.zeros(5)
        e[k] = h
        num = (motion.turn_transition(mean + e, np.zeros(2), 0.0, dt, 1.0)[0] - out) / h
        np.testing.assert_allclose(f[:, k], num, atol=1e-5)
