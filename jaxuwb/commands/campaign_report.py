"""The campaign's outputs: results.csv, the markdown tables (MLE per method, scenario and
distance; the reduction against each method's static twin; the seeds' spread), and its figures
(error over time, trajectories, the filter's trajectory, the reduction per distance)."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple, Optional

import numpy as np

import jaxuwb as ju
from jaxuwb import fileio, tables
from jaxuwb.assessment import evaluation, plots
from jaxuwb.control import static as static_methods
from jaxuwb.sim.scenarios import STATIC_SCENARIOS, scenario

COLUMNS = (
    "method",
    "estimator",
    "scenario",
    "distance_cm",
    "mu_cm",
    "sigma_cm",
    "median_cm",
    "p95_cm",
    "n_realizations",
    "collision_fraction",
    "nonconverged_fraction",
)


class Group(NamedTuple):
    """One multi-seed training run: its name (the directory's), its seeds' checkpoints, and the
    seed its shipping rule selected (``None`` if its ``seeds.csv`` does not say)."""

    name: str
    seeds: list[Path]
    chosen: Optional[int]


def twin_pairs(methods: list[str], noise="paper", robot=None) -> list[tuple[str, str]]:
    """(active method, its static twin) for every method that has one among ``methods``: the
    static (``SUL``) method on the same anchor layout."""
    ctrls = {m: evaluation.controller(m, noise, robot=robot) for m in methods}
    static = [m for m in methods if ctrls[m].act is static_methods.still]
    pairs = []
    for m in methods:
        if m in static:
            continue
        same = [s for s in static if np.array_equal(ctrls[s].env.anchor_array, ctrls[m].env.anchor_array)]
        if same:
            pairs.append((m, same[0]))
    return pairs


def seeds_markdown(rows, named: list[str], groups: list[Group], distances_cm) -> str:
    """Each trained run's seeds as one row: the MLE μ's mean ± std [min–max] over its seeds per
    cell, beside the ``named`` methods, and the mean's ratio to each of them (per estimator)."""
    mu = {(r["method"], r["estimator"], r["scenario"], r["distance_cm"]): r["mu_cm"] for r in rows}
    scen = list(dict.fromkeys(r["scenario"] for r in rows))
    ests = list(dict.fromkeys(r.get("estimator", "nlls") for r in rows))
    lines = [
        "## Trained runs over their seeds: MLE μ (cm), mean ± std [min–max] over the seeds",
        "",
        "Below each run, its mean over the seeds ÷ each named method's μ and ÷ each other run's mean "
        "(below 1: the run is better).",
    ]
    for e in ests:
        table = []
        for d in distances_cm:
            for m in named:
                table.append([f"{d:g}", m, *(f"{mu[m, e, s, d]:.2f}" for s in scen)])
            # each run's per-seed μ by scenario, (seeds,)
            runs = {g.name: {s: np.array([mu[str(p), e, s, d] for p in g.seeds]) for s in scen} for g in groups}
            for g in groups:
                v = runs[g.name]
                cells = [f"{x.mean():.2f} ± {x.std():.2f} [{x.min():.2f}–{x.max():.2f}]" for x in v.values()]
                table.append([f"{d:g}", f"{g.name} ({len(g.seeds)} seeds)", *cells])
                for m in named:
                    table.append([f"{d:g}", f"… ÷ {m}", *(f"{v[s].mean() / mu[m, e, s, d]:.3f}" for s in scen)])
                for o in groups:
                    if o is not g:
                        ratio = [f"{v[s].mean() / runs[o.name][s].mean():.3f}" for s in scen]
                        table.append([f"{d:g}", f"… ÷ {o.name}'s mean", *ratio])
        lines += ["", f"### Estimator: {e}", "", *_cells_table(scen, table)]
    return "\n".join(lines) + "\n"


def seeds_figure(rows, named: list[str], groups: list[Group], distances_cm, path: Path) -> Path:
    """``seeds.md`` as bars: MLE μ per scenario at the distance nearest 85 cm, one panel per
    estimator, each multi-seed run as its seeds' mean with a min–max whisker."""
    mu = {(r["method"], r["estimator"], r["scenario"], r["distance_cm"]): r["mu_cm"] for r in rows}
    scen = list(dict.fromkeys(r["scenario"] for r in rows))
    d = min(distances_cm, key=lambda x: abs(x - 85))
    panels = {
        f"{e}, {d:g} cm": {m: [mu[m, e, s, d] for s in scen] for m in named}
        | {g.name: [[mu[str(p), e, s, d] for s in scen] for p in g.seeds] for g in groups}
        for e in dict.fromkeys(r["estimator"] for r in rows)
    }
    return plots.save(plots.seed_bars_figure(panels, scen, "MLE μ (cm)"), path)


def write_csv(rows, path: Path) -> None:
    fileio.write_text(path, fileio.csv_text(rows, COLUMNS, ".4f"))


def markdown(rows, methods, distances_cm, pairs: list[tuple[str, str]] | None = None) -> str:
    """The tables of ``rows``, one set per estimator (the per-step NLLS first: the paper's metric),
    after a table of every method's μ under each; ``pairs``: (active, static twin) for the
    reduction table (default :func:`twin_pairs`)."""
    ests = list(dict.fromkeys(r.get("estimator", "nlls") for r in rows))
    if len(ests) == 1:
        return _markdown(rows, methods, distances_cm, pairs)
    cell = {(r["method"], r["estimator"], r["scenario"], r["distance_cm"]): r for r in rows}
    scen = list(dict.fromkeys(r["scenario"] for r in rows))
    arrow = " → ".join(ests)
    table = [
        [f"{d:g}", m, *(" → ".join(f"{cell[(m, e, s, d)]['mu_cm']:.1f}" for e in ests) for s in scen)]
        for d in distances_cm
        for m in methods
    ]
    lines = [f"## MLE μ (cm) by estimator: {arrow}", "", *_cells_table(scen, table)]
    out = "\n".join(lines) + "\n"
    for e in ests:
        mine = [r for r in rows if r["estimator"] == e]
        body = _markdown(mine, methods, distances_cm, pairs).replace("\n## ", "\n### ").replace("## ", "### ", 1)
        out += f"\n## Estimator: {e}\n\n" + body
    return out


def _markdown(rows, methods, distances_cm, pairs: list[tuple[str, str]] | None = None) -> str:
    cell = {(r["method"], r["scenario"], r["distance_cm"]): r for r in rows}
    scen = list(dict.fromkeys(r["scenario"] for r in rows))  # the scenarios run, in order
    table = []
    for d in distances_cm:
        best = {s: min(cell[(m, s, d)]["mu_cm"] for m in methods) for s in scen}
        for m in methods:
            parts = []
            for s in scen:
                r = cell[(m, s, d)]
                txt = f"{r['mu_cm']:.1f} / {r['sigma_cm']:.1f}"
                parts.append(f"**{txt}**" if r["mu_cm"] == best[s] else txt)
            table.append([f"{d:g}", m, *parts])
    lines = ["## MLE μ / σ (cm); best μ per distance and scenario in bold", "", *_cells_table(scen, table)]
    table = [
        [f"{d:g}", m, *(f"{cell[(m, s, d)]['median_cm']:.1f} / {cell[(m, s, d)]['p95_cm']:.1f}" for s in scen)]
        for d in distances_cm
        for m in methods
    ]
    lines += ["", "## Error median / 95th percentile (cm)", "", *_cells_table(scen, table)]
    pairs = twin_pairs(methods) if pairs is None else pairs
    if pairs:
        table = []
        for d in distances_cm:
            for a, st in pairs:
                red = [100 * (1 - cell[(a, s, d)]["mu_cm"] / cell[(st, s, d)]["mu_cm"]) for s in scen]
                table.append([f"{d:g}", f"{a} vs {st}", *(f"{v:.0f}" for v in red)])
        lines += [
            "",
            "## Error reduction of each active method over its static twin (%)",
            "",
            *_cells_table(scen, table),
        ]
    table = [
        [m, *(f"{max(cell[(m, s, d)]['collision_fraction'] for d in distances_cm):.4f}" for s in scen)] for m in methods
    ]
    lines += ["", "## Fraction of steps in collision (‖p_t‖ < 35 cm), the largest over the distances run", ""]
    lines += tables.markdown(["method", *scen], table)
    coll = max(r["collision_fraction"] for r in rows)
    nonconv = max(r["nonconverged_fraction"] for r in rows)
    lines += [
        "",
        f"Largest fraction of steps in collision over all cells: {coll:.4f}.",
        f"Largest fraction of estimates flagged not converged over all cells: {nonconv:.4f}.",
    ]
    return "\n".join(lines) + "\n"


def figures(
    rows, methods, distances_cm, out: Path, seed: int = 0, noise="paper", robot=None, pairs=None, ests=("nlls",)
) -> list[Path]:
    """The campaign's figures from the rows of the first estimator; with several ``ests`` also the
    error over time per estimator and one filtered trajectory (:func:`filter_trajectory`). The
    error-over-time curves average 200 realizations, or the table's own count if smaller."""
    n_curves = min(200, int(rows[0].get("n_realizations", 200)))
    paths = []
    scen = list(dict.fromkeys(r["scenario"] for r in rows))  # the scenarios run, in order
    moving = [name for name in scen if name not in STATIC_SCENARIOS] or scen
    pairs = twin_pairs(methods, noise, robot) if pairs is None else pairs
    # like for like: the first active method next to its static twin (the same layout)
    traj_methods = [pairs[0][1], pairs[0][0]] if pairs else methods[:2]
    if ("AUL-IS", "SUL-IS") in pairs:
        traj_methods = ["SUL-IS", "AUL-IS"]
    d85 = 85.0 if 85.0 in distances_cm else distances_cm[0]
    if traj_methods:
        panels, layouts = [], []
        for name in moving[:2]:
            for m in traj_methods:
                ctrl = evaluation.controller(m, noise, robot=robot)
                r = evaluation.rollout(ctrl, scenario(name, d85 / 100), 1, seed)
                panels.append(
                    (
                        f"{m} — {name}, {d85:g} cm",
                        np.asarray(r.tag[0]),
                        np.asarray(r.estimate[0]),
                        np.asarray(r.pose[0]),
                    )
                )
                layouts.append(ctrl.env.anchor_array)
        fig = plots.trajectories_figure(panels, ju.gdop, layouts)
        paths.append(out / "trajectories.png")
        plots.save(fig, paths[-1], dpi=110)
    curves, by_estimator = {}, {}
    for name in moving[:3]:
        curves[name], by_estimator[name] = {}, {}
        for m in methods:
            ctrl = evaluation.controller(m, noise, robot=robot)
            r = evaluation.rollout(ctrl, scenario(name, d85 / 100), n_curves, seed)
            curves[name][m] = np.asarray(r.error).mean(0)
            for e in ests:
                re = r if e == "nlls" else evaluation.reestimate(ctrl, r, e)
                by_estimator[name][f"{m} + {e}"] = np.asarray(re.error).mean(0)
    fig = plots.error_over_time_figure(
        curves, 0.1, f"Mean error over time, spawn at {d85:g} cm, {n_curves} realizations"
    )
    paths.append(out / "error_over_time.png")
    plots.save(fig, paths[-1], dpi=110)
    if len(ests) > 1:
        title = f"Mean error over time by estimator, spawn at {d85:g} cm, {n_curves} realizations"
        paths.append(out / "estimators_over_time.png")
        plots.save(plots.error_over_time_figure(by_estimator, 0.1, title), paths[-1], dpi=110)
        paths.append(filter_trajectory(methods, d85, out, seed, noise, robot, ests[-1]))
    cell = {(r["method"], r["scenario"], r["distance_cm"]): r["mu_cm"] for r in rows}
    red = {
        f"{a} vs {s}": {
            sc: float(np.mean([100 * (1 - cell[(a, sc, d)] / cell[(s, sc, d)]) for d in distances_cm])) for sc in scen
        }
        for a, s in pairs
    }
    if red:
        fig = plots.reduction_figure(red, "Error reduction over the static twin, mean over spawn distances")
        paths.append(out / "reduction.png")
        plots.save(fig, paths[-1], dpi=110)
    return paths


def filter_trajectory(methods, d85: float, out: Path, seed=0, noise="paper", robot=None, est="ekf") -> Path:
    """One 85 cm square of the last active method, estimated by ``est``, with its 2σ ellipses."""
    active = [m for m in methods if evaluation.controller(m, noise, robot=robot).act is not static_methods.still]
    m = active[-1] if active else methods[0]
    ctrl = evaluation.controller(m, noise, robot=robot)
    r = evaluation.reestimate(ctrl, evaluation.rollout(ctrl, scenario("square", d85 / 100), 1, seed), est)
    fig = plots.filter_trajectory_figure(
        f"{m} + {est} — square, {d85:g} cm",
        np.asarray(r.tag[0]),
        np.asarray(r.estimate[0]),
        None if r.covariance is None else np.asarray(r.covariance[0]),
        np.asarray(r.pose[0]),
        ctrl.env.anchor_array,
    )
    plots.save(fig, out / "filter_trajectory.png", dpi=110)
    return out / "filter_trajectory.png"


def _cells_table(scen: list[str], table: list[list[str]]) -> list[str]:
    """A table of the campaign's cells: one row per (distance, method), one column per scenario."""
    return tables.markdown(["D (cm)", "method", *scen], table, "ll" + "r" * len(scen))
