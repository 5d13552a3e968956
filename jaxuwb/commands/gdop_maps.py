"""GDOP / loss maps and analytic-vs-Monte-Carlo GDOP curves (design §6).

    python -m experiments.gdop_maps --out figures

Writes ``maps_<LAYOUT>.png`` for every layout in --maps and ``gdop_mc_vs_analytic.png``
for every layout in --layouts (IS, EQ, RT, SQ by default; see ``jaxuwb.geometry.anchors``).
"""

from __future__ import annotations

import time
from pathlib import Path

import jax
import numpy as np

import jaxuwb as ju
from jaxuwb import fileio
from jaxuwb.assessment import plots
from jaxuwb.commands import _cli

RADII = (0.50, 0.74, 1.00)


#: the most grid points one map may have (the default 2 m at 1 cm: 160 801)
MAX_CELLS = 4_000_000


def main(argv: list[str] | None = None) -> dict[str, Path]:
    ap = _cli.parser("gdop_maps", __doc__)
    _cli.add_output(ap, "figures")
    ap.add_argument("--maps", nargs="+", default=["IS", "EQ"], help="layouts to map (default: %(default)s)")
    ap.add_argument(
        "--layouts",
        nargs="+",
        default=["IS", "EQ", "RT", "SQ"],
        help="layouts for the bearing curves (default: %(default)s)",
    )
    ap.add_argument("--extent", type=float, default=2.0, help="map half-width, metres (default: %(default)s)")
    ap.add_argument("--resolution", type=float, default=0.01, help="map grid step, metres (default: %(default)s)")
    ap.add_argument("--bearings", type=int, default=360, help="bearings per circle (default: %(default)s)")
    ap.add_argument("--samples", type=int, default=1000, help="Monte-Carlo draws per point (default: %(default)s)")
    ap.add_argument("--sigma", type=float, default=0.05, help="range noise std, metres (default: %(default)s)")
    ap.add_argument("--seed", type=_cli.seed, default=0, help="Monte-Carlo seed (default: %(default)s)")
    args = ap.parse_args(argv)
    checks = [
        (args.extent, "--extent", 0.0, 100.0),
        (args.resolution, "--resolution", 0.0, args.extent),
        (args.sigma, "--sigma", 0.0, 10.0),
    ]
    for value, flag, lo, hi in checks:
        if not (np.isfinite(value) and lo < value <= hi):
            ap.error(f"{flag} must be in ({lo:g}, {hi:g}], got {value}")
    if not (1 <= args.bearings <= 100_000 and 2 <= args.samples <= 1_000_000):
        ap.error(
            f"--bearings must be in [1, 100000] and --samples in [2, 1000000], got {args.bearings}, {args.samples}"
        )
    cells = (2 * args.extent / args.resolution + 1) ** 2
    if cells > MAX_CELLS:
        ap.error(
            f"--extent {args.extent:g} m at --resolution {args.resolution:g} m is {cells:,.0f} grid points per map; "
            f"at most {MAX_CELLS:,} (raise --resolution)"
        )
    for name in {*args.maps, *args.layouts}:
        if name not in ju.anchors.LAYOUTS:
            ap.error(f"unknown layout {name!r}; valid: {', '.join(ju.anchors.LAYOUTS)}")
    layouts = {n: ju.anchors.get(n) for n in dict.fromkeys(args.maps + args.layouts)}
    try:
        with fileio.claim_dir(args.out, overwrite=args.overwrite):
            return _write(args, layouts)
    except fileio.RunDirError as e:
        ap.error(str(e))


def _write(args, layouts: dict) -> dict[str, Path]:
    """Every figure into ``args.out``; returns name → path."""
    written: dict[str, Path] = {}
    t0 = time.perf_counter()

    xs = np.arange(-args.extent, args.extent + args.resolution / 2, args.resolution)
    grid = np.stack(np.meshgrid(xs, xs, indexing="ij"), -1)
    for name in args.maps:
        a = layouts[name]
        g = np.asarray(ju.gdop(grid, a))
        loss = np.asarray(ju.loss(grid, a))
        fig = plots.maps_figure(name, a, xs, xs, g, loss, ju.loss_bounds(a).argmin)
        path = args.out / f"maps_{name}.png"
        plots.save(fig, path, dpi=120)
        written[f"maps_{name}"] = path
        print(f"[{time.perf_counter() - t0:6.1f} s] wrote {path}", flush=True)

    bearing = np.linspace(-np.pi, np.pi, args.bearings, endpoint=False)
    key = jax.random.key(args.seed)
    curves: dict[str, dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
    for k, name in enumerate(args.layouts):
        a = layouts[name]
        pts = np.stack([np.outer(RADII, np.cos(bearing)), np.outer(RADII, np.sin(bearing))], -1)
        mc = ju.monte_carlo_gdop(pts, a, key=jax.random.fold_in(key, k), sigma=args.sigma, n_samples=args.samples)
        analytic = np.asarray(ju.gdop(pts, a))
        curves[name] = {r: (bearing, analytic[i], np.asarray(mc.gdop)[i]) for i, r in enumerate(RADII)}
        rel = np.median(np.abs(np.asarray(mc.gdop) / analytic - 1))
        print(
            f"[{time.perf_counter() - t0:6.1f} s] {name}: {pts.size // 2} points × {args.samples} draws, "
            f"median |MC/analytic − 1| = {rel:.3f}  ({k + 1}/{len(args.layouts)})",
            flush=True,
        )
    fig = plots.bearing_figure(curves, args.sigma, args.samples)
    path = args.out / "gdop_mc_vs_analytic.png"
    plots.save(fig, path, dpi=120)
    written["mc_vs_analytic"] = path
    print(f"[{time.perf_counter() - t0:6.1f} s] wrote {path}", flush=True)
    return written


if __name__ == "__main__":
    main()
