"""Tests of ``jaxuwb.estimation.tracking.runner``: the tracking filter against filterpy's EKF (float64), the
numpy path against the JAX one, and the estimator over the simulator's own tracks."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter

import jaxuwb as ju
from jaxuwb import evaluation
from jaxuwb.estimation import estimators, tracking
from jaxuwb.estimation.tracking import Tracker, runner
from jaxuwb.sim.scenarios import scenario

ANCHORS = np.asarray(ju.anchors.IS, np.float64)
UNGATED = Tracker(process_sigma=0.2, range_sigma=0.05)


@pytest.fixture(scope="module")
def tracks():
    """Simulated tracks with the robot moving (GEO-IS steering), paper ranging: 4 realizations each
    of a square and a circle, 30 s."""
    ctrl = evaluation.controller("GEO-IS")
    out = []
    for name in ("square", "circle"):
        r = evaluation.rollout(ctrl, scenario(name, 0.85), 4, seed=3)
        out.append(r)
    return out


def _track(r) -> estimators.Track:
    return estimators.Track(r.ranges, r.valid, r.command, jnp.full(r.ranges.shape[0], 0.1, jnp.float32))


def filterpy_run(z, command, t_s, config: Tracker) -> np.ndarray:
    """One track through filterpy's ExtendedKalmanFilter, fed the same transition, noise and start."""
    p = config.params()
    p64 = tracking.TrackerParams(*(float(v) for v in p))
    mean0, cov0 = tracking.fix(z[0], ANCHORS, p64, 1, np)
    f = ExtendedKalmanFilter(dim_x=4, dim_z=len(ANCHORS))
    f.x = mean0.reshape(4, 1).copy()
    f.P = cov0.copy()
    f.R = np.eye(len(ANCHORS)) * p64.range_sigma**2
    f.B = np.eye(4)

    def hx(x):
        return np.linalg.norm(x[:2, 0] - ANCHORS, axis=-1).reshape(-1, 1)

    def jac(x):
        diff = x[:2, 0] - ANCHORS
        return np.concatenate([diff / np.linalg.norm(diff, axis=-1, keepdims=True), np.zeros_like(diff)], -1)

    means = [f.x[:, 0].copy()]
    for k in range(1, len(z)):
        v, w = command[k]
        d = np.array([v * t_s, 0.0])
        f.F, b = tracking.transition(d, w * t_s, t_s, 1, np)
        f.Q = tracking.process_noise(f.F @ f.x[:, 0] + b, d, w * t_s, t_s, p64, np)
        f.predict(u=b.reshape(4, 1))
        f.update(z[k].reshape(-1, 1), jac, hx)
        means.append(f.x[:, 0].copy())
    return np.array(means)


def test_ungated_filter_matches_filterpy_over_whole_episodes(tracks):
    for r in tracks:
        run = runner.run(_track(r), ANCHORS, UNGATED)
        z, cmd = np.asarray(r.ranges, np.float64), np.asarray(r.command, np.float64)
        for i in range(z.shape[0]):
            ref = filterpy_run(z[i], cmd[i], 0.1, UNGATED)
            err = np.abs(np.asarray(run.mean[i], np.float64) - ref)
            assert err[:, :2].max() <= 1e-4, err[:, :2].max()  # metres, every step of 301
            assert err[:, 2:].max() <= 1e-3  # m/s


@pytest.mark.slow
@pytest.mark.parametrize(
    "config, sensing",
    [
        (UNGATED, estimators.Sensing()),
        (runner.TUNED["realistic"], estimators.Sensing("realistic", True)),
        (Tracker(motion="imm", gate=6.635, reset_after=3), estimators.Sensing("realistic", True)),
        (Tracker(motion="imm", gate=6.635, reset_after=3, fix_gate=tracking.GATE2_99), estimators.Sensing()),
        (Tracker(motion="ca", shadow_bias=0.1, shadow_sigma=0.1), estimators.Sensing("realistic", False)),
        (Tracker(motion="imm", offset_sigma=0.05, gate=6.635), estimators.Sensing("realistic", True)),
        (
            Tracker(motion="imm-ct", offset_sigma=0.03, gate=6.635, reset_after=3),
            estimators.Sensing("realistic", False),
        ),
        (
            Tracker(
                motion="imm",
                offset_sigma=0.06,
                offset_tau=1.0,
                range_bias=0.04,
                gate=3.841,
                gate_long=1.0,
                reset_after=3,
            ),
            estimators.Sensing("realistic", True, correlated=True),
        ),
    ],
)
def test_numpy_filter_is_the_jax_filter(tracks, config, sensing):
    r = tracks[0]
    run = runner.run(_track(r), ANCHORS, config, sensing)
    static = runner.structure(config, sensing)
    z, valid, cmd = np.asarray(r.ranges, np.float64), np.asarray(r.valid), np.asarray(r.command, np.float64)
    p64 = tracking.TrackerParams(*(float(v) for v in config.params()))
    state = tracking.begin(z[:, 0], ANCHORS, p64, **config.shape, xp=np)
    means = [tracking.combine(state, np)[0]]
    for k in range(1, z.shape[1]):
        state, out = tracking.step(
            state,
            z[:, k],
            valid[:, k],
            cmd[:, k],
            0.1,
            ANCHORS,
            p64,
            **{k: v for k, v in static.items() if k not in config.shape},
        )
        means.append(out.mean)
    np.testing.assert_allclose(np.stack(means, 1)[..., :2], np.asarray(run.mean[..., :2]), atol=1e-4)


@pytest.mark.slow
def test_filter_beats_the_per_step_fix_and_reports_a_covariance():
    ctrl = evaluation.controller("AUL-IS")
    nl = evaluation.rollout(ctrl, scenario("line", 0.85), 32, seed=1)
    kf = evaluation.reestimate(ctrl, nl, "EKF")  # the same runs, the other estimator
    np.testing.assert_array_equal(np.asarray(nl.tag), np.asarray(kf.tag))
    assert float(kf.error.mean()) < 0.6 * float(nl.error.mean())
    cov = np.asarray(kf.covariance)
    assert cov.shape == (32, 301, 2, 2) and nl.covariance is None
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    by_kind = runner.run(nl.track(ctrl.env.t_s), ctrl.env.anchor_array, "paper")  # a kind names its tuning
    np.testing.assert_array_equal(np.asarray(by_kind.mean[..., :2]), np.asarray(kf.estimate))


def test_dropped_ranges_are_skipped_not_used():
    """A dropped range holds the last valid value in the range history; the filter must not use it."""
    rng = np.random.default_rng(0)
    t = 50
    z = np.tile(np.linalg.norm(np.array([0.8, 0.2]) - ANCHORS, axis=-1), (1, t, 1)) + rng.normal(0, 0.05, (1, t, 3))
    valid = np.ones((1, t, 3), bool)
    bad = z.copy()
    bad[0, 10:, 2] = 5.0  # anchor 2 reads garbage from step 10 on …
    valid[0, 10:, 2] = False  # … and is flagged as dropped
    track = estimators.Track(bad, valid, np.zeros((1, t, 2)), np.float32(0.1))
    good = estimators.Track(z, np.ones((1, t, 3), bool), np.zeros((1, t, 2)), np.float32(0.1))
    a = runner.run(track, ANCHORS, UNGATED)
    b = runner.run(good, ANCHORS, UNGATED)
    np.testing.assert_allclose(np.asarray(a.mean[0, :10]), np.asarray(b.mean[0, :10]), atol=1e-6)
    assert np.linalg.norm(np.asarray(a.mean[0, -1, :2]) - [0.8, 0.2]) < 0.1
    assert np.all(np.asarray(a.used[0, 10:]) == 2)


def test_gate_rejects_an_outlier():
    z = np.tile(np.linalg.norm(np.array([0.8, 0.0]) - ANCHORS, axis=-1), (1, 40, 1)).astype(np.float32)
    z[0, 30, 1] += 2.0  # a 2 m NLOS excess on one range
    track = estimators.Track(z, np.ones((1, 40, 3), bool), np.zeros((1, 40, 2)), np.float32(0.1))
    gated = runner.run(track, ANCHORS, Tracker(process_sigma=0.2, gate=tracking.GATE_99))
    plain = runner.run(track, ANCHORS, UNGATED)
    assert int(gated.used[0, 30]) == 2 and int(plain.used[0, 30]) == 3
    assert np.linalg.norm(np.asarray(gated.mean[0, 30, :2]) - [0.8, 0.0]) < 0.01
    assert np.linalg.norm(np.asarray(plain.mean[0, 30, :2]) - [0.8, 0.0]) > 0.05


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_long_gate_rejects_only_ranges_that_read_long(sign):
    """A range off by 1.8 σ of its innovation passes the two-sided χ²₀.₉₉(1) gate (2.58 σ); a long
    gate of 1 (1 σ) rejects it when it reads long and keeps it when it reads short, as multipath
    only adds."""
    z = np.tile(np.linalg.norm(np.array([0.8, 0.0]) - ANCHORS, axis=-1), (1, 40, 1)).astype(np.float32)
    two_sided = Tracker(process_sigma=0.2, gate=tracking.GATE_99)
    track = estimators.Track(z, np.ones((1, 40, 3), bool), np.zeros((1, 40, 2)), np.float32(0.1))
    s = float(np.sqrt(runner.run(track, ANCHORS, two_sided).cov[0, 29, 0, 0] + 0.05**2))  # about the innovation's σ
    z[0, 30, 1] += sign * 1.8 * s
    track = estimators.Track(z, np.ones((1, 40, 3), bool), np.zeros((1, 40, 2)), np.float32(0.1))
    one_sided = Tracker(process_sigma=0.2, gate=tracking.GATE_99, gate_long=1.0)
    assert int(runner.run(track, ANCHORS, two_sided).used[0, 30]) == 3
    assert int(runner.run(track, ANCHORS, one_sided).used[0, 30]) == (2 if sign > 0 else 3)


def _started_wrong(t: int = 12, drop: int | None = None) -> estimators.Track:
    """A still tag at (0.8, 0.2) m whose first reading is of another place, (−0.5, −0.6) m (a
    wrong start, as a mirror fix gives); ``drop``: from that step on, anchor 2's range is lost."""
    rng = np.random.default_rng(1)
    z = np.tile(np.linalg.norm(np.array([0.8, 0.2]) - ANCHORS, axis=-1), (1, t, 1)) + rng.normal(0, 0.01, (1, t, 3))
    z[0, 0] = np.linalg.norm(np.array([-0.5, -0.6]) - ANCHORS, axis=-1)
    valid = np.ones((1, t, 3), bool)
    if drop is not None:
        valid[0, drop:, 2] = False
    return estimators.Track(z.astype(np.float32), valid, np.zeros((1, t, 2)), np.float32(0.1))


def test_a_filter_started_wrong_restarts_once_the_fixes_disagree_with_it():
    """With ``fix_gate``, a reading whose own fix lies outside the filter's region counts towards
    ``reset_after``: three such readings in a row restart the filter on the fix. Without it, the
    ungated filter keeps its wrong start's trace, and never restarts."""
    checked = Tracker(process_sigma=0.02, range_sigma=0.01, reset_after=3, fix_gate=tracking.GATE2_999)
    plain = Tracker(process_sigma=0.02, range_sigma=0.01, reset_after=3)
    a, b = (runner.run(_started_wrong(), ANCHORS, c) for c in (checked, plain))
    np.testing.assert_array_equal(np.nonzero(np.asarray(a.reset[0]))[0], [3])
    assert not np.asarray(b.reset).any()
    assert np.linalg.norm(np.asarray(a.mean[0, 3, :2]) - [0.8, 0.2]) < 0.03  # restarted on the fix
    assert np.linalg.norm(np.asarray(b.mean[0, 3, :2]) - [0.8, 0.2]) > 0.1
    # a reading with a dropped range holds a stale value: its fix is not a witness
    c = runner.run(_started_wrong(drop=1), ANCHORS, checked)
    assert not np.asarray(c.reset).any()
    # the distance is the χ²(2) statistic: identity covariances halve the squared offset
    d2 = tracking.fix_distance(np.array([0.0, 0.0]), np.eye(2), np.array([1.0, 2.0]), np.eye(2))
    np.testing.assert_allclose(d2, 5.0 / 2.0)


def test_bad_input_is_a_clear_error():
    with pytest.raises(ValueError, match="Tracker.range_sigma"):
        Tracker(range_sigma=0.0)
    with pytest.raises(ValueError, match="Tracker.gate"):
        Tracker(gate=-1.0)
    with pytest.raises(ValueError, match="Tracker.fix_gate"):
        Tracker(fix_gate=float("nan"))
    track = estimators.Track(np.zeros((2, 3)), np.ones((2, 3), bool), np.zeros((2, 2)), 0.1)
    with pytest.raises(ValueError, match="unknown filter tuning 'ekf'"):
        runner.run(track, ANCHORS, "ekf")
    with pytest.raises(ValueError, match="config must be a Tracker or a ranging kind"):
        runner.run(track, ANCHORS, 0.05)
    with pytest.raises(ValueError, match="collinear"):
        runner.run(track, [[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]], UNGATED)
    with pytest.raises(ValueError, match=r"track.ranges must be \(\.\.\., T >= 1, 3\)"):
        runner.run(estimators.Track(np.zeros((2, 4)), np.ones((2, 4), bool), np.zeros((2, 2)), 0.1), ANCHORS, UNGATED)
    with pytest.raises(ValueError, match="unknown Sensing.kind 'sonar'"):  # refused where it is named
        runner.tuned(estimators.Sensing("sonar"))


@pytest.mark.slow
def test_four_anchors_with_offset_states_and_a_body():
    """N = 4 anchors (the square robot file's layout), offset states, the body model and sequential
    ranging: the numpy and JAX filters agree, and the filter beats the per-step fix."""
    ctrl = evaluation.controller("GEO-SQ", "realistic")
    r = evaluation.rollout(ctrl, scenario("circle", 0.85), 2, seed=2)
    sens = evaluation.sensing(ctrl.env)
    config = Tracker(motion="imm", gate=tracking.GATE_99, offset_sigma=0.03, shadow_bias=0.05, shadow_sigma=0.1)
    a = np.asarray(ctrl.env.anchor_array)
    run = runner.run(_track(r), a, config, sens)
    assert run.mean.shape == (2, 301, 4 + 4)  # position, velocity, one offset per anchor
    p64 = tracking.TrackerParams(*(float(v) for v in config.params()))
    state = tracking.initial_imm(np.asarray(r.ranges[:, 0], np.float64), a, p64, np, True)
    static = {k: v for k, v in runner.structure(config, sens).items() if k not in config.shape}
    for k in range(1, 151):  # the first half of the episode: every structure is exercised by then
        state, out = tracking.step(
            state,
            np.asarray(r.ranges[:, k], np.float64),
            np.asarray(r.valid[:, k]),
            np.asarray(r.command[:, k], np.float64),
            0.1,
            a,
            p64,
            **static,
        )
    np.testing.assert_allclose(out.mean[:, :2], np.asarray(run.mean[:, 150, :2]), atol=1e-4)
    err = np.linalg.norm(np.asarray(run.mean[..., :2]) - np.asarray(r.tag), axis=-1).mean()
    assert err < float(r.error.mean())


def test_the_benchmarks_bare_floor_is_the_same_filter():
    """``benchmarks.tracking.bare_filter``, the cost floor the docs quote, computes this filter's
    estimates (float32 order of operations aside)."""
    from benchmarks import tracking as bench

    z, cmd, tag = bench.make_tracks(16)
    p64 = tracking.TrackerParams(*(float(v) for v in bench.CONFIG.params()))
    m0, p0 = (jnp.asarray(x, jnp.float32) for x in tracking.fix(z[:, 0], ANCHORS, p64, 1, np))
    f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    bare = np.asarray(bench.bare_filter(f32(z), f32(cmd), f32(ANCHORS), m0, p0))
    track = estimators.Track(f32(z), np.ones(z.shape, bool), f32(cmd), np.float32(0.1))
    ours = np.asarray(runner.run(track, ANCHORS, bench.CONFIG).mean[..., :2])
    assert np.median(np.abs(bare - ours)) < 1e-4 and np.abs(bare - ours).max() < 5e-3
