"""Does a policy trained for the tracking filter beat the methods it would replace?

    python -m experiments.filter_policy --seeds-dir DIR [DIR ...] [--realizations 200] [--out DIR] [--overwrite]

Each ``DIR`` is a multi-seed training run (``python -m experiments.train --seeds …``): every
``DIR/s<seed>/policy.npz`` is scored with the filter (and, on the same runs, the per-step NLLS)
on the 85 cm ``line``, ``circle`` and ``square`` under the paper's ranging model and the realistic
one, beside AUL-IS, AUL-IS-robust, GEO-IS, GEO-IS-filter (GEO steered by the filter's estimate),
GEO-IS-tracking (GEO with its turn gain tuned for the filter) and GEO-IS-weave (its gain and hold
target tuned together: the strongest geometric baseline).
Writes ``results.csv`` (every cell of every method, each seed its own row), ``summary.md`` (the
seeds as mean ± std and min–max, and the seed the shipping rule picks, against the baselines; then
how each controller holds the tag on the line — mean distance and bearing spread from 5 s on —
and a least-squares fit of the filtered error on the two) and ``filter_policy.png``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments import _cli, campaign
from experiments.campaign import Group
from jaxuwb import fileio
from jaxuwb.assessment import evaluation, plots
from jaxuwb.sim.scenarios import scenario

BASELINES = ("AUL-IS", "AUL-IS-robust", "GEO-IS", "GEO-IS-filter", "GEO-IS-tracking", "GEO-IS-weave")
SCENARIOS = ("line", "circle", "square")
NOISES = ("paper", "realistic")
#: the issue's bar: the learned policy + filter at most this times GEO + filter
GEO_RATIO = 0.85


def summarize(rows: list[dict], groups: list[Group]) -> tuple[str, bool]:
    """The comparison as Markdown, and whether some group's policies win every filtered cell."""
    mu = {(r["noise"], r["method"], r["estimator"], r["scenario"]): r["mu_cm"] for r in rows}
    lines = [
        "MLE μ (cm) at 85 cm, the tracking filter (the per-step NLLS in brackets); each trained run as "
        "mean ± std and min–max over its seeds, and the seed its shipping rule picks.",
        "",
        "| ranging | method | " + " | ".join(SCENARIOS) + " |",
        "|---|---|" + "---:|" * len(SCENARIOS),
    ]
    verdicts, any_wins = [], False
    wins = {g.name: True for g in groups}
    for noise in NOISES:
        for m in BASELINES:
            cells = [f"{mu[noise, m, 'ekf', s]:.2f} ({mu[noise, m, 'nlls', s]:.1f})" for s in SCENARIOS]
            lines.append(f"| {noise} | {m} | " + " | ".join(cells) + " |")
        for g in groups:
            chosen_path = next((str(p) for p in g.seeds if p.parent.name == f"s{g.chosen}"), None)
            cells, chosen_cells, ratios = [], [], []
            for s in SCENARIOS:
                v = np.array([mu[noise, str(p), "ekf", s] for p in g.seeds])
                n = np.array([mu[noise, str(p), "nlls", s] for p in g.seeds])
                cells.append(f"{v.mean():.2f} ± {v.std():.2f} [{v.min():.2f}–{v.max():.2f}] ({n.mean():.1f})")
                best_geo = min(mu[noise, g, "ekf", s] for g in BASELINES if g.startswith("GEO"))
                best = min(best_geo, mu[noise, "AUL-IS", "ekf", s], mu[noise, "AUL-IS-robust", "ekf", s])
                ratios.append(f"{v.mean() / best_geo:.2f}")
                wins[g.name] &= bool(v.mean() < best)
                if chosen_path is not None:
                    chosen_cells.append(f"{mu[noise, chosen_path, 'ekf', s]:.2f}")
            lines.append(f"| {noise} | {g.name} ({len(g.seeds)} seeds) | " + " | ".join(cells) + " |")
            if chosen_cells:
                lines.append(f"| {noise} | … seed {g.chosen} | " + " | ".join(chosen_cells) + " |")
            lines.append(f"| {noise} | … mean ÷ best GEO + filter (bar {GEO_RATIO}) | " + " | ".join(ratios) + " |")
    for g in groups:
        any_wins |= wins[g.name]
        verdicts.append(
            f"{g.name}: beats every baseline + filter on every cell; it qualifies for shipping."
            if wins[g.name]
            else f"{g.name}: does not beat every baseline + filter on every cell; it is not shipped."
        )
    return "\n".join(lines + [""] + verdicts) + "\n", any_wins


def fit(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
    """Least squares y ≈ x·coef: the coefficients and R²."""
    coef = np.linalg.lstsq(x, y, rcond=None)[0]
    return coef, float(1 - np.sum((y - x @ coef) ** 2) / np.sum((y - y.mean()) ** 2))


def holding(methods: list[str], n_realizations: int, label) -> tuple[list[dict], str]:
    """How each method holds the tag on the 85 cm line, from 5 s on: the filtered MLE, the mean
    distance and the spread of the tag's bearing, per ranging model, and per model the fit
    error ≈ a + b·distance + c·spread with its R² (against distance alone)."""
    rows, lines = [], ["", "How each controller holds the tag on the 85 cm line (from 5 s on):", ""]
    lines += [
        "| ranging | method | filtered MLE (cm) | distance (m) | bearing spread (°) |",
        "|---|---|---:|---:|---:|",
    ]
    fits = []
    for noise in NOISES:
        stats = []
        for m in methods:
            ctrl = evaluation.controller(m, noise)
            r = evaluation.rollout(ctrl, scenario("line", 0.85), n_realizations, estimator="ekf")
            start = evaluation.steps_for(5.0, ctrl.env.t_s)
            err = 100 * float(np.asarray(r.error)[:, start:].mean())
            d, spread = evaluation.holding(r.tag, ctrl.env.t_s, 5.0)
            rows.append(dict(noise=noise, method=m, mle_cm=err, distance_m=d, bearing_sd_deg=spread))
            stats.append((err, d, spread))
            lines.append(f"| {noise} | {label(m)} | {err:.2f} | {d:.3f} | {spread:.1f} |")
        e, d, sp = (np.array(x) for x in zip(*stats))
        both = np.c_[np.ones_like(d), d, sp]
        coef, r2 = fit(both, e)
        fits.append(
            f"- {noise}: error ≈ {coef[0]:.1f} {coef[1]:+.1f}·distance {coef[2]:+.2f}·spread cm "
            f"(R² {r2:.2f}; distance alone {fit(both[:, :2], e)[1]:.2f})"
        )
    return rows, "\n".join(lines + ["", "Fit over the controllers above:", *fits]) + "\n"


def figure(rows: list[dict], groups: list[Group], out: Path) -> Path:
    """Filtered MLE per method, both ranging models; each trained run as a mean bar with its seeds' range."""
    mu = {(r["noise"], r["method"], r["estimator"], r["scenario"]): r["mu_cm"] for r in rows}
    panels = {
        f"{noise} ranging, 85 cm": {m: [mu[noise, m, "ekf", s] for s in SCENARIOS] for m in BASELINES}
        | {g.name: [[mu[noise, str(p), "ekf", s] for s in SCENARIOS] for p in g.seeds] for g in groups}
        for noise in NOISES
    }
    fig = plots.seed_bars_figure(panels, SCENARIOS, "filtered MLE (cm)")
    return plots.save(fig, out / "filter_policy.png")


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("filter_policy", __doc__)
    ap.add_argument(
        "--seeds-dir", type=Path, nargs="+", required=True, help="multi-seed training run directories (one or more)"
    )
    ap.add_argument("--realizations", type=int, default=200, help="realizations per cell (default: %(default)s)")
    _cli.add_output(ap, "filter-policy")
    args = ap.parse_args(argv)
    if not 1 <= args.realizations <= 10_000:
        ap.error(f"--realizations must be in [1, 10000], got {args.realizations}")
    try:
        groups = campaign.seed_groups(args.seeds_dir)
    except ValueError as e:
        ap.error(str(e))
    trained = [str(p) for g in groups for p in g.seeds]
    with _cli.claimed(ap, args) as out:
        rows = []
        for noise in NOISES:
            got = campaign.run_cells(
                list(BASELINES) + trained,
                [85.0],
                args.realizations,
                scenarios=SCENARIOS,
                noise=noise,
                estimators=("nlls", "ekf"),
            )
            rows += [dict(r, noise=noise) for r in got]
        md, _ = summarize(rows, groups)
        label = lambda m: f"{Path(m).parent.parent.name} seed {Path(m).parent.name[1:]}" if m.endswith(".npz") else m  # noqa: E731
        held, held_md = holding(list(BASELINES) + trained, args.realizations, label)
        md += held_md
        fileio.write_text(out / "results.csv", fileio.csv_text(rows, ("noise",) + campaign.COLUMNS, ".4f"))
        fileio.write_text(out / "holding.csv", fileio.csv_text(held, tuple(held[0]), ".4f"))
        fileio.write_text(out / "summary.md", md)
        print("\n" + md)
        figure(rows, groups, out)
    return out


if __name__ == "__main__":
    main()
