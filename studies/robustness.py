"""How each method holds up when one thing about the robot or its ranging is not ideal.

    python -m studies.robustness [--methods SUL-IS GEO-IS AUL-IS AUL-IS-robust] [--realizations 500] [--out DIR]

Every method runs the 85 cm `line`, `circle` and `square` scenarios under the paper's model
with ONE perturbation at a time (:data:`PERTURBATIONS`), plus the full realistic model
(ranging and actuation together), each run scored by the per-step NLLS and by the tracking
filter. Writes ``robustness.csv`` (method, estimator, perturbation, scenario, μ, σ, median, p95,
collision fraction), ``robustness.md`` (μ per cell and the mean over the three scenarios, per
estimator) and ``robustness.png`` (the NLLS mean, per perturbation and method).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from jaxuwb import tables
from jaxuwb.assessment import evaluation, plots
from jaxuwb.commands import _cli
from jaxuwb.sensing.noise import RangeNoise, RealisticNoise
from jaxuwb.sim.actuation import ACTUATIONS, Actuation
from jaxuwb.sim.scenarios import scenario

#: each of the realistic model's effects alone, everything else off
_OFF = RealisticNoise.white(0.05, sequential=False)
#: name → (ranging model, actuation model)
PERTURBATIONS: dict[str, tuple] = {
    "nominal": (RangeNoise(), Actuation()),
    "σ × 2": (RangeNoise(sigma=0.10), Actuation()),
    "NLOS 10 %": (RangeNoise(nlos_prob=0.1, nlos_bias=0.3), Actuation()),
    "NLOS 30 %": (RangeNoise(nlos_prob=0.3, nlos_bias=0.3), Actuation()),
    "anchor offsets": (dataclasses.replace(_OFF, offset_sigma=0.05), Actuation()),
    "dropouts 10 %": (dataclasses.replace(_OFF, dropout_prob=0.10), Actuation()),
    "latency 1 step": (RangeNoise(), Actuation(latency=1)),
    "slip 5 %": (RangeNoise(), Actuation(slip=0.05)),
    "realistic (all)": (RealisticNoise(), ACTUATIONS["realistic"]),
}
SCENARIOS = ("line", "circle", "square")
COLUMNS = (
    "method",
    "estimator",
    "perturbation",
    "scenario",
    "mu_cm",
    "sigma_cm",
    "median_cm",
    "p95_cm",
    "collision_fraction",
)
#: the estimators every cell is scored with, on the same runs: the paper's metric, then the filter
ESTIMATORS = ("nlls", "ekf")


def run(
    methods: list[str],
    n_realizations: int,
    distance: float = 0.85,
    seed: int = 0,
    log=print,
    perturbations: tuple[str, ...] = tuple(PERTURBATIONS),
) -> list[dict]:
    """Every method × perturbation × scenario × estimator → rows (see COLUMNS)."""
    motions = [scenario(s, distance) for s in SCENARIOS]
    rows, t0 = [], time.perf_counter()
    chosen = {k: PERTURBATIONS[k] for k in perturbations}
    for i, (name, (noise, actuation)) in enumerate(chosen.items()):
        for m in methods:
            ctrl = evaluation.controller(m, noise, actuation)
            labels = [dict(method=m, estimator=None, perturbation=name, scenario=s) for s in SCENARIOS]
            rows += evaluation.score(ctrl, motions, labels, n_realizations, seed, ESTIMATORS)
        el = time.perf_counter() - t0
        log(f"[{el:5.0f} s] {name} done ({i + 1}/{len(chosen)}, ETA {el / (i + 1) * (len(chosen) - i - 1):4.0f} s)")
    return rows


def markdown(rows: list[dict], methods: list[str]) -> str:
    """One table per estimator (the per-step NLLS first)."""
    ests = list(dict.fromkeys(r.get("estimator", "nlls") for r in rows))
    return "\n".join(_table([r for r in rows if r.get("estimator", "nlls") == e], methods, e) for e in ests)


def _table(rows: list[dict], methods: list[str], estimator: str) -> str:
    cell = {(r["method"], r["perturbation"], r["scenario"]): r for r in rows}
    head = ["perturbation", *(f"{m} {s}" for m in methods for s in SCENARIOS), *(f"{m} mean" for m in methods)]
    table = []
    for p in dict.fromkeys(r["perturbation"] for r in rows):
        vals = [f"{cell[(m, p, s)]['mu_cm']:.1f}" for m in methods for s in SCENARIOS]
        means = [f"**{np.mean([cell[(m, p, s)]['mu_cm'] for s in SCENARIOS]):.1f}**" for m in methods]
        table.append([p, *vals, *means])
    lines = [f"## MLE μ (cm) at 85 cm, one perturbation at a time — estimator: {estimator}", ""]
    lines += tables.markdown(head, table)
    coll = max(r["collision_fraction"] for r in rows)
    lines += ["", f"Largest fraction of steps in collision over all cells: {coll:.4f}."]
    return "\n".join(lines) + "\n"


def figure(rows: list[dict], methods: list[str]):
    cell = {
        (r["method"], r["perturbation"], r["scenario"]): r["mu_cm"]
        for r in rows
        if r.get("estimator", "nlls") == "nlls"
    }
    names = list(dict.fromkeys(r["perturbation"] for r in rows))
    fig, ax = plots.plt.subplots(figsize=(10, 4.2), constrained_layout=True)
    width = 0.8 / len(methods)
    for k, m in enumerate(methods):
        means = [np.mean([cell[(m, p, s)] for s in SCENARIOS]) for p in names]
        ax.bar(np.arange(len(names)) + (k - (len(methods) - 1) / 2) * width, means, width, label=m)
    ax.set_xticks(np.arange(len(names)), names, rotation=20, ha="right")
    ax.set_ylabel("MLE (cm), mean of line / circle / square at 85 cm")
    ax.set_title("One perturbation at a time (each on top of the paper's ideal model)")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=9)
    return fig


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("studies.robustness", __doc__)
    ap.add_argument(
        "--methods",
        nargs="+",
        default=["SUL-IS", "GEO-IS", "AUL-IS", "AUL-IS-robust"],
        help="method names or policy checkpoints (default: %(default)s)",
    )
    most = evaluation.MAX_REALIZATIONS // len(SCENARIOS)
    ap.add_argument(
        "--realizations", type=_cli.count(1, most), default=500, help="realizations per cell (default: %(default)s)"
    )
    _cli.add_output(ap, "robustness")
    ap.add_argument("--seed", type=_cli.seed, default=0, help="noise seed (default: %(default)s)")
    ap.add_argument(
        "--perturbations",
        nargs="+",
        default=list(PERTURBATIONS),
        choices=list(PERTURBATIONS),
        metavar="NAME",
        help="which perturbations (default: all of " + ", ".join(PERTURBATIONS) + ")",
    )
    args = ap.parse_args(argv)
    try:
        methods = [evaluation.controller(m).name for m in args.methods]
    except (ValueError, OSError) as e:
        ap.error(str(e))
    with _cli.claimed(ap, args):
        t0 = time.perf_counter()
        rows = run(methods, args.realizations, seed=args.seed, perturbations=tuple(args.perturbations))
        md = (
            markdown(rows, methods)
            + f"\n{len(rows)} cells × {args.realizations} realizations in {time.perf_counter() - t0:.0f} s.\n"
        )
        _cli.write_tables(args.out, "robustness", rows, COLUMNS, md)
        plots.save(figure(rows, methods), args.out / "robustness.png", dpi=110)
    return args.out


if __name__ == "__main__":
    main()
