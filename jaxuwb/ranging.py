"""Simulated UWB range measurements (SPEC §5), with an optional NLOS model.

d_i = ‖p − a_i‖ + n_i + b_i, clipped at 0, with n_i ~ N(0, σ²) and, with probability
``nlos_prob`` per range, a positive non-line-of-sight bias b_i ~ Exponential(mean
``nlos_bias``) (b_i = 0 otherwise). An exponential excess delay is the usual first model
of NLOS ranging error: always positive, mostly small, occasionally large.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks


@dataclasses.dataclass(frozen=True)
class RangeNoise:
    """Range-noise model: ``sigma`` and ``nlos_bias`` in metres, ``nlos_prob`` in [0, 1]."""

    sigma: float = 0.05
    nlos_prob: float = 0.0
    nlos_bias: float = 0.3

    def __post_init__(self):
        object.__setattr__(self, "sigma", _checks.number("sigma (m)", self.sigma, minimum=0.0))
        object.__setattr__(self, "nlos_prob", _checks.number("nlos_prob", self.nlos_prob, minimum=0.0, maximum=1.0))
        object.__setattr__(self, "nlos_bias", _checks.number("nlos_bias (m)", self.nlos_bias, minimum=0.0))


def true_ranges(p: jax.Array, anchors: jax.Array) -> jax.Array:
    """‖p − a_i‖ for tag positions ``p`` (..., 2) → (..., N), metres."""
    return jnp.linalg.norm(p[..., None, :] - anchors, axis=-1)


def draws_per_range(noise: RangeNoise) -> int:
    """Uniform draws each range needs: 1 (Gaussian), 3 with NLOS (Gaussian, hit, bias)."""
    return 3 if noise.nlos_prob > 0 and noise.nlos_bias > 0 else 1


def perturb(u: jax.Array, ranges: jax.Array, noise: RangeNoise) -> jax.Array:
    """Noisy ranges from uniforms ``u`` in [0, 1) of shape ``(draws_per_range(noise), *shape)``.

    ``ranges`` (true, metres) broadcasts to ``shape``. The transforms are jax.random's own:
    N(0, 1) = √2·erfinv(2u − 1), Bernoulli = u < p, Exponential = −log1p(−u).
    """
    if u.shape[0] != draws_per_range(noise):
        raise ValueError(f"perturb needs {draws_per_range(noise)} uniforms per range, got {u.shape[0]}")
    lo = np.nextafter(np.array(-1.0, u.dtype), np.array(0.0, u.dtype))
    gauss = np.array(np.sqrt(2.0), u.dtype) * jax.lax.erf_inv(jnp.maximum(lo, u[0] * (1.0 - lo) + lo))
    out = ranges + noise.sigma * gauss
    if u.shape[0] == 3:
        out = out + jnp.where(u[1] < noise.nlos_prob, -noise.nlos_bias * jnp.log1p(-u[2]), 0.0)
    return jnp.maximum(out, 0.0)


def measure(key: jax.Array, ranges: jax.Array, noise: RangeNoise, shape: tuple[int, ...] | None = None) -> jax.Array:
    """Noisy ranges: ``ranges`` (true, metres) broadcast to ``shape`` plus noise, clipped at 0."""
    shape = jnp.shape(ranges) if shape is None else tuple(shape)
    dtype = jnp.result_type(ranges, jnp.float32)
    return perturb(jax.random.uniform(key, (draws_per_range(noise),) + shape, dtype), ranges, noise)
