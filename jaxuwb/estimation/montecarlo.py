"""Monte-Carlo GDOP (design §6): the NLLS estimator's actual spread under range noise.

For each tag location: draw ``n_samples`` noisy range vectors d_i = ‖p − a_i‖ + n_i,
n_i ~ N(0, σ²), clipped at 0 (:func:`jaxuwb.sensing.ranging.measure`, which also offers NLOS bias);
estimate each with :func:`jaxuwb.estimation.nlls.solve_components`;
report GDOP_mc = sqrt(E‖p̂ − mean p̂‖²)/σ, the bias ‖mean p̂ − p‖ and the MLE E‖p̂ − p‖.

One jitted program per (layout size, sample count, chunking, device count): the points are
cut into fixed-size chunks, the chunks are sharded across every JAX device (``jax.devices()``:
the local ones, or every process's after :func:`jaxuwb.hosts.initialize`) with ``shard_map``,
and each device walks its chunks with ``lax.map``, so memory stays bounded for any grid. Each
chunk draws its noise from ``fold_in(key, chunk_index)``; the chunk size depends only on
``n_samples``, so results do not depend on how many devices or processes there are: with
several processes each computes its share and every process returns the whole map.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

from jaxuwb import _checks, hosts
from jaxuwb.estimation.nlls import solve_components
from jaxuwb.estimation.trilateration import DEFAULT_DAMPING, DEFAULT_ITERATIONS
from jaxuwb.geometry import anchors as _anchors
from jaxuwb.sensing.noise import RangeNoise
from jaxuwb.sensing.ranging import measure

#: Solves per chunk: small enough that every intermediate stays in L1/L2 cache (the size was
#: chosen with benchmarks/gdop_mc.py; docs/benchmarks.md).
CHUNK_SOLVES = 4096


class MonteCarloResult(NamedTuple):
    """Per-point Monte-Carlo statistics; every field has the points' leading shape.

    ``gdop`` (dimensionless) = sqrt(E‖p̂ − mean p̂‖²)/σ; ``mle`` and ``bias`` in metres;
    ``converged`` is the fraction of the solves the NLLS flagged as converged.
    """

    gdop: jax.Array
    mle: jax.Array
    bias: jax.Array
    converged: jax.Array


def chunk_points(n_samples: int) -> int:
    """Points per chunk for ``n_samples`` draws per point."""
    return max(1, CHUNK_SOLVES // n_samples)


def _chunk_stats(key, px, py, anchors, noise, n_samples, iterations, damping):
    """Statistics of one chunk: ``px``, ``py`` of shape (C,) → four arrays of shape (C,)."""
    n = anchors.shape[0]
    true = jnp.stack([jnp.hypot(px - anchors[i, 0], py - anchors[i, 1]) for i in range(n)])
    d = tuple(measure(key, true[:, :, None], noise, (n, px.shape[0], n_samples)))
    x, y, ok = solve_components(d, anchors, iterations, damping)
    ex, ey = x - px[:, None], y - py[:, None]
    e2 = ex * ex + ey * ey
    mx, my = ex.mean(1), ey.mean(1)
    var = jnp.maximum(e2.mean(1) - mx * mx - my * my, 0.0)
    return (
        jnp.sqrt(var) / noise.sigma,
        jnp.sqrt(e2).mean(1),
        jnp.hypot(mx, my),
        ok.astype(px.dtype).mean(1),
    )


@functools.partial(jax.jit, static_argnames=("noise", "n_samples", "iterations", "mesh"))
def _program(key, idx, px, py, anchors, damping, *, noise, n_samples, iterations, mesh):
    def local(idx, px, py):
        def body(args):
            i, x, y = args
            return _chunk_stats(jax.random.fold_in(key, i), x, y, anchors, noise, n_samples, iterations, damping)

        return jax.lax.map(body, (idx, px, py))

    spec = PartitionSpec("devices")
    return jax.shard_map(local, mesh=mesh, in_specs=(spec, spec, spec), out_specs=spec)(idx, px, py)


@functools.lru_cache(maxsize=None)
def _mesh(devices: tuple) -> Mesh:
    return Mesh(np.array(devices), ("devices",))


def monte_carlo_gdop(
    points,
    anchors,
    *,
    key: jax.Array,
    sigma: float = 0.05,
    n_samples: int = 1000,
    nlos_prob: float = 0.0,
    nlos_bias: float = 0.3,
    iterations: int = DEFAULT_ITERATIONS,
    damping: float = DEFAULT_DAMPING,
) -> MonteCarloResult:
    """Monte-Carlo GDOP, MLE and bias at ``points`` of shape ``(..., 2)`` (metres).

    Args:
      points: tag positions in the AnchorBot frame, metres.
      anchors: ``(N, 2)`` layout, metres.
      key: a JAX PRNG key (``jax.random.key`` or ``PRNGKey``).
      sigma: range-noise standard deviation, metres (> 0).
      n_samples: noisy range vectors per point (≥ 2).
      nlos_prob, nlos_bias: optional NLOS bias model of :class:`jaxuwb.sensing.noise.RangeNoise`
        (off by default). GDOP_mc is still normalised by ``sigma``.
      iterations, damping: passed to the NLLS solver.

    Returns:
      :class:`MonteCarloResult`, each field of shape ``points.shape[:-1]``.
    """
    a = _anchors.checked(anchors)
    p = np.asarray(_checks.point_array(points, "points"), np.float32)
    sigma = _checks.number("sigma (m)", sigma, minimum=0.0, strict=True)
    n_samples = _checks.integer("n_samples", n_samples, minimum=2)
    iterations = _checks.integer("iterations", iterations, minimum=1)
    nlos_prob = _checks.number("nlos_prob", nlos_prob, minimum=0.0, maximum=1.0)
    nlos_bias = _checks.number("nlos_bias (m)", nlos_bias, minimum=0.0)
    lead = p.shape[:-1]
    flat = p.reshape(-1, 2)
    m = flat.shape[0]
    if m == 0:
        empty = jnp.zeros(lead, jnp.float32)
        return MonteCarloResult(empty, empty, empty, empty)
    devices = tuple(jax.devices())
    per_chunk = chunk_points(int(n_samples))
    n_chunks = -(-m // per_chunk)
    n_chunks = -(-n_chunks // len(devices)) * len(devices)
    padded = np.broadcast_to(flat[0], (n_chunks * per_chunk, 2)).copy()
    padded[:m] = flat
    grid = padded.reshape(n_chunks, per_chunk, 2)
    mesh = _mesh(devices)
    idx, px, py = np.arange(n_chunks, dtype=np.uint32), grid[..., 0], grid[..., 1]
    if hosts.count() > 1:  # each process holds its devices' chunks of one global array
        sharding = jax.sharding.NamedSharding(mesh, PartitionSpec("devices"))
        idx, px, py = (jax.make_array_from_callback(v.shape, sharding, lambda i, v=v: v[i]) for v in (idx, px, py))
    out = _program(
        key,
        idx,
        px,
        py,
        a,
        jnp.float32(damping),
        noise=RangeNoise(float(sigma), float(nlos_prob), float(nlos_bias)),
        n_samples=int(n_samples),
        iterations=int(iterations),
        mesh=mesh,
    )
    if hosts.count() > 1:
        out = tuple(jnp.asarray(o) for o in hosts.gather(out))
    return MonteCarloResult(*(o.reshape(-1)[:m].reshape(lead) for o in out))
