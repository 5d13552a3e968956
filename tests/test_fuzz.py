"""Fuzz the public functions' argument space: every call either raises a clear ValueError or
returns finite, documented output — never a silent NaN (issue 11)."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import jaxuwb as ju
from jaxuwb.sensing.noise import RangeNoise
from jaxuwb.sim import config as C
from jaxuwb.sim.scenarios import SCENARIOS, scenario

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

any_float = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e40, 1e40),
    st.floats(-5, 5),
    st.sampled_from([0.0, -0.0, 1e-30, 1e30, 1e40, np.float32(0.3), np.int64(2)]),
)
junk = st.one_of(any_float, st.none(), st.text(max_size=3), st.booleans(), st.just(1 + 2j), st.integers(-10, 10))


def _finite_or_inf(x):
    """GDOP/loss are +inf at an anchor (documented), never NaN."""
    a = np.asarray(x)
    return not np.any(np.isnan(a))


@FUZZ
@given(x=any_float, y=any_float)
def test_gdop_and_loss_never_nan(x, y):
    for fn in (ju.gdop, ju.loss):
        try:
            out = fn([x, y], ju.anchors.IS)
        except ValueError as e:
            assert str(e)
            continue
        assert _finite_or_inf(out)


@FUZZ
@given(r=st.lists(any_float, min_size=3, max_size=3))
def test_nlls_clear_error_or_finite(r):
    try:
        res = ju.nlls(np.array(r, dtype=np.float64), ju.anchors.IS)
    except ValueError as e:
        assert str(e)
        return
    assert np.all(np.isfinite(np.asarray(res.position)))


@FUZZ
@given(
    value=junk,
    field=st.sampled_from(
        ["t_s", "v_max", "omega_max", "d_m", "r_max", "k_u", "k_c", "history", "episode_steps", "reward_power"]
    ),
)
def test_envconfig_validates_every_field(value, field):
    try:
        env = C.EnvConfig(**{field: value})
    except ValueError as e:
        assert field in str(e) or "d_m" in str(e)
        return
    v = getattr(env, field)
    assert isinstance(v, (int, float)) and math.isfinite(v)


@FUZZ
@given(sigma=junk, p=junk, bias=junk)
def test_range_noise_validates(sigma, p, bias):
    try:
        n = RangeNoise(sigma, p, bias)
    except ValueError as e:
        assert str(e)
        return
    assert all(math.isfinite(v) for v in (n.sigma, n.nlos_prob, n.nlos_bias)) and 0 <= n.nlos_prob <= 1


@FUZZ
@given(name=st.sampled_from(SCENARIOS), distance=junk, duration=junk)
def test_scenarios_validate(name, distance, duration):
    try:
        m = scenario(name, distance, duration)
    except ValueError as e:
        assert str(e)
        return
    for leaf in (m.origin, m.amplitude, m.frequency, m.waypoints, m.times):
        assert np.all(np.isfinite(np.asarray(leaf)))


@FUZZ
@given(alpha=junk, c1=junk, k1=junk)
def test_loss_params_validate(alpha, c1, k1):
    try:
        p = ju.LossWeights(alpha, c1, k1)
    except ValueError as e:
        assert str(e)
        return
    assert all(math.isfinite(v) for v in (p.alpha, p.c1, p.k1))


@FUZZ
@given(distance=junk)
def test_alpha_for_minimum_clear_error_or_positive(distance):
    from jaxuwb.geometry.loss import alpha_for_minimum

    try:
        a = alpha_for_minimum(ju.anchors.IS, distance)
    except ValueError as e:
        assert str(e)
        return
    assert math.isfinite(a) and a > 0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -0.1, None, "x"])
def test_monte_carlo_rejects_bad_sigma(bad):
    with pytest.raises(ValueError, match="sigma"):
        ju.monte_carlo_gdop(np.array([[1.0, 0.0]]), ju.anchors.IS, key=__import__("jax").random.key(0), sigma=bad)


def test_numpy_scalars_are_accepted_where_numbers_are():
    import jax

    r = ju.monte_carlo_gdop(
        np.array([[1.0, 0.0]]), ju.anchors.IS, key=jax.random.key(0), sigma=np.float32(0.05), n_samples=np.int64(50)
    )
    assert np.isfinite(float(r.mle[0]))
    assert RangeNoise(np.float32(0.05)).sigma == pytest.approx(0.05)


def _robot_keys():
    from jaxuwb.sim import robot

    return robot.KEYS


_robot_value = st.one_of(
    junk,
    st.lists(st.lists(any_float, max_size=3), max_size=5),
    st.lists(any_float, max_size=3),
    st.dictionaries(st.sampled_from(["sigma", "dropout_prob", "latency", "x"]), junk, max_size=2),
)


@FUZZ
@given(data=st.dictionaries(st.sampled_from([*_robot_keys(), "wheels"]), _robot_value, max_size=6))
def test_robot_descriptions_are_a_robot_or_a_value_error(data):
    """Any TOML-shaped table: a valid Robot whose config builds its loss bounds, or one clear ValueError."""
    from jaxuwb.sim import robot

    data.setdefault("name", "fuzz")
    try:
        r = robot.from_dict(data, "fuzz.toml")
        r.env_config().loss_bounds()
    except ValueError as e:
        assert str(e)


@FUZZ
@given(readings=st.lists(st.lists(st.one_of(any_float, st.none()), min_size=3, max_size=3), min_size=1, max_size=6))
def test_range_history_never_holds_a_bad_value(readings):
    from jaxuwb.deploy.inference import RangeHistory

    h = RangeHistory(3, 4)
    for r in readings:
        h.push(r)
    if h.ready:
        obs = h.observation()
        assert np.all(np.isfinite(obs)) and np.all(obs >= 0)
