"""Training over drive trains, measured: does seeing its own last commands make the actor safer?

    python -m studies.drive_trains --runs DIR [DIR ...] [--baseline NAME] [--realizations 200] [--out DIR]

Every seed of every multi-seed run directory in ``--runs`` (``DIR/s<seed>/policy.npz``, written by
``python -m experiments.train --seeds …``; docs/training.md measured the ``drive`` preset with its K
= 3 commands against the same preset with K = 0) and the ``--baseline`` policy (default
``aul-is-robust``, trained on ranging alone with the ideal drive train) go through the safety table's
cells and conditions (``experiments.safety``: every Table-I and held-out cell; the paper's ranging
with the ideal drive train, realistic ranging with the ideal, the realistic and the 2×-lag drive
train), with and without the safety layer (the generic ``TUNED`` for the seeds' checkpoints, the
baseline's own tuning for a shipped baseline). Writes ``results.csv`` (every seed and cell),
``results.md`` (per recipe: mean ± std over seeds of the cells with a collision, the largest
collision fraction and the NLLS MLE on the Table-I cells at 70 and 85 cm) and ``drive_trains.png``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from jaxuwb import tables
from jaxuwb.assessment import evaluation
from jaxuwb.commands import _cli, safety

COLUMNS = ("recipe", "seed", "selected", *safety.COLUMNS)


def seed_policies(run: Path) -> list[tuple[int, Path, bool]]:
    """(seed, policy.npz, selected by the shipping rule) of a multi-seed run directory, by seed;
    ``ValueError`` if it holds none."""
    with open(run / "seeds.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["seed"].isdigit()]
    out = [(int(r["seed"]), run / f"s{r['seed']}" / "policy.npz", r["selected"] == "1") for r in rows]
    if not out or not all(p.is_file() for _, p, _ in out):
        raise ValueError(f"{run} is not a finished multi-seed run (seeds.csv and s<seed>/policy.npz)")
    return sorted(out)


def run(runs: list[Path], baseline: str | None, n_realizations: int, seed: int = 0, log=print) -> list[dict]:
    """Every recipe's seeds (and the baseline) × the safety table's conditions, layers and cells."""
    members = [(r.name, s, p, sel) for r in runs for s, p, sel in seed_policies(r)]
    if baseline:
        members.append((evaluation.controller(baseline).name, 0, baseline, True))
    rows = []
    for k, (recipe, s, path, selected) in enumerate(members):
        log(f"== {recipe} seed {s} ({k + 1}/{len(members)}) ==")
        for row in safety.run([str(path)], n_realizations, seed, log=lambda *_: None):
            rows.append(dict(recipe=recipe, seed=s, selected=int(selected), **row))
    return rows


def _stat(values: list[float], fmt: str) -> str:
    v = np.asarray(values, float)
    return f"{v.mean():{fmt}}" if v.size == 1 else f"{v.mean():{fmt}} ± {v.std():{fmt}}"


def markdown(rows: list[dict]) -> str:
    n = rows[0]["n_realizations"]
    lines = [
        "# Training over drive trains",
        "",
        "Per recipe, safety layer and condition, over the recipe's seeds (mean ± std): the cells with any "
        f"step in collision (of {sum(len(d) for _, d in safety.cells())}), the largest collision fraction, "
        f"and the NLLS MLE (cm) on the Table-I cells at 70 and 85 cm; {n} realizations per cell.",
        "",
    ]
    rows_all, rows_chosen = [], []
    for recipe in dict.fromkeys(r["recipe"] for r in rows):
        mine = [r for r in rows if r["recipe"] == recipe]
        seeds = sorted({r["seed"] for r in mine})
        for shield in ("off", "on"):
            out = []
            for cond in safety.CONDITIONS:
                per_seed = [
                    safety.summary([r for r in mine if (r["seed"], r["shield"], r["condition"]) == (s, shield, cond)])
                    for s in seeds
                ]
                hit, worst, mle = zip(*per_seed)
                out.append(f"{_stat(hit, '.1f')} · {_stat(worst, '.4f')} · {_stat(mle, '.2f')}")
            rows_all.append([recipe, len(seeds), shield, *out])
    for recipe in dict.fromkeys(r["recipe"] for r in rows):
        chosen = [r for r in rows if r["recipe"] == recipe and r["selected"]]
        if not chosen:
            continue
        for shield in ("off", "on"):
            out = []
            for cond in safety.CONDITIONS:
                hits, worst, mle = safety.summary(
                    [r for r in chosen if (r["shield"], r["condition"]) == (shield, cond)]
                )
                out.append(f"{hits} · {worst:.4f} · {mle:.2f}")
            rows_chosen.append([recipe, chosen[0]["seed"], shield, *out])
    align = "lrl" + "l" * len(safety.CONDITIONS)
    lines += tables.markdown(["recipe", "seeds", "safety layer", *safety.CONDITIONS], rows_all, align)
    lines += ["", "The seed each recipe ships by the median-return rule, alone:", ""]
    lines += tables.markdown(["recipe", "seed", "safety layer", *safety.CONDITIONS], rows_chosen, align)
    return "\n".join(lines) + "\n"


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recipes = list(dict.fromkeys(r["recipe"] for r in rows))
    conds = list(safety.CONDITIONS)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    width = 0.8 / len(recipes)
    for k, recipe in enumerate(recipes):
        mine = [r for r in rows if r["recipe"] == recipe and r["shield"] == "off"]
        seeds = sorted({r["seed"] for r in mine})
        # (seed, condition, summary): cells with a collision, the largest fraction, the MLE
        v = np.asarray(
            [[safety.summary([r for r in mine if (r["seed"], r["condition"]) == (s, c)]) for c in conds] for s in seeds]
        )
        x = np.arange(len(conds)) + (k - (len(recipes) - 1) / 2) * width
        for ax, j in zip(axes, (0, 2)):
            err = v[..., j].std(0) if len(seeds) > 1 else None
            ax.bar(x, v[..., j].mean(0), width, yerr=err, label=recipe, color=f"C{k}")
    for ax, label in zip(axes, ("cells with a collision (no safety layer)", "NLLS MLE, Table-I at 70/85 cm (cm)")):
        ax.set_xticks(range(len(conds)), [c.replace(", ", ",\n") for c in conds], fontsize=7)
        ax.set_ylabel(label)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("studies.drive_trains", __doc__)
    ap.add_argument("--runs", type=Path, nargs="+", required=True, help="multi-seed run directories")
    ap.add_argument("--baseline", default="aul-is-robust", help="a policy to compare with ('' for none)")
    safety.add_cell_arguments(ap, 200)
    _cli.add_output(ap, "drive-trains")
    args = ap.parse_args(argv)
    safety.check_cell_arguments(ap, args)
    try:
        for r in args.runs:
            seed_policies(r)
        if args.baseline:
            evaluation.controller(args.baseline)
    except (OSError, ValueError) as e:
        ap.error(str(e))
    with _cli.claimed(ap, args) as out:
        rows = run(args.runs, args.baseline, args.realizations, args.seed)
        _cli.write_tables(out, "results", rows, COLUMNS, markdown(rows))
        figure(rows, out / "drive_trains.png")
    return out


if __name__ == "__main__":
    main()
