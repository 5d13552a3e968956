"""Does a policy trained for the tracking filter beat the methods it would replace?

    python -m experiments.filter_policy --seeds-dir DIR [--realizations 200] [--out DIR] [--overwrite]

``DIR`` is a multi-seed training run (``python -m experiments.train --seeds …``): every
``DIR/s<seed>/policy.npz`` is scored with the filter (and, on the same runs, the per-step NLLS)
on the 85 cm ``line``, ``circle`` and ``square`` under the paper's ranging model and the realistic
one, beside AUL-IS, AUL-IS-robust, GEO-IS and GEO-IS-filter (GEO steered by the filter's estimate).
Writes ``results.csv`` (every cell of every method, each seed its own row), ``summary.md`` (the
seeds as mean ± std and min–max, and the seed the shipping rule picks, against the baselines) and
``filter_policy.png``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from experiments import _cli, campaign
from jaxuwb import fileio
from jaxuwb.assessment import plots

BASELINES = ("AUL-IS", "AUL-IS-robust", "GEO-IS", "GEO-IS-filter")
SCENARIOS = ("line", "circle", "square")
NOISES = ("paper", "realistic")
#: the issue's bar: the learned policy + filter at most this times GEO + filter
GEO_RATIO = 0.85


def seed_policies(seeds_dir: Path) -> tuple[list[Path], int | None]:
    """The seeds' checkpoints and the seed the run's shipping rule selected (``seeds.csv``)."""
    paths = sorted(seeds_dir.glob("s*/policy.npz"), key=lambda p: int(p.parent.name[1:]))
    if not paths:
        raise ValueError(f"{seeds_dir} holds no s<seed>/policy.npz: give a multi-seed training run directory")
    chosen = None
    if (seeds_dir / "seeds.csv").is_file():
        with open(seeds_dir / "seeds.csv") as f:
            chosen = next((int(r["seed"]) for r in csv.DictReader(f) if r.get("selected") == "1"), None)
    return paths, chosen


def summarize(rows: list[dict], seeds: list[Path], chosen: int | None) -> tuple[str, bool]:
    """The comparison as Markdown, and whether the trained policy wins every filtered cell."""
    mu = {(r["noise"], r["method"], r["estimator"], r["scenario"]): r["mu_cm"] for r in rows}
    chosen_path = next((str(p) for p in seeds if p.parent.name == f"s{chosen}"), None)
    lines = [
        "MLE μ (cm) at 85 cm, the tracking filter (the per-step NLLS in brackets); the trained policy as "
        f"mean ± std and min–max over {len(seeds)} seeds"
        + (f", and seed {chosen}, the one its shipping rule picks" if chosen is not None else "")
        + ".",
        "",
        "| ranging | method | " + " | ".join(SCENARIOS) + " |",
        "|---|---|" + "---:|" * len(SCENARIOS),
    ]
    wins = True
    for noise in NOISES:
        for m in BASELINES:
            cells = [f"{mu[noise, m, 'ekf', s]:.2f} ({mu[noise, m, 'nlls', s]:.1f})" for s in SCENARIOS]
            lines.append(f"| {noise} | {m} | " + " | ".join(cells) + " |")
        cells, chosen_cells, ratios = [], [], []
        for s in SCENARIOS:
            v = np.array([mu[noise, str(p), "ekf", s] for p in seeds])
            n = np.array([mu[noise, str(p), "nlls", s] for p in seeds])
            cells.append(f"{v.mean():.2f} ± {v.std():.2f} [{v.min():.2f}–{v.max():.2f}] ({n.mean():.1f})")
            best_geo = min(mu[noise, "GEO-IS", "ekf", s], mu[noise, "GEO-IS-filter", "ekf", s])
            best = min(best_geo, mu[noise, "AUL-IS", "ekf", s], mu[noise, "AUL-IS-robust", "ekf", s])
            ratios.append(f"{v.mean() / best_geo:.2f}")
            wins &= bool(v.mean() < best)
            if chosen_path is not None:
                chosen_cells.append(f"{mu[noise, chosen_path, 'ekf', s]:.2f}")
        lines.append(f"| {noise} | trained for the filter | " + " | ".join(cells) + " |")
        if chosen_cells:
            lines.append(f"| {noise} | … seed {chosen} | " + " | ".join(chosen_cells) + " |")
        lines.append(f"| {noise} | … mean ÷ best GEO + filter (bar {GEO_RATIO}) | " + " | ".join(ratios) + " |")
    verdict = (
        "The trained policy beats every baseline + filter on every cell: it qualifies for shipping."
        if wins
        else "The trained policy does not beat every baseline + filter on every cell: it is not shipped."
    )
    return "\n".join(lines + ["", verdict]) + "\n", wins


def figure(rows: list[dict], seeds: list[Path], out: Path) -> Path:
    """Filtered MLE per method, both ranging models; the seeds as a mean bar with their range."""
    plt = plots.plt
    fig, axes = plt.subplots(1, len(NOISES), figsize=(11, 3.8))
    mu = {(r["noise"], r["method"], r["estimator"], r["scenario"]): r["mu_cm"] for r in rows}
    width = 0.16
    for ax, noise in zip(axes, NOISES):
        x = np.arange(len(SCENARIOS))
        for i, m in enumerate(BASELINES):
            ax.bar(x + (i - 2) * width, [mu[noise, m, "ekf", s] for s in SCENARIOS], width, label=m)
        v = np.array([[mu[noise, str(p), "ekf", s] for s in SCENARIOS] for p in seeds])
        err = np.stack([v.mean(0) - v.min(0), v.max(0) - v.mean(0)])
        ax.bar(
            x + 2 * width, v.mean(0), width, yerr=err, capsize=3, label=f"trained for the filter ({len(seeds)} seeds)"
        )
        ax.set_xticks(x, SCENARIOS)
        ax.set_title(f"{noise} ranging, 85 cm")
        ax.set_ylabel("filtered MLE (cm)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return plots.save(fig, out / "filter_policy.png")


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("filter_policy", __doc__)
    ap.add_argument("--seeds-dir", type=Path, required=True, help="a multi-seed training run directory")
    ap.add_argument("--realizations", type=int, default=200, help="realizations per cell (default: %(default)s)")
    _cli.add_output(ap, "filter-policy")
    args = ap.parse_args(argv)
    if not 1 <= args.realizations <= 10_000:
        ap.error(f"--realizations must be in [1, 10000], got {args.realizations}")
    try:
        seeds, chosen = seed_policies(args.seeds_dir)
    except ValueError as e:
        ap.error(str(e))
    with _cli.claimed(ap, args) as out:
        rows = []
        for noise in NOISES:
            got = campaign.run_cells(
                list(BASELINES) + [str(p) for p in seeds],
                [85.0],
                args.realizations,
                scenarios=SCENARIOS,
                noise=noise,
                estimators=("nlls", "ekf"),
            )
            rows += [dict(r, noise=noise) for r in got]
        md, _ = summarize(rows, seeds, chosen)
        fileio.write_text(out / "results.csv", fileio.csv_text(rows, ("noise",) + campaign.COLUMNS, ".4f"))
        fileio.write_text(out / "summary.md", md)
        print("\n" + md)
        figure(rows, seeds, out)
    return out


if __name__ == "__main__":
    main()
