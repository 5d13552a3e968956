"""Monte-Carlo GDOP throughput: jaxuwb vs numpy vs scipy, same grid and sample count, one process.

    python -m benchmarks.gdop_mc [--grid 64] [--samples 1000] [--scipy-solves 2000] [--jax-only]
    python -m benchmarks.gdop_mc --jax-only --coordinator HOST:PORT --num-processes N --process-id I

Each method does the whole Monte-Carlo — noise draw, NLLS solve, per-point statistics —
with the same estimator (linear-LS init + 8 damped Newton steps). JAX's CPU backend shows
one device by default; this script asks for one host device per core (unless XLA_FLAGS
already sets a count) so ``monte_carlo_gdop`` can shard across them, and prints the count.
Several processes (``jax.distributed``) time the map sharded over all of their devices; only
jaxuwb runs then, and process 0 prints.
"""

from __future__ import annotations

import argparse
import json
import os
import time

# only when run as the script: an importer (the docs' command check, a test) keeps its own
# environment, and so do the processes it starts
if __name__ == "__main__" and "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={os.cpu_count()}"
    ).strip()

import jax  # noqa: E402
import numpy as np  # noqa: E402

import jaxuwb as ju  # noqa: E402
from benchmarks.baselines import numpy_monte_carlo, numpy_nlls, numpy_nlls_components, scipy_solve  # noqa: E402
from benchmarks.timing import best_time  # noqa: E402
from jaxuwb import hosts  # noqa: E402
from jaxuwb.commands._cli import add_hosts, join_hosts  # noqa: E402


def grid_points(n: int, extent: float = 2.0, d_min: float = 0.35) -> np.ndarray:
    """An n × n grid over [−extent, extent]² (metres), minus the collision disk."""
    xs = np.linspace(-extent, extent, n)
    p = np.stack(np.meshgrid(xs, xs, indexing="ij"), -1).reshape(-1, 2)
    return p[np.linalg.norm(p, axis=1) >= d_min].astype(np.float32)


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grid", type=int, default=64, help="grid points per side")
    ap.add_argument("--samples", type=int, default=1000, help="noisy draws per point")
    ap.add_argument("--sigma", type=float, default=0.05, help="range noise std, metres")
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats for jaxuwb (best is kept)")
    ap.add_argument("--scipy-solves", type=int, default=2000, help="solves in the scipy subsample")
    ap.add_argument("--json", type=str, default=None, help="also write the figures here")
    ap.add_argument("--jax-only", action="store_true", help="time jaxuwb only (no numpy or scipy baselines)")
    add_hosts(ap)
    args = ap.parse_args(argv)
    join_hosts(ap, args)
    if hosts.count() > 1 and not args.jax_only:
        ap.error("with several processes only jaxuwb is timed: add --jax-only")

    a = ju.anchors.IS
    pts = grid_points(args.grid)
    n = len(pts) * args.samples
    print(
        f"grid {args.grid}×{args.grid} minus collision disk = {len(pts)} points × {args.samples} draws = {n:,} solves"
    )
    print(
        f"jax {jax.__version__}, {len(jax.devices())} {jax.devices()[0].platform} device(s) in {hosts.count()} "
        f"process(es), {os.cpu_count()} cores"
    )

    key = jax.random.key(0)

    def run_jax():
        return jax.block_until_ready(ju.monte_carlo_gdop(pts, a, key=key, sigma=args.sigma, n_samples=args.samples))

    t = time.perf_counter()
    ours = run_jax()
    compile_s = time.perf_counter() - t
    rows = {"jaxuwb": best_time(run_jax, repeats=args.repeats)}

    if args.jax_only:
        rate = n / rows["jaxuwb"]
        if hosts.is_main():
            print(f"\njaxuwb compile + first run: {compile_s:.2f} s; best of {args.repeats}: {rate:,.0f} solves/s")
        return {"solves": n, "devices": len(jax.devices()), "processes": hosts.count(), "solves_per_s": rate}
    ref = {}
    for name, solver in [("numpy, array style", numpy_nlls), ("numpy, per component", numpy_nlls_components)]:
        t = time.perf_counter()
        ref[name] = numpy_monte_carlo(pts, a, args.sigma, args.samples, solver=solver)
        rows[name] = time.perf_counter() - t

    rng = np.random.default_rng(0)
    sub = pts[rng.choice(len(pts), args.scipy_solves)]
    d = np.linalg.norm(sub[:, None] - a, axis=-1) + rng.normal(0, args.sigma, (len(sub), len(a)))
    t = time.perf_counter()
    scipy_solve(np.maximum(d, 0.0), a)
    scipy_s = time.perf_counter() - t

    rate = {k: n / v for k, v in rows.items()}
    rate["scipy least_squares loop"] = args.scipy_solves / scipy_s
    print(f"\njaxuwb compile + first run: {compile_s:.2f} s")
    print(f"{'method':<28}{'solves':>14}{'seconds':>10}{'solves/s':>14}{'jaxuwb is':>12}")
    for k in rate:
        solves = args.scipy_solves if k.startswith("scipy") else n
        secs = scipy_s if k.startswith("scipy") else rows[k]
        ratio = "—" if k == "jaxuwb" else f"{rate['jaxuwb'] / rate[k]:.1f}× faster"
        print(f"{k:<28}{solves:>14,}{secs:>10.3f}{rate[k]:>14,.0f}  {ratio}")
    g = np.asarray(ours.gdop)
    for k, v in ref.items():
        print(f"agreement, GDOP_mc jaxuwb vs {k}: median |ratio − 1| = {np.median(np.abs(g / v[0] - 1)):.3f}")
    result = {"solves": n, "devices": len(jax.devices()), "solves_per_s": rate}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)
    return result


if __name__ == "__main__":
    main()
