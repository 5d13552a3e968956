"""Fit a :class:`~jaxuwb.sensing.noise.RealisticNoise` to logged ranges with ground truth.

The error of each range, e = measured − true (m), is modelled per link (one initiator/responder
pair, i.e. one anchor–tag pair on a robot) as

    e = b + c_link + g_link(t) + w + x,

with b a constant bias, c_link ~ N(0, offset_sigma²) constant per link, g a first-order
Gauss–Markov drift (stationary std drift_sigma, correlation time drift_tau), w ~ N(0, sigma²)
white, and x ≥ 0 a positive tail that comes in bursts: a two-state Markov chain on a fraction
``burst_prob`` of the time (correlation time ``burst_tau``), holding an Exponential excess of
mean ``burst_mean`` while on. The fit, in five documented steps:

1. **Links**: each link's median error; b is their mean (plus step 2's core location), and
   offset_sigma their spread less the medians' own sampling spread.
2. **Marginal** (residuals r = e − link median): maximum likelihood of a Gaussian core
   N(μ, σ_core²) mixed with the core convolved with the Exponential tail (an exponentially
   modified Gaussian), by BFGS on unconstrained parameters.
3. **Time correlation**: the robust variogram of the core residuals within each link,
   γ(Δ) = ½·E[(r(t + Δ) − r(t))²] at lags of 1…``max_lag`` samples, against
   s_w² + s_g²·(1 − exp(−Δ/τ)) (a grid over τ, non-negative least squares for s_w², s_g²).
   The variogram gives the split and τ; the marginal's σ_core² fixes the total:
   sigma² = σ_core²·s_w²/(s_w² + s_g²), drift_sigma² = σ_core²·s_g²/(s_w² + s_g²).
4. **Bias against received power and against distance**: the core residuals regressed on the
   first-path power (dBm) and, separately, on log10 of the true distance, each with a bootstrap
   over links for the slope's 95 % interval. A term is *supported* where that interval excludes
   zero and the effect over the data's 5–95 % span exceeds 1 cm (:attr:`RangeFit.power_term`,
   :attr:`RangeFit.distance_term`). The simulator has geometry, not received power: it gets a
   distance-dependent bias only if the distance term is supported. A power term that the
   distance does not explain is the antennas' orientation, which varies slowly per link: the
   offsets and the drift of steps 1 and 3 already carry its variance.
5. **How long a burst lasts** (indirect inference): the data's P(a link's next range is in the
   tail | this one is), the tail being r > μ + 3σ_core, against the same statistic of the
   fitted model simulated at the log's own times and links (:func:`simulate_log`), over a log
   grid of ``burst_tau``; the closest wins.

numpy for the statistics, JAX (``jax.scipy``) for the likelihood.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.optimize import minimize
from jax.scipy.special import log_ndtr

from jaxuwb.sensing import ranging
from jaxuwb.sensing.noise import CORRELATED_DRAWS, EXTENDED_FIELDS, RealisticNoise
from jaxuwb.sensing.range_log import MAX_LOG_ROWS, RangeLog, check_log, link_ids, load_log  # noqa: F401 — re-exported

MAD_TO_SIGMA = 1.4826  # a Gaussian's σ per median absolute deviation


@dataclasses.dataclass(frozen=True)
class RangeFit:
    """The fitted numbers (m, s, dB) and the evidence behind them; see the module docstring."""

    bias: float
    offset_sigma: float
    sigma: float
    drift_sigma: float
    drift_tau: float
    burst_prob: float
    burst_mean: float
    burst_tau: float
    persistence: float
    core_location: float
    core_sigma: float
    variogram_lag_s: tuple[float, ...]
    variogram_m2: tuple[float, ...]
    power_slope_m_per_db: float
    power_slope_ci: tuple[float, float]
    power_span_db: float
    distance_slope_m_per_decade: float
    distance_slope_ci: tuple[float, float]
    distance_span_decades: float
    links: int
    rows: int

    @staticmethod
    def _supported(slope: float, ci: tuple[float, float], span: float) -> bool:
        return (ci[0] > 0 or ci[1] < 0) and abs(slope) * span > 0.01

    @property
    def power_term(self) -> bool:
        """Whether the data support a power-dependent bias (the rule of step 4)."""
        return self._supported(self.power_slope_m_per_db, self.power_slope_ci, self.power_span_db)

    @property
    def distance_term(self) -> bool:
        """Whether the data support a distance-dependent bias (the rule of step 4)."""
        return self._supported(self.distance_slope_m_per_decade, self.distance_slope_ci, self.distance_span_decades)


def robust_sigma(x: np.ndarray) -> float:
    """σ from the median absolute deviation (a Gaussian's σ; insensitive to a tail)."""
    x = np.asarray(x, np.float64)
    return float(MAD_TO_SIGMA * np.median(np.abs(x - np.median(x))))


def _emg_mixture_nll(theta, r):
    """Negative log-likelihood of (1 − q)·N(μ, σ²) + q·(N(μ, σ²) ∗ Exponential(mean m))."""
    mu, log_s, logit_q, log_m = theta
    s, m = jnp.exp(log_s), jnp.exp(log_m)
    q = jax.nn.sigmoid(logit_q)
    z = (r - mu) / s
    log_core = -0.5 * z * z - log_s - 0.5 * math.log(2 * math.pi)
    lam = 1.0 / m
    log_tail = jnp.log(lam) + lam * (mu - r) + 0.5 * (lam * s) ** 2 + log_ndtr(z - lam * s)
    return -jnp.mean(jnp.logaddexp(jnp.log1p(-q) + log_core, jnp.log(q) + log_tail))


def fit_marginal(r: np.ndarray) -> tuple[float, float, float, float]:
    """``(μ, σ_core, q, m)`` of the core-plus-tail mixture by maximum likelihood (step 2)."""
    r64 = np.asarray(r, np.float64)
    start = jnp.asarray([np.median(r64), np.log(robust_sigma(r64)), -3.0, np.log(0.2)], jnp.float32)
    res = minimize(_emg_mixture_nll, start, args=(jnp.asarray(r64, jnp.float32),), method="BFGS")
    mu, log_s, logit_q, log_m = (float(v) for v in res.x)
    if not np.all(np.isfinite(np.asarray(res.x))):
        raise ValueError("the tail fit did not converge (non-finite parameters)")
    return mu, math.exp(log_s), 1.0 / (1.0 + math.exp(-logit_q)), math.exp(log_m)


def variogram(t: np.ndarray, r: np.ndarray, link: np.ndarray, core: np.ndarray, max_lag: int):
    """The robust variogram (lag Δ s, γ m²) of ``r`` within links at lags of 1…``max_lag``
    samples, over pairs where both samples are ``core``: γ = (1.4826·MAD(Δr))²/2."""
    lags, gammas = [], []
    order = np.lexsort((t, link))
    t, r, link, core = t[order], r[order], link[order], core[order]
    for k in range(1, max_lag + 1):
        same = link[k:] == link[:-k]
        ok = same & core[k:] & core[:-k]
        d = r[k:][ok] - r[:-k][ok]
        lags.append(float(np.mean((t[k:] - t[:-k])[ok])))
        gammas.append(0.5 * (MAD_TO_SIGMA * float(np.median(np.abs(d)))) ** 2)
    return np.asarray(lags), np.asarray(gammas)


def fit_variogram(lags: np.ndarray, gammas: np.ndarray) -> tuple[float, float, float]:
    """``(s_w², s_g², τ)`` of γ(Δ) = s_w² + s_g²(1 − exp(−Δ/τ)) by least squares (step 3):
    a log grid over τ, non-negative least squares for the two variances at each."""
    best = (np.inf, 0.0, 0.0, 1.0)
    for tau in np.geomspace(0.05, 200.0, 801):
        a = np.stack([np.ones_like(lags), 1.0 - np.exp(-lags / tau)], -1)
        coef = np.linalg.lstsq(a, gammas, rcond=None)[0]
        if coef.min() < 0:  # the best non-negative fit has one term at 0: try each
            cands = [np.array([max(np.mean(gammas), 0.0), 0.0])]
            col = a[:, 1]
            cands.append(np.array([0.0, max(col @ gammas / (col @ col), 0.0)]))
            coef = min(cands, key=lambda c: np.sum((a @ c - gammas) ** 2))
        err = float(np.sum((a @ coef - gammas) ** 2))
        if err < best[0]:
            best = (err, float(coef[0]), float(coef[1]), float(tau))
    return best[1], best[2], best[3]


def fit(log: "RangeLog", max_lag: int = 10, bootstrap: int = 2000, seed: int = 0, replicas: int = 100) -> RangeFit:
    """Fit the model of the module docstring to a :class:`RangeLog`, with variogram lags of up
    to ``max_lag`` samples, ``bootstrap`` resamples for the slopes' intervals and ``replicas``
    simulated logs per step-5 candidate. Deterministic for a ``seed``."""
    check_log(log, max_lag)
    t, error, power, true = (np.asarray(x, np.float64) for x in (log.t, log.error, log.power, log.true))
    link = link_ids(np.asarray(log.initiator), np.asarray(log.responder))
    names, inverse, counts = np.unique(link, return_inverse=True, return_counts=True)
    medians = np.array([np.median(error[inverse == i]) for i in range(len(names))])
    r = error - medians[inverse]
    mu, s_core, q, m = fit_marginal(r)
    # a link median's own sampling variance, ≈ (π/2)·σ²/n for a Gaussian
    sampling = float(np.mean(0.5 * math.pi * s_core**2 / counts))
    offset_sigma = math.sqrt(max(float(np.var(medians, ddof=1)) - sampling, 0.0))
    core = np.abs(r - mu) < 2.5 * s_core
    lags, gammas = variogram(t, r, link, core, max_lag)
    s_w2, s_g2, tau = fit_variogram(lags, gammas)
    share = s_g2 / (s_w2 + s_g2) if s_w2 + s_g2 > 0 else 0.0
    slope, ci, span = _slope(r[core], power[core], inverse[core], len(names), bootstrap, seed)
    d_slope, d_ci, d_span = _slope(r[core], np.log10(true[core]), inverse[core], len(names), bootstrap, seed)
    model = RealisticNoise(
        sigma=s_core * math.sqrt(1.0 - share),
        bias_scale=0.0,
        offset_sigma=offset_sigma,
        outlier_prob=0.0,
        bias=float(np.mean(medians) + mu),
        drift_sigma=s_core * math.sqrt(share),
        drift_tau=tau,
        burst_prob=min(q, 0.99),
        burst_mean=m,
    )
    threshold = mu + 3.0 * s_core
    seen = persistence(t, r, link, threshold)
    burst_tau = _burst_tau(log, model, threshold, seen, seed, replicas)
    return RangeFit(
        bias=model.bias,
        offset_sigma=offset_sigma,
        sigma=model.sigma,
        drift_sigma=model.drift_sigma,
        drift_tau=tau,
        burst_prob=model.burst_prob,
        burst_mean=m,
        burst_tau=burst_tau,
        persistence=seen,
        core_location=mu,
        core_sigma=s_core,
        variogram_lag_s=tuple(float(x) for x in lags),
        variogram_m2=tuple(float(x) for x in gammas),
        power_slope_m_per_db=slope,
        power_slope_ci=ci,
        power_span_db=span,
        distance_slope_m_per_decade=d_slope,
        distance_slope_ci=d_ci,
        distance_span_decades=d_span,
        links=len(names),
        rows=len(t),
    )


def _slope(r, power, link, n_links: int, bootstrap: int, seed: int):
    """The least-squares slope of ``r`` on ``power`` (m per unit), its 95 % bootstrap interval
    over links, and the regressor's 5–95 % span (step 4)."""

    def slope(idx):
        p, y = power[idx], r[idx]
        p = p - p.mean()
        return float(p @ (y - y.mean()) / (p @ p))

    members = [np.flatnonzero(link == i) for i in range(n_links)]
    rng = np.random.default_rng(seed)
    draws = [slope(np.concatenate([members[j] for j in rng.integers(0, n_links, n_links)])) for _ in range(bootstrap)]
    lo, hi = np.percentile(draws, [2.5, 97.5])
    span = float(np.subtract(*np.percentile(power, [95, 5])))
    return slope(np.arange(len(r))), (float(lo), float(hi)), span


def tail_stats(error: np.ndarray) -> dict[str, float]:
    """Summary statistics of range errors (m) about their median: robust σ, the fraction above
    +0.30 m, the 95th percentile and the fraction beyond 2 m — how the model is held to the data."""
    e = np.asarray(error, np.float64)
    d = e - np.median(e)
    return dict(
        robust_sigma=robust_sigma(e),
        above_30cm=float(np.mean(d > 0.30)),
        p95=float(np.percentile(d, 95)),
        beyond_2m=float(np.mean(np.abs(d) > 2.0)),
    )


def simulate_log(log: RangeLog, noise, key: jax.Array, replicas: int) -> np.ndarray:
    """Range errors (replicas, rows) m that ``noise`` (a :class:`~jaxuwb.sensing.noise.RealisticNoise`,
    white or correlated) gives at the log's own times, links and true ranges, in line of sight:
    each replica draws its own link offsets and correlated errors, and each link's state
    advances by the time since that link's last range. One ``lax.scan`` over the time-ordered
    rows, vmapped over replicas."""
    order = np.argsort(log.t, kind="stable")
    _, idx = np.unique(link_ids(log.initiator, log.responder)[order], return_inverse=True)
    params = _correlated_params(noise)
    err = _simulate(
        params,
        jax.random.split(key, replicas),
        jnp.asarray(log.t[order], jnp.float32),
        jnp.asarray(log.true[order], jnp.float32),
        jnp.asarray(idx, jnp.int32),
        int(idx.max()) + 1,
    )
    out = np.empty((replicas, len(order)), np.float64)
    out[:, order] = np.asarray(err, np.float64)
    return out


def _correlated_params(noise):
    """``noise``'s numbers with every :data:`~jaxuwb.sensing.noise.EXTENDED_FIELDS` entry set (a
    white model's at their defaults), so that one program simulates white and correlated models."""
    p = noise.params()
    base = ranging.RealisticNoise()
    full = {f: jnp.float32(getattr(base, f) if getattr(p, f) is None else getattr(p, f)) for f in EXTENDED_FIELDS}
    return dataclasses.replace(p, **full)


#: the structure :func:`_simulate` runs every model under: correlated errors (their numbers may be 0)
_CORRELATED = RealisticNoise(drift_sigma=0.01)


@functools.partial(jax.jit, static_argnames="n_links")
def _simulate(params, keys, t, true, idx, n_links: int):
    def one(k):
        k_start, k_rows = jax.random.split(k)
        u0 = jax.random.uniform(k_start, (ranging.episode_uniforms(_CORRELATED, n_links),))
        offsets, _, link_error = ranging.episode(u0, _CORRELATED, params, n_links)
        u = jax.random.uniform(k_rows, (t.shape[0], ranging.RealisticNoise.draws + CORRELATED_DRAWS))

        def row(carry, xs):
            state, last = carry
            ti, di, li, ui = xs
            mine = state[:, li][:, None]
            moved = ranging.link_error_step(mine, ui[ranging.RealisticNoise.draws :, None], params, ti - last[li])
            mine = jnp.where(jnp.isfinite(last[li]), moved, mine)
            m, _ = ranging.perturb_realistic(
                ui[: ranging.RealisticNoise.draws, None],
                di[None],
                jnp.zeros(1, bool),
                offsets[li][None],
                params,
                mine[0] + mine[1],
            )
            return (state.at[:, li].set(mine[:, 0]), last.at[li].set(ti)), m[0] - di

        start = (link_error, jnp.full(n_links, jnp.inf, jnp.float32))
        return jax.lax.scan(row, start, (t, true, idx, u))[1]

    return jax.vmap(one)(keys)


def link_residuals(log: RangeLog, error: np.ndarray | None = None) -> np.ndarray:
    """``error`` (default: the log's) less each link's median error."""
    e = log.error if error is None else np.asarray(error)
    _, inverse = np.unique(link_ids(log.initiator, log.responder), return_inverse=True)
    medians = np.array([np.median(e[inverse == i]) for i in range(inverse.max() + 1)])
    return e - medians[inverse]


def _burst_tau(log: RangeLog, model, threshold: float, seen: float, seed: int, replicas: int = 100) -> float:
    """Step 5: the ``burst_tau`` whose simulated tail persistence is closest to ``seen``."""
    link = link_ids(log.initiator, log.responder)
    key = jax.random.PRNGKey(seed)
    best = (np.inf, 1.0)
    for tau in np.geomspace(0.05, 20.0, 41):
        sims = simulate_log(log, dataclasses.replace(model, burst_tau=float(tau)), key, replicas)
        stat = np.mean([persistence(log.t, link_residuals(log, e), link, threshold) for e in sims])
        if abs(stat - seen) < best[0]:
            best = (abs(stat - seen), float(tau))
    return best[1]


def persistence(t: np.ndarray, r: np.ndarray, link: np.ndarray, threshold: float) -> float:
    """P(a link's next range is above ``threshold`` | this one is): how long the tail lasts."""
    order = np.lexsort((t, link))
    above, link = r[order] > threshold, link[order]
    same = link[1:] == link[:-1]
    first = above[:-1] & same
    return float(np.sum(first & above[1:]) / max(np.sum(first), 1))
