"""The ranging-model fit: the shipped fitted model is the fit of the fixture, the fit recovers
known numbers, and the fitted model reproduces what the real ranges show."""

import dataclasses

import jax
import numpy as np
import pytest

from jaxuwb.commands import fit_ranging
from jaxuwb.sensing import fitting
from jaxuwb.sensing.noise import MILUV, NOISE_MODELS, RealisticNoise
from tests.helpers import ROOT

DATA = ROOT / "data" / "miluv" / "range_data.csv"


@pytest.fixture(scope="module")
def log():
    return fitting.load_log(DATA)


@pytest.fixture(scope="module")
def fit(log):
    return fitting.fit(log)


def test_fixture_is_the_trimmed_log_with_its_licence(log):
    assert len(log.t) == 1052
    assert np.all(log.initiator >= 10) and np.all(log.responder >= 10)  # tag-to-tag links only
    assert 1.4 < log.true.min() and log.true.max() < 5.4
    assert "MIT License" in (DATA.parent / "LICENSE").read_text()


@pytest.mark.slow
def test_shipped_model_is_the_fit_of_the_fixture(fit):
    assert fit_ranging.shipped_mismatches(fit) == []
    assert fit.links == 12 and fit.rows == 1052
    # what the data show, in the fit's own terms: a few cm long, slowly varying, a bursty positive tail
    assert 0.02 < fit.bias < 0.08
    assert fit.drift_tau > 1.0 and fit.drift_sigma > fit.sigma
    assert 0.3 < fit.persistence < 0.8
    assert not fit.distance_term  # the model gets no distance-dependent bias: the data support none


@pytest.mark.slow
def test_fit_recovers_known_numbers_from_a_long_synthetic_log():
    rng = np.random.default_rng(5)
    links, per = 30, 200
    t = np.concatenate([np.sort(rng.uniform(0, 0.35 * per, per)) for _ in range(links)])
    a = np.repeat(np.arange(links), per) + 10
    true = np.repeat(rng.uniform(1.5, 5.0, links), per) + 0.2 * np.sin(t)
    power = rng.normal(-88.0, 5.0, t.shape)
    known = RealisticNoise(
        sigma=0.03,
        bias_scale=0.0,
        offset_sigma=0.05,
        outlier_prob=0.0,
        bias=0.06,
        drift_sigma=0.05,
        drift_tau=2.0,
        burst_prob=0.15,
        burst_mean=0.25,
        burst_tau=0.6,
    )
    base = fitting.RangeLog(t, a, np.full_like(a, 99), true, true, power)
    err = fitting.simulate_log(base, known, jax.random.PRNGKey(1), 1)[0]
    got = fitting.fit(dataclasses.replace(base, measured=true + err), bootstrap=100, replicas=20)
    assert got.bias == pytest.approx(known.bias, abs=0.02)  # 30 links: the offsets alone give ±0.9 cm
    assert got.offset_sigma == pytest.approx(known.offset_sigma, rel=0.35)
    assert np.hypot(got.sigma, got.drift_sigma) == pytest.approx(np.hypot(known.sigma, known.drift_sigma), rel=0.2)
    assert got.burst_prob == pytest.approx(known.burst_prob, abs=0.05)
    assert got.burst_mean == pytest.approx(known.burst_mean, rel=0.25)
    assert known.drift_tau / 2.5 < got.drift_tau < known.drift_tau * 2.5
    assert known.burst_tau / 1.8 < got.burst_tau < known.burst_tau * 1.8
    assert not got.power_term and not got.distance_term  # neither is in the synthetic errors


@pytest.mark.slow
def test_fitted_model_reproduces_the_data_and_realistic_does_not(log, fit):
    rows, _ = fit_ranging.compare(log, fit, replicas=60, seed=0)
    data, miluv, realistic = rows
    assert miluv["robust_sigma_cm"] == pytest.approx(data["robust_sigma_cm"], rel=0.15)
    assert miluv["above_30cm_pct"] == pytest.approx(data["above_30cm_pct"], abs=2.0)
    assert miluv["p95_cm"] == pytest.approx(data["p95_cm"], abs=6.0)
    assert miluv["tail_persistence"] == pytest.approx(data["tail_persistence"], abs=0.1)
    assert miluv["beyond_2m_pct"] < 0.05 and data["beyond_2m_pct"] == 0.0
    # the reading of the white model: tail too light, gross outliers too heavy, no persistence
    assert realistic["above_30cm_pct"] < data["above_30cm_pct"] / 2
    assert realistic["beyond_2m_pct"] > 0.1
    assert realistic["tail_persistence"] < 0.2


def test_link_error_step_keeps_the_stationary_law_and_its_correlation():
    from jaxuwb.sensing import ranging

    p = MILUV.params()
    n, steps, t_s = 20000, 12, 0.1
    key = jax.random.PRNGKey(0)
    u0 = jax.random.uniform(key, (4 * n,))
    _, _, state = ranging.episode(u0, MILUV, p, n)
    start = np.asarray(state)
    for k in range(steps):
        u = jax.random.uniform(jax.random.fold_in(key, k + 1), (3, n))
        state = ranging.link_error_step(state, u, p, t_s)
    end = np.asarray(state)
    lag = steps * t_s
    for x in (start[0], end[0]):
        assert np.std(x) == pytest.approx(MILUV.drift_sigma, rel=0.03)
    assert np.corrcoef(start[0], end[0])[0, 1] == pytest.approx(np.exp(-lag / MILUV.drift_tau), abs=0.03)
    on0, on1 = start[1] > 0, end[1] > 0
    assert on0.mean() == pytest.approx(MILUV.burst_prob, abs=0.015)
    assert on1.mean() == pytest.approx(MILUV.burst_prob, abs=0.015)
    e = np.exp(-lag / MILUV.burst_tau)
    assert (on0 & on1).sum() / on0.sum() == pytest.approx(MILUV.burst_prob + (1 - MILUV.burst_prob) * e, abs=0.03)
    assert np.mean(end[1][on1]) == pytest.approx(MILUV.burst_mean, rel=0.06)
    after = np.asarray(ranging.link_error_step(state, jax.random.uniform(jax.random.fold_in(key, 99), (3, n)), p, t_s))
    kept = on1 & (after[1] > 0)
    assert kept.sum() > 0.7 * on1.sum() and np.array_equal(after[1][kept], end[1][kept])  # a burst holds its size


def test_correlated_model_is_structure_and_a_white_one_keeps_its_stream():
    from jaxuwb.sensing import ranging

    white = RealisticNoise()
    assert not white.correlated and not white.extended
    assert white.params().drift_sigma is None and len(jax.tree.leaves(white.params())) == 10
    assert ranging.step_uniforms(white, 3) == 18 and ranging.step_uniforms(MILUV, 3) == 27
    assert ranging.episode_uniforms(white, 3) == 3 and ranging.episode_uniforms(MILUV, 3) == 12
    assert MILUV.skeleton() != white.skeleton()
    assert dataclasses.replace(MILUV, sigma=0.2).skeleton() == MILUV.skeleton()
    assert NOISE_MODELS["miluv"] is MILUV


@pytest.mark.parametrize(
    "field, value",
    [("burst_prob", 1.0), ("burst_prob", -0.1), ("drift_tau", 0.0), ("burst_tau", -1.0), ("drift_sigma", -0.01)]
    + [("bias", float("nan")), ("burst_mean", float("inf"))],
)
def test_bad_correlated_numbers_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        RealisticNoise(**{field: value})


def test_bad_logs_get_clear_errors(tmp_path, log, capsys):
    short = tmp_path / "short.csv"
    short.write_text("timestamp,from_id,to_id,gt_range\n0,10,20,1.0\n")
    with pytest.raises(ValueError, match="missing columns"):
        fitting.load_log(short)
    with pytest.raises(ValueError, match="finite"):
        fitting.fit(dataclasses.replace(log, measured=np.where(np.arange(1052) == 7, np.nan, log.measured)))
    with pytest.raises(ValueError, match="links"):
        few = slice(0, 30)
        fitting.fit(fitting.RangeLog(*(getattr(log, f.name)[few] for f in dataclasses.fields(log))))
    with pytest.raises(SystemExit) as e:
        fit_ranging.main(["--data", str(tmp_path / "absent.csv"), "--out", str(tmp_path / "o")])
    assert e.value.code == 2 and "--data" in capsys.readouterr().err and not (tmp_path / "o").exists()


def _damaged(tmp_path, name: str, edit):
    """The fixture log with ``edit`` applied to its data rows (a list of lists of strings)."""
    lines = DATA.read_text().splitlines()
    header, rows = lines[0], [r.split(",") for r in lines[1:]]
    rows = edit(header.split(","), rows)
    path = tmp_path / f"{name}.csv"
    path.write_text("\n".join([header, *(",".join(r) for r in rows)]) + "\n")
    return path


def _set(column: str, value: str, row: int = 5):
    def edit(header, rows):
        rows[row][header.index(column)] = value
        return rows

    return edit


@pytest.mark.parametrize(
    "name, edit, says",
    [
        ("nan", _set("range_raw", "nan"), "finite"),
        ("inf", _set("fpp1", "inf"), "finite"),
        ("negative", _set("gt_range", "-1.0"), "positive"),
        ("two-rows", lambda h, rows: rows[:2], "links"),
        (
            "one-link",
            lambda h, rows: [
                r
                for r in rows
                if r[h.index("from_id")] == rows[0][h.index("from_id")]
                and r[h.index("to_id")] == rows[0][h.index("to_id")]
            ],
            "links",
        ),
        ("huge", lambda h, rows: rows * (fitting.MAX_LOG_ROWS // len(rows) + 1), "at most"),
    ],
)
def test_a_log_the_fit_cannot_use_is_refused_before_out_is_claimed(tmp_path, name, edit, says, capsys):
    data = _damaged(tmp_path, name, edit)
    with pytest.raises(SystemExit) as e:
        fit_ranging.main(["--data", str(data), "--replicas", "2", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]  # argparse's usage, then one error line
    assert e.value.code == 2 and "fit_ranging: error:" in last and says in last and "Traceback" not in err
    assert not (tmp_path / "o").exists()
