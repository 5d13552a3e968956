"""Tests of ``jaxuwb.deploy.shield``, the safety layer's barrier filter (numpy; JAX agrees)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxuwb.deploy.shield import SafetyLayer, barrier, nearer, shield

NUM = SafetyLayer().numbers()
V_MAX, W_MAX, D_M = 0.5, 2.0, 0.35
STILL = np.zeros(2)


def _cov(sd: float) -> np.ndarray:
    return np.eye(2) * sd**2


def _shield(action, position, sd=0.05, velocity=STILL, numbers=NUM, odometry=STILL):
    a, p = np.asarray(action, float), np.asarray(position, float)
    return shield(a, p, _cov(sd), velocity, odometry, numbers, V_MAX, W_MAX, D_M)


def test_a_safe_command_passes_unchanged():
    for action in [(1.0, 0.3), (-0.5, -1.0), (0.0, 0.0)]:
        np.testing.assert_array_equal(_shield(action, (2.0, 0.5)), action)
    np.testing.assert_array_equal(_shield((1.0, 0.0), (-0.6, 0.0)), (1.0, 0.0))  # driving away from it


def test_closing_in_is_slowed_and_inside_the_margin_it_backs_off():
    near = _shield((1.0, 0.0), (0.7, 0.0))
    assert 0.0 < near[0] < 1.0  # allowed to close in at α·h only
    inside = _shield((1.0, 0.0), (0.40, 0.0))
    assert inside[0] < 0.0  # h < 0: it must open the distance
    behind = _shield((-1.0, 0.0), (-0.40, 0.0))
    assert behind[0] > 0.0  # reversing into a tag behind is turned into driving away


def test_uncertainty_an_approaching_tag_and_a_slow_drive_train_make_it_more_cautious():
    base = _shield((1.0, 0.0), (0.75, 0.0))[0]
    assert _shield((1.0, 0.0), (0.75, 0.0), sd=0.10)[0] < base
    assert _shield((1.0, 0.0), (0.75, 0.0), velocity=np.array([-0.2, 0.0]))[0] < base
    moving = np.array([0.4, 0.0])  # the wheels already drive at 0.4 m/s towards the tag
    slow = SafetyLayer(reaction=0.3, decel=1.0).numbers()
    assert _shield((1.0, 0.0), (0.75, 0.0), numbers=slow, odometry=moving)[0] < base
    # braking distance alone: v²/(2a) = 8 cm with no reaction time
    h0 = barrier(np.array([0.9, 0.0]), _cov(0.0), STILL, STILL, NUM, D_M)[0]
    h1 = barrier(np.array([0.9, 0.0]), _cov(0.0), STILL, moving, NUM, D_M)[0]
    np.testing.assert_allclose(h0 - h1, 0.4**2 / 2, atol=1e-6)


def test_both_takes_the_belief_nearer_the_barrier():
    far = (np.array([[1.5, 0.0], [0.5, 0.0]]), np.stack([_cov(0.05)] * 2), np.zeros((2, 2)))
    near = (np.array([[0.6, 0.0], [1.2, 0.0]]), np.stack([_cov(0.05)] * 2), np.zeros((2, 2)))
    pos, _, _ = nearer(far, near, np.zeros((2, 2)), NUM, D_M)
    np.testing.assert_array_equal(pos, [[0.6, 0.0], [0.5, 0.0]])


@settings(max_examples=200, deadline=None)
@given(
    st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
    st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
    st.floats(0.0, 0.2),
    st.tuples(st.floats(-0.4, 0.4), st.floats(-0.4, 0.4)),
)
def test_the_output_keeps_the_barrier_where_the_box_allows(position, action, sd, velocity):
    """The output is in the box, and it keeps ḣ ≥ −α·h unless even the box's best command cannot;
    an action that already keeps it is returned unchanged."""
    p, a, u = np.asarray(position), np.asarray(action), np.asarray(velocity)
    out = _shield(a, p, sd, u)
    assert np.all(np.abs(out) <= 1.0) and np.all(np.isfinite(out))
    h, n = barrier(p, _cov(sd), u, STILL, NUM, D_M)
    g = np.array([n[0] * V_MAX, n[1] * NUM.lookahead * W_MAX])
    bound = NUM.rate * h + n @ u
    if g @ a <= bound:
        np.testing.assert_array_equal(out, a)
    elif -np.abs(g).sum() <= bound - 1e-6:  # some command in the box keeps it: the output does
        assert g @ out <= bound + 1e-5
    else:  # none does: the most opening v, no pointless spin
        assert out[0] == -np.sign(g[0])


def test_numpy_and_jax_agree():
    rng = np.random.default_rng(0)
    p, a = rng.uniform(-1, 1, (64, 2)), rng.uniform(-1, 1, (64, 2))
    cov = np.einsum("kij,klj->kil", m := rng.normal(0, 0.1, (64, 2, 2)), m)
    u = rng.normal(0, 0.2, (64, 2))
    odo = rng.uniform(-0.5, 0.5, (64, 2))
    num = SafetyLayer(reaction=0.2).numbers()
    ref = shield(a, p, cov, u, odo, num, V_MAX, W_MAX, D_M)
    out = shield(*(jnp.asarray(x, jnp.float32) for x in (a, p, cov, u, odo)), num, V_MAX, W_MAX, D_M, xp=jnp)
    np.testing.assert_allclose(np.asarray(out), ref, atol=1e-5)


def test_bad_tuning_is_a_clear_error():
    with pytest.raises(ValueError, match="SafetyLayer.margin"):
        SafetyLayer(margin=-0.1)
    with pytest.raises(ValueError, match="SafetyLayer.rate"):
        SafetyLayer(rate=0.0)
    with pytest.raises(ValueError, match="SafetyLayer.decel"):
        SafetyLayer(decel=0.0)
    with pytest.raises(ValueError, match="SafetyLayer.reaction"):
        SafetyLayer(reaction=-0.1)
    with pytest.raises(ValueError, match="SafetyLayer.sigmas"):
        SafetyLayer(sigmas=float("nan"))
    with pytest.raises(ValueError, match="unknown SafetyLayer.estimate 'truth'"):
        SafetyLayer(estimate="truth")
