"""Tests of ``jaxuwb.safety.barrier``, the safety layer's barrier filter (numpy; JAX agrees)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxuwb.estimation.tracking.config import GATE2_999, TUNED, Tracker
from jaxuwb.safety.barrier import (
    SafetyLayer,
    barrier,
    constraint,
    nearest_feasible,
    shield,
    shield_all,
    trusted,
)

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


def test_two_beliefs_keep_both_barriers():
    """A filter that puts the tag just behind while the fix puts it ahead: escaping the one alone
    drives full speed into the other. With both, the command keeps both barriers."""
    ahead = (np.array([0.62, 0.0]), _cov(0.02), STILL)
    behind = (np.array([-0.40, 0.0]), _cov(0.02), STILL)
    full = np.array([1.0, 0.0])
    g_ahead, bound_ahead, _ = constraint(*ahead, STILL, NUM, V_MAX, W_MAX, D_M)
    alone = shield(full, *behind, STILL, NUM, V_MAX, W_MAX, D_M)
    assert alone[0] == 1.0 and g_ahead @ alone > bound_ahead  # away from the one, into the other
    out = shield_all(full, [ahead, behind], STILL, NUM, V_MAX, W_MAX, D_M)
    for belief in (ahead, behind):
        g, bound, _ = constraint(*belief, STILL, NUM, V_MAX, W_MAX, D_M)
        assert g @ out <= bound + 1e-6
    assert 0.0 < out[0] < 0.5  # forwards from the tag behind, slowly towards the one ahead
    # one belief is the single-belief shield; a batch of beliefs is shielded entry by entry
    np.testing.assert_array_equal(
        shield_all(np.array([1.0, 0.3]), [ahead], STILL, NUM, V_MAX, W_MAX, D_M),
        shield(np.array([1.0, 0.3]), *ahead, STILL, NUM, V_MAX, W_MAX, D_M),
    )


def test_contradicting_beliefs_follow_the_trusted_one():
    """Both beliefs inside the margin, one ahead, one behind: no command keeps both barriers, and
    the trusted belief decides (the fix, 0; the filter, 1, where it checks the fixes)."""
    ahead = (np.array([0.40, 0.0]), _cov(0.02), STILL)
    behind = (np.array([-0.40, 0.0]), _cov(0.02), STILL)
    full = np.array([0.2, 0.3])
    assert shield_all(full, [ahead, behind], STILL, NUM, V_MAX, W_MAX, D_M)[0] == -1.0
    out = shield_all(full, [ahead, behind], STILL, NUM, V_MAX, W_MAX, D_M, trust=1)
    np.testing.assert_array_equal(out, [1.0, 0.3])  # away from the trusted one, at the planned ω
    trust = np.array([0, 1])  # one per command
    both = shield_all(np.stack([full, full]), [tuple(np.stack([x, x]) for x in b) for b in (ahead, behind)],
                      np.zeros((2, 2)), NUM, V_MAX, W_MAX, D_M, trust=trust)  # fmt: skip
    np.testing.assert_array_equal(both[:, 0], [-1.0, 1.0])
    assert trusted(Tracker(gate=6.6, reset_after=5, fix_gate=GATE2_999)) == 1
    assert trusted(Tracker(gate=6.6, reset_after=5)) == 0 and trusted(TUNED["paper"]) == 0


@settings(max_examples=100, deadline=None)
@given(
    st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
    st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.5, 1.5)), min_size=1, max_size=3),
)
def test_nearest_feasible_is_the_nearest_point_of_the_polygon(action, planes):
    """Against a dense grid of the box: the answer is feasible and no feasible grid point is nearer."""
    a = np.asarray(action)
    g = np.array([p[:2] for p in planes]).reshape(-1, 2)
    c = np.array([p[2] for p in planes])
    x, ok = nearest_feasible(a, g, c)
    grid = np.stack(np.meshgrid(np.linspace(-1, 1, 201), np.linspace(-1, 1, 201)), -1).reshape(-1, 2)
    inside = grid[np.all(grid @ g.T <= c, axis=1)]
    if ok:
        assert np.all(np.abs(x) <= 1.0) and np.all(g @ x <= c + 2e-5)  # the solver accepts a slack of 1e-5
        if len(inside):
            assert np.sum((x - a) ** 2) <= np.min(np.sum((inside - a) ** 2, 1)) + 1e-9
    else:
        assert len(inside) == 0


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
    elif -np.abs(g).sum() <= bound + 1e-6:  # some command in the box keeps it (to float32): the output does
        assert g @ out <= bound + 1e-5
    else:  # none does: the most opening v, no pointless spin
        assert out[0] == -np.sign(g[0])


@pytest.mark.slow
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
    other = (-p, cov, -u)  # two beliefs at once
    ref = shield_all(a, [(p, cov, u), other], odo, num, V_MAX, W_MAX, D_M)
    f = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    beliefs = [tuple(map(f, (p, cov, u))), tuple(map(f, other))]
    out = shield_all(f(a), beliefs, f(odo), num, V_MAX, W_MAX, D_M, xp=jnp)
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


# --- fail safe: non-finite and extreme inputs (numpy and JAX alike) -------------------------------

#: a value as a robot's numbers might come: mostly plain, sometimes extreme, sometimes not a number
_value = st.one_of(
    st.floats(-3.0, 3.0),
    st.floats(-3.0, 3.0),
    st.floats(-1e30, 1e30),
    st.sampled_from([np.nan, np.inf, -np.inf, 1e-30, -1e-30, 0.0]),
)
_pair = st.tuples(_value, _value)
_inputs = st.tuples(_pair, _pair, _pair, _pair, _pair, _pair)  # action, position, cov diag, u, odometry, cov off


#: the examples per property run, each a batch of :data:`_BATCH` rows, and the rows of the seeded
#: fuzz beside them (the layer broadcasts over leading axes, row by row, so a batch is that many cases)
_BATCH = 16


def _arrays(drawn):
    """Hypothesis's rows (B, 6, 2) as the layer's batched inputs: action, position, cov (B, 2, 2), u, odometry."""
    x = np.asarray(drawn, np.float64).reshape(-1, 6, 2)
    action, position, diag, velocity, odometry, off = (x[:, i] for i in range(6))
    cov = np.stack([np.stack([diag[:, 0], off[:, 0]], -1), np.stack([off[:, 0], diag[:, 1]], -1)], -2)
    return action, position, cov, velocity, odometry


def _fuzz(n: int, seed: int):
    """``n`` rows of the same mixture as :data:`_value`, drawn by numpy: plain values, values of any
    magnitude up to 10³⁰, and non-numbers, tiny numbers and zeros."""
    rng = np.random.default_rng(seed)
    kind = rng.integers(0, 4, (n, 12))
    plain = rng.uniform(-3.0, 3.0, (n, 12))
    wide = rng.choice([-1.0, 1.0], (n, 12)) * 10.0 ** rng.uniform(-30.0, 30.0, (n, 12))
    special = rng.choice(np.array([np.nan, np.inf, -np.inf, 1e-30, -1e-30, 0.0]), (n, 12))
    return _arrays(np.select([kind < 2, kind == 2], [plain, wide], special))


def _check_fails_safe(out, zero_out, action, position, cov, velocity, odometry):
    """Row by row: the command is finite and in the box; a belief or odometry the layer cannot read
    stops the robot; a non-finite action is shielded as the zero action."""
    out, zero_out = np.asarray(out), np.asarray(zero_out)
    assert out.shape == action.shape and np.all(np.isfinite(out)) and np.all(np.abs(out) <= 1.0)
    rows = lambda x: np.isfinite(x).reshape(len(x), -1).all(-1)  # noqa: E731
    unreadable = ~(rows(position) & rows(cov) & rows(velocity) & rows(odometry))
    np.testing.assert_array_equal(out[unreadable], 0.0)
    bad_action = ~rows(action) & ~unreadable
    np.testing.assert_array_equal(out[bad_action], zero_out[bad_action])


def _numpy_layer(action, position, cov, velocity, odometry):
    with np.errstate(all="ignore"):
        out = shield(action, position, cov, velocity, odometry, NUM, V_MAX, W_MAX, D_M)
        zero = shield(np.zeros_like(action), position, cov, velocity, odometry, NUM, V_MAX, W_MAX, D_M)
    return out, zero


_JAX_SHIELD = None


def _jax_layer(action, position, cov, velocity, odometry):
    global _JAX_SHIELD
    if _JAX_SHIELD is None:
        import jax

        _JAX_SHIELD = jax.jit(
            lambda a, p, c, u, o: shield_all(a, [(p, c, u), (p, c, 0.0 * u)], o, NUM, V_MAX, W_MAX, D_M, xp=jnp)
        )
    args = [jnp.asarray(x, jnp.float32) for x in (position, cov, velocity, odometry)]
    return _JAX_SHIELD(jnp.asarray(action, jnp.float32), *args), _JAX_SHIELD(
        jnp.zeros(action.shape, jnp.float32), *args
    )


def test_a_batch_is_its_rows_one_by_one():
    """The property tests run the layers on batches: each row's command is the one it gets alone."""
    inputs = _fuzz(64, 1)
    for layer in (_numpy_layer, _jax_layer):
        out, _ = layer(*inputs)
        alone = np.concatenate([np.asarray(layer(*(x[i : i + 1] for x in inputs))[0]) for i in range(64)])
        np.testing.assert_array_equal(np.asarray(out), alone)


@pytest.mark.slow
@settings(max_examples=300, deadline=None, derandomize=True)
@given(drawn=st.lists(_inputs, min_size=_BATCH, max_size=_BATCH))
def test_the_numpy_layer_fails_safe(drawn):
    """Over non-finite and extreme inputs the numpy layer's command is finite and in the box; a
    non-finite belief or odometry stops the robot, and a non-finite action is shielded as the zero
    action, so the command is never faster towards the tag than the zero action's (300 examples of
    16 rows, 4 800 cases; the seeded fuzz below adds 10⁵)."""
    inputs = _arrays(drawn)
    _check_fails_safe(*_numpy_layer(*inputs), *inputs)


@pytest.mark.slow
@settings(max_examples=300, deadline=None, derandomize=True)
@given(drawn=st.lists(_inputs, min_size=_BATCH, max_size=_BATCH))
def test_the_jax_layer_fails_safe(drawn):
    """The same property for the JAX layer the simulator runs (two beliefs, as ``estimate="both"``)."""
    inputs = _arrays(drawn)
    inputs = tuple(np.asarray(x, np.float32) for x in inputs)
    _check_fails_safe(*_jax_layer(*inputs), *inputs)


@pytest.mark.parametrize("layer", ["numpy", "jax"])
def test_a_seeded_fuzz_of_100000_rows_fails_safe(layer):
    """The same property over 10⁵ rows of the same mixture in one batch per layer."""
    inputs = _fuzz(100_000, 0)
    if layer == "jax":
        inputs = tuple(np.asarray(x, np.float32) for x in inputs)
    run = _numpy_layer if layer == "numpy" else _jax_layer
    _check_fails_safe(*run(*inputs), *inputs)


def test_the_reported_reproducers_fail_safe():
    """A NaN action with the tag 5 m or 0.6 m ahead is the zero action's command, not a vertex of
    the box; a NaN position, velocity, odometry or covariance stops the robot."""
    for ahead in (5.0, 0.6):
        nan_out = _shield([np.nan, 0.3], [ahead, 0.0])
        np.testing.assert_array_equal(nan_out, _shield([0.0, 0.0], [ahead, 0.0]))
    for kw in (
        dict(position=[np.nan, 0.0]),
        dict(velocity=np.array([np.inf, 0.0])),
        dict(odometry=np.array([np.nan, 0.0])),
    ):
        args = dict(action=[1.0, 1.0], position=[5.0, 0.0]) | kw
        np.testing.assert_array_equal(_shield(**args), [0.0, 0.0])
    cov = np.full((2, 2), np.nan)
    out = shield(np.array([1.0, 0.0]), np.array([0.6, 0.0]), cov, STILL, STILL, NUM, V_MAX, W_MAX, D_M)
    np.testing.assert_array_equal(out, [0.0, 0.0])


@pytest.mark.parametrize(
    "kwargs, says",
    [
        (dict(d_m=-5.0), "d_m"),
        (dict(v_max=np.nan), "v_max"),
        (dict(omega_max=0.0), "omega_max"),
        (dict(numbers=NUM._replace(margin=np.float32(-0.5))), "SafetyNumbers.margin"),
        (dict(numbers=NUM._replace(decel=np.float32(np.inf))), "SafetyNumbers.decel"),
        (dict(numbers=NUM._replace(rate="fast")), "SafetyNumbers.rate"),
    ],
)
def test_bad_scalars_are_refused_on_the_robot(kwargs, says):
    args = dict(numbers=NUM, v_max=V_MAX, omega_max=W_MAX, d_m=D_M) | kwargs
    with pytest.raises(ValueError, match=says):
        shield(np.array([1.0, 0.0]), np.array([0.6, 0.0]), _cov(0.05), STILL, STILL, **args)
    with pytest.raises(ValueError, match="at least one belief"):
        shield_all(np.zeros(2), [], STILL, NUM, V_MAX, W_MAX, D_M)


def test_names_are_read_in_any_case():
    """A controller's and a ranging kind's names are read in any case (GEO-IS's own tuning for
    ``geo-is``), and an unknown kind lists the valid ones."""
    from jaxuwb.safety.barrier import TUNED_FOR, tuned

    assert tuned("geo-is", "Realistic") == TUNED_FOR["realistic"]["GEO-IS"]
    assert tuned("aul-is-robust", "MILUV") == TUNED_FOR["miluv"]["AUL-IS-robust"]
    from jaxuwb.safety import monitor
    from jaxuwb.safety.barrier import TUNED

    # no method (a checkpoint or a hand-built controller): the tuning for any controller
    assert tuned(None, "realistic") == TUNED["realistic"]
    assert monitor.tuned_pair(None, "miluv") == monitor.TUNED["miluv"]
    with pytest.raises(ValueError, match="valid: paper, realistic, miluv"):
        tuned("GEO-IS", "lab")
