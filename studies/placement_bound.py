"""How low can any controller's error go? The per-step NLLS error with the tag held still at
each relative position, under a ranging model.

    python -m studies.placement_bound [--noise paper realistic] [--realizations 200] [--out DIR]

A controller only chooses where the tag sits relative to the AnchorBot; if it kept the tag
exactly at one point p of the body frame for the whole episode (a perfect tracker), every step
would see the ranging model at p. So the smallest MLE over p is a floor for every method that
estimates with the per-step NLLS, learned or geometric: this script measures it on a grid in
front of the robot, through the evaluation's own rollout (offsets per episode, dropouts,
shadowing, sequential ranging: everything but the robot's motion). Writes ``bound.csv`` (noise,
x_m, y_m, mu_cm, …), ``bound.md`` (the floor, the error along the x axis, per estimator) and
``bound.png`` (the NLLS error map per model, with the collision disk).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from jaxuwb import tables
from jaxuwb.assessment import evaluation, plots
from jaxuwb.commands import _cli
from jaxuwb.sensing.noise import NOISE_MODELS
from jaxuwb.sim.scenarios import custom

XS = tuple(float(v) + 0.0 for v in np.round(np.arange(0.40, 1.501, 0.05), 2))
YS = tuple(float(v) + 0.0 for v in np.round(np.arange(-0.40, 0.401, 0.10), 2))
COLUMNS = ("noise", "estimator", "x_m", "y_m", "mu_cm", "sigma_cm", "median_cm", "p95_cm", "nonconverged_fraction")
#: every relative position is held for this long (s): an evaluation episode
DURATION_S = 30.0
#: the estimators, on the same runs: the per-step NLLS (a floor for per-step methods) and the filter
ESTIMATORS = ("nlls", "ekf")


def run(noises: list[str], n_realizations: int, seed: int = 0, log=print) -> list[dict]:
    """Every (noise model, grid point) → a row of COLUMNS; each point is one motion (the tag still there)."""
    points = [(x, y) for x in XS for y in YS if np.hypot(x, y) >= 0.40]
    motions = [custom(origin=p, duration=DURATION_S) for p in points]
    rows, t0 = [], time.perf_counter()
    for noise in noises:
        ctrl = evaluation.controller("SUL-IS", noise)
        labels = [dict(noise=noise, estimator=None, x_m=x, y_m=y) for x, y in points]
        rows += evaluation.score(ctrl, motions, labels, n_realizations, seed, ESTIMATORS, DURATION_S)
        log(f"[{time.perf_counter() - t0:5.0f} s] {noise}: {len(points)} positions × {n_realizations} realizations")
    return rows


def markdown(rows: list[dict], noises: list[str]) -> str:
    lines = [
        "## MLE (cm) with the tag held still at a relative position: the per-step NLLS (a floor for every",
        "## method that fixes the tag from one step's ranges) and the tracking filter",
        "",
    ]
    xs = XS[::2]
    head = [
        "noise",
        "estimator",
        "lowest MLE",
        "at (x, y) m",
        *(("on the x axis: " * (i == 0)) + f"{x:.2f}" for i, x in enumerate(xs)),
    ]
    table = []
    for noise, est in ((n, e) for n in noises for e in ESTIMATORS):
        mine = [r for r in rows if r["noise"] == noise and r["estimator"] == est]
        best = min(mine, key=lambda r: r["mu_cm"])
        axis = {r["x_m"]: r["mu_cm"] for r in mine if r["y_m"] == 0.0}
        where = f"({best['x_m']:.2f}, {best['y_m']:.2f})"
        table.append([noise, est, f"**{best['mu_cm']:.1f}**", where, *(f"{axis[x]:.1f}" for x in xs)])
    lines += tables.markdown(head, table, align="llrl" + "r" * len(xs))
    return "\n".join(lines) + "\n"


def figure(rows: list[dict], noises: list[str]):
    fig, axes = plots.plt.subplots(
        1, len(noises), figsize=(5.2 * len(noises), 3.6), constrained_layout=True, squeeze=False
    )
    for ax, noise in zip(axes[0], noises):
        grid = np.full((len(YS), len(XS)), np.nan)
        for r in rows:
            if r["noise"] == noise and r["estimator"] == "nlls":
                grid[YS.index(r["y_m"]), XS.index(r["x_m"])] = r["mu_cm"]
        im = ax.imshow(
            grid,
            origin="lower",
            aspect="equal",
            cmap="viridis",
            extent=(XS[0] - 0.025, XS[-1] + 0.025, YS[0] - 0.05, YS[-1] + 0.05),
        )
        fig.colorbar(im, ax=ax, label="MLE (cm)", format="%.0f")
        t = np.linspace(-np.pi / 3, np.pi / 3, 100)
        ax.plot(0.35 * np.cos(t), 0.35 * np.sin(t), "r--", lw=1, label="collision distance")
        ax.set_xlim(XS[0] - 0.1, XS[-1] + 0.025)
        ax.set_title(f"{noise} ranging: tag held still")
        ax.set_xlabel("x in the AnchorBot frame (m)")
        ax.set_ylabel("y (m)")
        ax.legend(fontsize=8, loc="upper right")
    return fig


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("studies.placement_bound", __doc__)
    _cli.add_noises(ap, ["paper", "realistic"], NOISE_MODELS)
    ap.add_argument(
        "--realizations", type=_cli.count(1, 2000), default=200, help="realizations per position (default: %(default)s)"
    )
    ap.add_argument("--seed", type=_cli.seed, default=0, help="noise seed (default: %(default)s)")
    _cli.add_output(ap, "placement-bound")
    args = ap.parse_args(argv)
    with _cli.claimed(ap, args):
        t0 = time.perf_counter()
        rows = run(args.noise, args.realizations, args.seed)
        md = (
            markdown(rows, args.noise)
            + f"\n{len(rows) // (len(args.noise) * len(ESTIMATORS))} positions × {args.realizations} "
            f"realizations of {DURATION_S:g} s in {time.perf_counter() - t0:.0f} s.\n"
        )
        _cli.write_tables(args.out, "bound", rows, COLUMNS, md)
        plots.save(figure(rows, args.noise), args.out / "bound.png", dpi=110)
    return args.out


if __name__ == "__main__":
    main()
