"""Tests of the tracking filter's range-error states (numpy, float64, against scipy): constant
offsets, offsets that drift (first-order Gauss–Markov), and a known range bias; and the choice of
tuning for ranging whose errors are time-correlated."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxuwb.estimation import estimators, tracking
from jaxuwb.estimation.tracking import Tracker, onboard, runner
from jaxuwb.sim import config as C

ANCHORS = np.array([(0.14, 0.175), (0.14, -0.175), (-0.14, 0.0)])


def _params(**kw) -> tracking.TrackerParams:
    """``Tracker(**kw)``'s numbers in float64, the given ones exactly (not rounded to float32)."""
    return tracking.TrackerParams(*(float(v) for v in Tracker(**kw).params()))._replace(**kw)


def _state(rng, n_off: int = 3) -> tracking.TrackState:
    """A constant-velocity state with offsets: a random mean and a random positive-definite covariance."""
    n = 4 + n_off
    a = rng.normal(size=(n, n))
    return tracking.TrackState(rng.normal(size=n), a @ a.T + n * np.eye(n), np.float64(0.0))


def _van_loan(tau: float, sigma: float, dt: float) -> tuple[float, float]:
    """(ρ, q) of dx = −x/τ dt + √(2σ²/τ) dW over ``dt``, by Van Loan's matrix exponential."""
    a, qc = -1.0 / tau, 2.0 * sigma**2 / tau
    m = scipy.linalg.expm(np.array([[-a, qc], [0.0, a]]) * dt)
    phi = m[1, 1]
    return phi, phi * m[0, 1]


@settings(max_examples=40, deadline=None)
@given(
    tau=st.floats(0.05, 100.0),
    sigma=st.floats(0.001, 0.3),
    dt=st.floats(0.005, 1.0),
    v=st.floats(-0.5, 0.5),
    w=st.floats(-2.0, 2.0),
)
def test_drifting_offsets_propagate_as_the_exact_gauss_markov_discretisation(tau, sigma, dt, v, w):
    """The offsets' block of one propagation is Φ P Φ + Q with Φ = ρ I, Q = q I from Van Loan's
    method (scipy), their cross-covariance with the motion states is scaled by ρ, their mean by ρ,
    and the motion states propagate exactly as without offsets."""
    rng = np.random.default_rng(0)
    state = _state(rng)
    p = _params(offset_sigma=sigma, offset_tau=tau)
    d = np.array([v * dt, 0.0])
    out = tracking.predict(state, d, w * dt, dt, p, np, n_off=3)
    rho, q = _van_loan(tau, sigma, dt)
    np.testing.assert_allclose(out.mean[4:], rho * state.mean[4:], rtol=1e-9)
    np.testing.assert_allclose(out.cov[4:, 4:], rho**2 * state.cov[4:, 4:] + q * np.eye(3), rtol=1e-6, atol=1e-15)
    bare = tracking.predict(tracking.TrackState(state.mean[:4], state.cov[:4, :4], 0.0), d, w * dt, dt, p, np)
    np.testing.assert_allclose(out.mean[:4], bare.mean, atol=1e-12)
    np.testing.assert_allclose(out.cov[:4, :4], bare.cov, atol=1e-12)
    f, _ = tracking.transition(d, w * dt, dt, 1, np)
    np.testing.assert_allclose(out.cov[:4, 4:], rho * f @ state.cov[:4, 4:], atol=1e-12)


def test_constant_offsets_keep_their_mean_and_variance():
    rng = np.random.default_rng(1)
    state = _state(rng)
    out = tracking.predict(state, np.array([0.02, 0.0]), 0.03, 0.1, _params(offset_sigma=0.05), np, n_off=3)
    np.testing.assert_array_equal(out.mean[4:], state.mean[4:])
    np.testing.assert_array_equal(out.cov[4:, 4:], state.cov[4:, 4:])


def test_drifting_offsets_settle_at_their_stationary_variance():
    """Propagated with no update, an offset's variance goes from anything to σ² and its mean to 0;
    started at σ² (the filter's prior) it stays there."""
    p = _params(offset_sigma=0.06, offset_tau=1.0)
    start = tracking.TrackState(
        np.r_[0.5, 0.0, 0.0, 0.0, 0.1, -0.1, 0.2], np.diag([1e-2] * 4 + [1e-6, 0.5, 0.06**2]), 0.0
    )
    state = start
    for _ in range(200):  # 20 s, 20 correlation times
        state = tracking.predict(state, np.zeros(2), 0.0, 0.1, p, np, n_off=3)
    np.testing.assert_allclose(np.diag(state.cov)[4:], 0.06**2, rtol=1e-6)
    np.testing.assert_allclose(state.mean[4:], 0.0, atol=1e-9)
    one = tracking.predict(start, np.zeros(2), 0.0, 0.1, p, np, n_off=3)
    assert one.cov[6, 6] == pytest.approx(0.06**2, rel=1e-12)


def test_a_known_range_bias_is_the_filter_on_corrected_ranges():
    """The filter told a bias b on ranges that read b long gives the same estimates as the filter
    told none on the true ranges, for the start, the updates and the restarts alike."""
    rng = np.random.default_rng(2)
    t = np.arange(120) * 0.1
    tag = np.stack([0.8 + 0.2 * np.sin(0.5 * t), 0.3 * np.cos(0.4 * t)], -1)
    z = np.linalg.norm(tag[:, None] - ANCHORS, axis=-1)[None] + rng.normal(0, 0.05, (8, 120, 3))
    cmd = np.zeros((8, 120, 2))
    config = Tracker(motion="imm", gate=tracking.GATE_99, offset_sigma=0.03, offset_tau=2.0, reset_after=3)
    biased = dataclasses.replace(config, range_bias=0.042)
    plain = runner.run(estimators.Track(z, np.ones(z.shape, bool), cmd, np.float32(0.1)), ANCHORS, config)
    told = runner.run(estimators.Track(z + 0.042, np.ones(z.shape, bool), cmd, np.float32(0.1)), ANCHORS, biased)
    np.testing.assert_allclose(np.asarray(told.mean[..., :2]), np.asarray(plain.mean[..., :2]), atol=2e-5)
    untold = runner.run(estimators.Track(z + 0.042, np.ones(z.shape, bool), cmd, np.float32(0.1)), ANCHORS, config)
    assert np.abs(np.asarray(untold.mean[..., :2]) - np.asarray(plain.mean[..., :2])).max() > 1e-3


def test_bad_offset_and_bias_numbers_are_clear_errors():
    for kw in (
        dict(offset_tau=-1.0),
        dict(offset_tau=float("nan")),
        dict(range_bias=float("inf")),
        dict(range_bias=2.0),
    ):
        with pytest.raises(ValueError, match="Tracker"):
            Tracker(**kw)


def test_correlated_ranging_gets_its_own_tuning():
    """A robot whose ranges drift and burst (the fitted ``miluv`` model) runs the ``miluv`` tuning,
    with drifting offsets; every other kind keeps its own."""
    assert estimators.Sensing("realistic", correlated=True).tuning == "miluv"
    assert estimators.Sensing("realistic").tuning == "realistic"
    assert estimators.Sensing("paper", correlated=True).tuning == "paper"
    for noise, name in (
        ("miluv", "miluv"),
        ("realistic", "realistic"),
        ("randomized", "realistic"),
        ("paper", "paper"),
    ):
        sens = onboard.sensing(C.EnvConfig(noise=noise))
        assert sens.tuning == name and runner.tuned(sens) is tracking.TUNED[name]
    assert tracking.TUNED["miluv"].offset_tau > 0
    with pytest.raises(ValueError, match="unknown Sensing.kind 'ideal'"):
        runner.tuned(estimators.Sensing("ideal"))
