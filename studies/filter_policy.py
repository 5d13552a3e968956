"""Does a policy trained for the tracking filter beat the methods it would replace?

    python -m studies.filter_policy --seeds-dir DIR [DIR ...] [--noises paper realistic miluv]
                                        [--no-heldout] [--realizations 200] [--out DIR] [--overwrite]

Each ``DIR`` is a multi-seed training run (``python -m experiments.train --seeds …``): every
``DIR/s<seed>/policy.npz`` is scored with the filter (and, on the same runs, the per-step NLLS)
on the 85 cm ``line``, ``circle`` and ``square`` under each ranging model of ``--noises`` (the
paper's, the realistic one and the MILUV-fitted one by default) and — under realistic ranging,
unless ``--no-heldout`` — on the held-out motions no developer tuned on, beside AUL-IS,
AUL-IS-robust, GEO-IS, GEO-IS-filter (GEO steered by the filter's estimate), GEO-IS-tracking (GEO
with its turn gain tuned for the filter) and GEO-IS-weave (its gain and hold target tuned
together: the strongest geometric baseline), every method on the very same realizations.
Writes ``results.csv`` (every cell of every method, each seed its own row), ``summary.md`` (the
seeds as mean ± std and min–max, and the seed the shipping rule picks, against the baselines;
each run's verdict on the targets of :func:`targets`; then how each controller holds the tag on
the line — mean distance and bearing spread from 5 s on — and a least-squares fit of the
filtered error on the two) and ``filter_policy.png``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxuwb import fileio, tables
from jaxuwb.assessment import evaluation, plots
from jaxuwb.commands import _cli, campaign
from jaxuwb.commands.campaign import Group
from jaxuwb.estimation import tracking
from jaxuwb.sim.scenarios import HELDOUT_SCENARIOS, scenario

BASELINES = ("AUL-IS", "AUL-IS-robust", "GEO-IS", "GEO-IS-filter", "GEO-IS-tracking", "GEO-IS-weave")
SCENARIOS = ("line", "circle", "square")
NOISES = tracking.KINDS  # every ranging kind
#: the ranging model the held-out motions are scored under
HELDOUT_NOISE = "realistic"
#: the bars a learned policy + filter must pass (:func:`targets`): under realistic ranging at most
#: ``REALISTIC`` × GEO-IS-tracking per cell, over the held-out motions at most ``HELDOUT`` × its
#: mean, under the paper's model at most ``PAPER`` × AUL-IS-robust, under MILUV's at most
#: ``MILUV`` × the best geometric method
BARS = dict(REALISTIC=0.90, HELDOUT=0.95, PAPER=1.03, MILUV=0.90)


def _table(rows: list[dict]) -> tuple[dict, dict]:
    """Filtered (and NLLS) μ and the collision fraction by (noise, method, estimator, scenario)."""
    mu = {(r["noise"], r["method"], r["estimator"], r["scenario"]): r["mu_cm"] for r in rows}
    col = {(r["noise"], r["method"], r["scenario"]): r.get("collision_fraction", 0.0) for r in rows}
    return mu, col


def summarize(rows: list[dict], groups: list[Group]) -> tuple[str, bool]:
    """The comparison as Markdown, and whether some group passes every target (:func:`targets`)."""
    mu, col = _table(rows)
    noises = [n for n in NOISES if any(r["noise"] == n for r in rows)]
    lines = [
        "MLE μ (cm) at 85 cm, the tracking filter (the per-step NLLS in brackets); each trained run as "
        "mean ± std and min–max over its seeds, and the seed its shipping rule picks.",
        "",
    ]
    table = []
    for noise in noises:
        for m in BASELINES:
            cells = [f"{mu[noise, m, 'ekf', s]:.2f} ({mu[noise, m, 'nlls', s]:.1f})" for s in SCENARIOS]
            table.append([noise, m, *cells])
        for g in groups:
            chosen_path = _chosen(g)
            cells, chosen_cells, ratios = [], [], []
            for s in SCENARIOS:
                v = np.array([mu[noise, str(p), "ekf", s] for p in g.seeds])
                n = np.array([mu[noise, str(p), "nlls", s] for p in g.seeds])
                cells.append(f"{v.mean():.2f} ± {v.std():.2f} [{v.min():.2f}–{v.max():.2f}] ({n.mean():.1f})")
                ratios.append(f"{v.mean() / mu[noise, 'GEO-IS-tracking', 'ekf', s]:.2f}")
                if chosen_path is not None:
                    chosen_cells.append(f"{mu[noise, chosen_path, 'ekf', s]:.2f}")
            table.append([noise, f"{g.name} ({len(g.seeds)} seeds)", *cells])
            if chosen_cells:
                table.append([noise, f"… seed {g.chosen}", *chosen_cells])
            table.append([noise, "… mean ÷ GEO-IS-tracking + filter", *ratios])
    lines += tables.markdown(["ranging", "method", *SCENARIOS], table, align="ll" + "r" * len(SCENARIOS))
    held = [s for s in HELDOUT_SCENARIOS if any(r["noise"] == HELDOUT_NOISE and r["scenario"] == s for r in rows)]
    if held:
        lines += [
            "",
            f"Held-out motions under {HELDOUT_NOISE} ranging at 85 cm: filtered MLE (cm), collision fraction "
            "in brackets (trained runs: seed mean, worst seed's collisions).",
            "",
        ]
        table = []
        who = [(m, [m]) for m in BASELINES] + [
            (f"{g.name} ({len(g.seeds)} seeds)", [str(p) for p in g.seeds]) for g in groups
        ]
        for name, paths in who:
            v = [float(np.mean([mu[HELDOUT_NOISE, p, "ekf", s] for p in paths])) for s in held]
            c = [max(col[HELDOUT_NOISE, p, s] for p in paths) for s in held]
            cells = [f"{a:.2f} ({b:.3f})" for a, b in zip(v, c)]
            table.append([name, *cells, f"{np.mean(v):.2f}"])
        lines += tables.markdown(["method", *held, "mean"], table)
    verdicts, any_wins = (
        ["", "Targets (each run's seed mean and, where its seeds.csv names one, its chosen seed):", ""],
        False,
    )
    for g in groups:
        checks = targets(rows, g)
        passed = all(ok for _, _, ok in checks)
        any_wins |= passed
        verdicts += [
            f"**{g.name}**: "
            + ("passes every target; it qualifies for shipping." if passed else "fails a target; it is not shipped."),
            "",
        ]
        verdicts += tables.markdown(
            ["target", "measured", "met"], [[w, v, "yes" if ok else "**no**"] for w, v, ok in checks], align="lll"
        )
        verdicts.append("")
    return "\n".join(lines + verdicts) + "\n", any_wins


def _frac(x: float) -> str:
    """A collision fraction, readable down to one step in a cell (≈ 2·10⁻⁵)."""
    return "0" if x == 0 else f"{x:.1e}"


def _chosen(g: Group) -> str | None:
    return next((str(p) for p in g.seeds if p.parent.name == f"s{g.chosen}"), None)


def targets(rows: list[dict], g: Group) -> list[tuple[str, str, bool]]:
    """Each target of a learned run that ``rows`` can judge, as (target, measured, met), with the
    filter (:data:`BARS`): under realistic ranging the seed mean and the chosen seed each at most
    0.90× GEO-IS-tracking on every cell, no more collisions than it and no worse than GEO-IS-weave;
    on the held-out motions the mean over motions at most 0.95× GEO-IS-tracking's, no more
    collisions than AUL-IS-robust on each; under the paper's model within 3 % of AUL-IS-robust;
    under MILUV's at most 0.90× the best geometric method."""
    mu, col = _table(rows)
    have = {(r["noise"], r["scenario"]) for r in rows}
    seeds = [str(p) for p in g.seeds]
    runs = [("seed mean", seeds)]
    if _chosen(g) is not None:
        runs.append((f"seed {g.chosen}", [_chosen(g)]))

    def mean(noise, paths, s):
        return float(np.mean([mu[noise, p, "ekf", s] for p in paths]))

    def worst_col(noise, paths, s):
        return max(col[noise, p, s] for p in paths)

    out = []
    if all(("realistic", s) in have for s in SCENARIOS):
        for who, paths in runs:
            r = [mean("realistic", paths, s) / mu["realistic", "GEO-IS-tracking", "ekf", s] for s in SCENARIOS]
            out.append(
                (
                    f"realistic, {who}: ≤ {BARS['REALISTIC']}× GEO-IS-tracking on each cell",
                    " / ".join(f"{x:.2f}" for x in r),
                    max(r) <= BARS["REALISTIC"],
                )
            )
        c = [(worst_col("realistic", seeds, s), col["realistic", "GEO-IS-tracking", s]) for s in SCENARIOS]
        out.append(
            (
                "realistic: collisions (worst seed) ≤ GEO-IS-tracking's on each cell",
                " / ".join(f"{_frac(a)} vs {_frac(b)}" for a, b in c),
                all(a <= b for a, b in c),
            )
        )
        w = [mean("realistic", seeds, s) - mu["realistic", "GEO-IS-weave", "ekf", s] for s in SCENARIOS]
        out.append(
            (
                "realistic: seed mean no worse than GEO-IS-weave (cm above it)",
                " / ".join(f"{x:+.2f}" for x in w),
                max(w) <= 0,
            )
        )
    held = [s for s in HELDOUT_SCENARIOS if (HELDOUT_NOISE, s) in have]
    if held:
        ours = np.mean([mean(HELDOUT_NOISE, seeds, s) for s in held])
        geo = np.mean([mu[HELDOUT_NOISE, "GEO-IS-tracking", "ekf", s] for s in held])
        out.append(
            (
                f"held-out ({len(held)} motions): mean ≤ {BARS['HELDOUT']}× GEO-IS-tracking's",
                f"{ours:.2f} vs {geo:.2f} cm ({ours / geo:.2f}×)",
                ours / geo <= BARS["HELDOUT"],
            )
        )
        c = [(worst_col(HELDOUT_NOISE, seeds, s), col[HELDOUT_NOISE, "AUL-IS-robust", s]) for s in held]
        out.append(
            (
                "held-out: collisions (worst seed) ≤ AUL-IS-robust's on each motion",
                " / ".join(f"{_frac(a)} vs {_frac(b)}" for a, b in c),
                all(a <= b for a, b in c),
            )
        )
    for noise, bar, against in (
        ("paper", "PAPER", ("AUL-IS-robust",)),
        ("miluv", "MILUV", tuple(m for m in BASELINES if m.startswith("GEO"))),
    ):
        if all((noise, s) in have for s in SCENARIOS):
            r = [mean(noise, seeds, s) / min(mu[noise, m, "ekf", s] for m in against) for s in SCENARIOS]
            name = against[0] if len(against) == 1 else "the best geometric method"
            out.append(
                (
                    f"{noise}: seed mean ≤ {BARS[bar]}× {name} on each cell",
                    " / ".join(f"{x:.2f}" for x in r),
                    max(r) <= BARS[bar],
                )
            )
    return out


def fit(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
    """Least squares y ≈ x·coef: the coefficients and R²."""
    coef = np.linalg.lstsq(x, y, rcond=None)[0]
    return coef, float(1 - np.sum((y - x @ coef) ** 2) / np.sum((y - y.mean()) ** 2))


def holding(methods: list[str], n_realizations: int, label, noises=NOISES) -> tuple[list[dict], str]:
    """How each method holds the tag on the 85 cm line, from 5 s on: the filtered MLE, the mean
    distance and the spread of the tag's bearing, per ranging model, and per model the fit
    error ≈ a + b·distance + c·spread with its R² (against distance alone)."""
    rows, table, fits = [], [], []
    for noise in noises:
        stats = []
        for m in methods:
            ctrl = evaluation.controller(m, noise)
            r = evaluation.rollout(ctrl, scenario("line", 0.85), n_realizations, estimator="ekf")
            start = evaluation.steps_for(5.0, ctrl.env.t_s)
            err = 100 * float(np.asarray(r.error)[:, start:].mean())
            d, spread = evaluation.holding(r.tag, ctrl.env.t_s, 5.0)
            rows.append(dict(noise=noise, method=m, mle_cm=err, distance_m=d, bearing_sd_deg=spread))
            stats.append((err, d, spread))
            table.append([noise, label(m), f"{err:.2f}", f"{d:.3f}", f"{spread:.1f}"])
        e, d, sp = (np.array(x) for x in zip(*stats))
        both = np.c_[np.ones_like(d), d, sp]
        coef, r2 = fit(both, e)
        fits.append(
            f"- {noise}: error ≈ {coef[0]:.1f} {coef[1]:+.1f}·distance {coef[2]:+.2f}·spread cm "
            f"(R² {r2:.2f}; distance alone {fit(both[:, :2], e)[1]:.2f})"
        )
    head = ["ranging", "method", "filtered MLE (cm)", "distance (m)", "bearing spread (°)"]
    lines = ["", "How each controller holds the tag on the 85 cm line (from 5 s on):", ""]
    lines += tables.markdown(head, table, align="llrrr")
    return rows, "\n".join(lines + ["", "Fit over the controllers above:", *fits]) + "\n"


def figure(rows: list[dict], groups: list[Group], out: Path) -> Path:
    """Filtered MLE per method, both ranging models; each trained run as a mean bar with its seeds' range."""
    mu = {(r["noise"], r["method"], r["estimator"], r["scenario"]): r["mu_cm"] for r in rows}
    panels = {
        f"{noise} ranging, 85 cm": {m: [mu[noise, m, "ekf", s] for s in SCENARIOS] for m in BASELINES}
        | {g.name: [[mu[noise, str(p), "ekf", s] for s in SCENARIOS] for p in g.seeds] for g in groups}
        for noise in NOISES
        if any(r["noise"] == noise for r in rows)
    }
    fig = plots.seed_bars_figure(panels, SCENARIOS, "filtered MLE (cm)")
    return plots.save(fig, out / "filter_policy.png")


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("studies.filter_policy", __doc__)
    ap.add_argument(
        "--seeds-dir", type=Path, nargs="+", required=True, help="multi-seed training run directories (one or more)"
    )
    _cli.add_noises(ap, NOISES, NOISES, flag="--noises", what="ranging models to score under")
    ap.add_argument(
        "--no-heldout",
        action="store_true",
        help=f"skip the held-out motions ({', '.join(HELDOUT_SCENARIOS)}, under {HELDOUT_NOISE} ranging)",
    )
    ap.add_argument(
        "--realizations", type=_cli.count(1, 10_000), default=200, help="realizations per cell (default: %(default)s)"
    )
    _cli.add_output(ap, "filter-policy")
    args = ap.parse_args(argv)
    try:
        groups = campaign.seed_groups(args.seeds_dir)
        trained = [str(p) for g in groups for p in g.seeds]
        for m in trained:  # every checkpoint read and checked before --out is claimed
            evaluation.controller(m, "paper")
    except (ValueError, OSError) as e:
        ap.error(str(e))
    with _cli.claimed(ap, args) as out:
        rows = []
        noises = [n for n in NOISES if n in args.noises]
        for noise in noises:
            held = HELDOUT_SCENARIOS if noise == HELDOUT_NOISE and not args.no_heldout else ()
            got = campaign.run_cells(
                list(BASELINES) + trained,
                [85.0],
                args.realizations,
                scenarios=SCENARIOS + held,
                noise=noise,
                estimators=("nlls", "ekf"),
            )
            rows += [dict(r, noise=noise) for r in got]
        md, _ = summarize(rows, groups)
        label = lambda m: f"{Path(m).parent.parent.name} seed {Path(m).parent.name[1:]}" if m.endswith(".npz") else m  # noqa: E731
        held, held_md = holding(list(BASELINES) + trained, args.realizations, label, noises)
        md += held_md
        fileio.write_text(
            out / "results.csv", fileio.csv_text(rows, ("noise",) + campaign.COLUMNS, ".6g")
        )  # collisions to one step
        fileio.write_text(out / "holding.csv", fileio.csv_text(held, tuple(held[0]), ".4f"))
        fileio.write_text(out / "summary.md", md)
        print("\n" + md)
        figure(rows, groups, out)
    return out


if __name__ == "__main__":
    main()
