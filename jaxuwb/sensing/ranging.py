"""Simulated UWB range measurements from explicit uniforms (design §5, §11).

The models and their numbers are in :mod:`jaxuwb.sensing.noise`. Every draw here takes its
uniforms (or a key) from the caller, so the simulator controls its random stream; an env step
calls :func:`measure_step` once for all of a step's ranges, and a reset calls
:func:`episode` once for the episode's own numbers.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb.geometry import shadow
from jaxuwb.geometry.anchors import FOOTPRINT
from jaxuwb.geometry.shadow import SHADOW_MARGIN
from jaxuwb.sensing.noise import (
    BIAS_TABLE_M,
    CORRELATED_DRAWS,
    REALISTIC_FIELDS,
    RandomizedNoise,
    RangeNoise,
    RangeNoiseParams,
    RealisticNoise,
    RealisticNoiseParams,
)


def gauss(u: jax.Array) -> jax.Array:
    """N(0, 1) from uniforms in [0, 1) by jax.random.normal's own transform."""
    lo = np.nextafter(np.array(-1.0, u.dtype), np.array(0.0, u.dtype))
    return np.array(np.sqrt(2.0), u.dtype) * jax.lax.erf_inv(jnp.maximum(lo, u * (1.0 - lo) + lo))


def line_of_sight_blocked(
    p: jax.Array, anchors: jax.Array, footprint: tuple[float, float] = FOOTPRINT, margin: float = SHADOW_MARGIN
) -> jax.Array:
    """:func:`jaxuwb.geometry.shadow.line_of_sight_blocked` in JAX (the default body: the paper's footprint)."""
    return shadow.line_of_sight_blocked(p, anchors, footprint, margin, xp=jnp)


def perturb_realistic(
    u: jax.Array,
    ranges: jax.Array,
    blocked: jax.Array,
    offsets: jax.Array,
    noise: "RealisticNoise | RealisticNoiseParams",
    extra: jax.Array | float = 0.0,
) -> tuple[jax.Array, jax.Array]:
    """Realistic ranges from uniforms ``u`` (6, N) at true ``ranges`` (N,) with line-of-sight
    ``blocked`` (N,), the episode's per-anchor ``offsets`` (N,) and the anchors' current
    correlated error ``extra`` (N,) → (measured (N,) clipped at 0, valid (N,): False where the
    range was dropped). ``blocked`` may also be a weight in [0, 1] that scales the shadowing
    excess (a layout optimiser's smooth shadow, :func:`jaxuwb.geometry.shadow.shadow_weight`);
    a bool gives the same numbers as a weight of 0 or 1. ``noise``: a model (static numbers) or an
    :class:`RealisticNoiseParams` (traced, per episode)."""
    bias = noise.bias_scale * jnp.interp(
        ranges, jnp.asarray(BIAS_TABLE_M[0], jnp.float32), jnp.asarray(BIAS_TABLE_M[1], jnp.float32)
    )
    if noise.bias is not None:
        bias = bias + noise.bias
    bias = bias + extra
    sigma = noise.sigma + noise.sigma_short * jnp.exp(-ranges / noise.short_range)
    excess = _exponential
    out = ranges + bias + offsets + sigma * gauss(u[0])
    out = out + jnp.where(u[1] < noise.shadow_prob, excess(noise.shadow_mean, u[2]), 0.0) * blocked
    out = out + jnp.where(u[3] < noise.outlier_prob, excess(noise.outlier_mean, u[4]), 0.0)
    return jnp.maximum(out, 0.0), u[5] >= noise.dropout_prob


def true_ranges(p: jax.Array, anchors: jax.Array) -> jax.Array:
    """‖p − a_i‖ for tag positions ``p`` (..., 2) → (..., N), metres."""
    return jnp.linalg.norm(p[..., None, :] - anchors, axis=-1)


def draws_per_range(noise: "RangeNoise | RealisticNoise | RandomizedNoise") -> int:
    """Uniform draws each range needs: paper 1 (Gaussian), 3 with NLOS (Gaussian, hit, bias);
    realistic :attr:`RealisticNoise.draws`."""
    if isinstance(noise, RealisticNoise):
        return noise.step_draws
    if isinstance(noise, RandomizedNoise):
        return RandomizedNoise.draws
    return 3 if noise.nlos else 1


def perturb(u: jax.Array, ranges: jax.Array, noise: "RangeNoise | RangeNoiseParams") -> jax.Array:
    """Noisy ranges from uniforms ``u`` in [0, 1) of shape ``(draws_per_range(noise), *shape)``
    (1: Gaussian only; 3: with the NLOS excess); ``noise``: a model or its traced numbers.

    ``ranges`` (true, metres) broadcasts to ``shape``. The transforms are jax.random's own:
    N(0, 1) = √2·erfinv(2u − 1), Bernoulli = u < p, Exponential = −log1p(−u).
    """
    want = draws_per_range(noise) if isinstance(noise, RangeNoise) else u.shape[0]
    if u.shape[0] != want or want not in (1, 3):
        raise ValueError(f"perturb needs {want if want in (1, 3) else '1 or 3'} uniforms per range, got {u.shape[0]}")
    out = ranges + noise.sigma * gauss(u[0])
    if u.shape[0] == 3:
        out = out + jnp.where(u[1] < noise.nlos_prob, -noise.nlos_bias * jnp.log1p(-u[2]), 0.0)
    return jnp.maximum(out, 0.0)


def measure(key: jax.Array, ranges: jax.Array, noise: RangeNoise, shape: tuple[int, ...] | None = None) -> jax.Array:
    """Noisy ranges: ``ranges`` (true, metres) broadcast to ``shape`` plus noise, clipped at 0."""
    shape = jnp.shape(ranges) if shape is None else tuple(shape)
    dtype = jnp.result_type(ranges, jnp.float32)
    return perturb(jax.random.uniform(key, (draws_per_range(noise),) + shape, dtype), ranges, noise)


def realistic(noise) -> bool:
    """Structure: whether ``noise`` is a realistic or randomised model (vs the paper's)."""
    return isinstance(noise, (RealisticNoise, RandomizedNoise))


def step_uniforms(noise, n_anchors: int) -> int:
    """Uniforms one step's ranges to ``n_anchors`` anchors need under model ``noise``."""
    return draws_per_range(noise) * n_anchors


def correlated(noise) -> bool:
    """Structure: whether ``noise``'s errors carry a state from step to step (a drift or bursts)."""
    return isinstance(noise, RealisticNoise) and noise.correlated


def episode_uniforms(noise, n_anchors: int) -> int:
    """Uniforms a reset draws for the episode's own ranging numbers: the randomised model's
    parameters, the per-anchor offsets (none under the paper's model) and, with correlated
    errors, their start (the drift, the burst chain's state, a burst's size)."""
    if isinstance(noise, RandomizedNoise):
        return RandomizedNoise.n_params + n_anchors
    if isinstance(noise, RealisticNoise):
        return n_anchors * (1 + (CORRELATED_DRAWS if noise.correlated else 0))
    return 0


def episode(u: jax.Array, noise, params, n_anchors: int) -> tuple[jax.Array, jax.Array, jax.Array]:
    """An episode's own ranging numbers from :func:`episode_uniforms` uniforms ``u``:
    ``(offsets (N,) m, episode_noise (K,), link_error (2, N) m)`` — the per-anchor constant
    offsets; under :class:`RandomizedNoise`, the episode's parameter vector (K = 0 otherwise);
    and each anchor's correlated error (its drift, its burst excess), drawn from their
    stationary laws (zeros for white errors). ``noise``: the model (its structure), ``params``:
    its numbers."""
    episode_noise = jnp.zeros(0, jnp.float32)
    link_error = jnp.zeros((2, n_anchors), jnp.float32)
    if isinstance(noise, RandomizedNoise):
        k = episode_uniforms(noise, n_anchors)
        episode_noise = RandomizedNoise.episode(u[: noise.n_params], params)
        offsets = episode_noise[REALISTIC_FIELDS.index("offset_sigma")] * gauss(u[noise.n_params : k])
    elif isinstance(noise, RealisticNoise):
        offsets = params.offset_sigma * gauss(u[:n_anchors])
        if noise.correlated:
            w = u[n_anchors : n_anchors * (1 + CORRELATED_DRAWS)].reshape(CORRELATED_DRAWS, n_anchors)
            drift = params.drift_sigma * gauss(w[0])
            burst = jnp.where(w[1] < params.burst_prob, _exponential(params.burst_mean, w[2]), 0.0)
            link_error = jnp.stack([drift, burst])
    else:
        offsets = jnp.zeros(n_anchors, jnp.float32)
    return offsets, episode_noise, link_error


def _exponential(mean, u):
    """Exponential(mean) from uniforms in [0, 1)."""
    return -mean * jnp.log1p(-u)


def link_error_step(link_error: jax.Array, u: jax.Array, params, t_s) -> jax.Array:
    """Each anchor's correlated error (2, N) one period ``t_s`` s later, from
    :data:`~jaxuwb.sensing.noise.CORRELATED_DRAWS` uniforms per anchor ``u`` (3, N), exact for
    any ``t_s``:

    - drift g' = ρ g + √(1 − ρ²)·drift_sigma·w, ρ = exp(−t_s/drift_tau);
    - bursts: a two-state Markov chain with P(on) = q = burst_prob and correlation time
      burst_tau: P(on → on) = q + (1 − q)·e, P(off → on) = q·(1 − e), e = exp(−t_s/burst_tau);
      entering the on state draws an Exponential(burst_mean) excess, held while on.
    """
    drift, burst = link_error[0], link_error[1]
    rho = jnp.exp(-t_s / params.drift_tau)
    drift = rho * drift + jnp.sqrt(1.0 - rho * rho) * params.drift_sigma * gauss(u[0])
    q, e = params.burst_prob, jnp.exp(-t_s / params.burst_tau)
    on = burst > 0
    stay_on = u[1] < q + (1.0 - q) * e
    turn_on = u[1] < q * (1.0 - e)
    burst = jnp.where(
        on, jnp.where(stay_on, burst, 0.0), jnp.where(turn_on, _exponential(params.burst_mean, u[2]), 0.0)
    )
    return jnp.stack([drift, burst])


def measure_step(
    u: jax.Array,
    tags: jax.Array,
    anchors: jax.Array,
    offsets: jax.Array,
    episode_noise: jax.Array,
    noise,
    params,
    footprint: tuple[float, float] = FOOTPRINT,
    link_error: jax.Array | None = None,
    t_s=None,
    smooth: bool = False,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """One step's measured ranges (N,), valid flags (N,) and the anchors' correlated errors
    (2, N) from its :func:`step_uniforms` uniforms ``u``. ``tags``: the tag in the body frame
    (2,), or (N, 2): where it was when each anchor ranged; ``anchors`` (N, 2) m; ``offsets``,
    ``episode_noise``, ``link_error``: from :func:`episode` (``link_error`` ``None``: zeros);
    ``noise``: the model (structure), ``params``: its numbers; ``footprint``: the body that
    shadows ranges (length, width m). Correlated errors advance by one period ``t_s`` s first
    (:func:`link_error_step`) unless ``t_s`` is ``None`` (the episode's first reading).
    ``smooth``: body shadowing scaled by the soft indicator
    :func:`jaxuwb.geometry.shadow.shadow_weight` instead of the hard test (gradients in the tag's
    position)."""
    n = anchors.shape[0]
    true = jnp.linalg.norm(tags - anchors, axis=-1)
    link_error = jnp.zeros((2, n), jnp.float32) if link_error is None else link_error
    if realistic(noise):
        where = jnp.broadcast_to(tags, (n, 2))
        if smooth:
            blocked = shadow.shadow_weight(where, anchors, footprint, xp=jnp)
        else:
            blocked = line_of_sight_blocked(where, anchors, footprint)
        model = RealisticNoiseParams.from_vector(episode_noise) if isinstance(noise, RandomizedNoise) else params
        rows = u.reshape(-1, n)
        if correlated(noise) and t_s is not None:
            link_error = link_error_step(link_error, rows[RealisticNoise.draws :], model, t_s)
        extra = link_error[0] + link_error[1]
        measured, valid = perturb_realistic(rows[: RealisticNoise.draws], true, blocked, offsets, model, extra)
        return measured, valid, link_error
    return perturb(u.reshape(-1, n), true, params), jnp.ones(n, bool), link_error
