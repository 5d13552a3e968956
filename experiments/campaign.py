"""The paper's evaluation table (Table I) in one command, with figures.

    python -m experiments.campaign [--realizations 1000] [--out DIR] [--methods …] [--distances 70 85 …]
        [--seeds-dir DIR …]

Every method × scenario × spawn distance (distances given in cm), ``--realizations`` noisy
realizations per cell, each cell vectorized (all distances of a scenario run in one jitted
program). Writes ``results.csv`` (method, scenario, distance_cm, mu_cm, sigma_cm,
n_realizations, collision_fraction), ``results.md`` (the paper's layout, best per cell in
bold, plus the error reduction of each active method over its static twin) and figures:
``trajectories.png``, ``error_over_time.png``, ``reduction.png``. With ``--seeds-dir``, every
seed of each multi-seed training run is a method too, and ``seeds.md`` reports each run as the
mean ± std [min–max] over its seeds, and its ratio to every ``--methods`` method and to the other
runs; ``seeds.png`` draws it as bars.
"""

from __future__ import annotations

import csv
import time
from pathlib import Path
from typing import NamedTuple, Optional

import numpy as np

import jaxuwb as ju
from experiments import _cli
from jaxuwb import fileio
from jaxuwb.assessment import evaluation, plots
from jaxuwb.control import static as static_methods
from jaxuwb.estimation import estimators
from jaxuwb.sensing.noise import NOISE_MODELS
from jaxuwb.sim import robot as robot_file
from jaxuwb.sim.scenarios import HELDOUT_SCENARIOS, MAX_DISTANCE, SCENARIOS, STATIC_SCENARIOS, scenario

DISTANCES_CM = tuple(round(100 * d) for d in evaluation.DISTANCES_M)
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


def parse_distances(values, d_m_cm: float = 35.0) -> list[float]:
    """Spawn distances in cm; each must lie outside the ``d_m_cm`` collision disk (a value in
    metres, such as 0.85, would spawn the tag inside the robot) and within 1 km."""
    out = []
    for v in values:
        try:
            d = float(v)
        except ValueError:
            raise ValueError(f"distances are numbers of cm, got {v!r}") from None
        if not (np.isfinite(d) and d_m_cm < d <= 100 * MAX_DISTANCE):
            raise ValueError(
                f"distances are cm in ({d_m_cm:g}, {100 * MAX_DISTANCE:g}] — outside the {d_m_cm:g} cm collision "
                f"disk (metres given as cm would spawn the tag inside the robot), got {v!r}"
            )
        out.append(d)
    return out


class Group(NamedTuple):
    """One multi-seed training run: its name (the directory's), its seeds' checkpoints, and the
    seed its shipping rule selected (``None`` if its ``seeds.csv`` does not say)."""

    name: str
    seeds: list[Path]
    chosen: Optional[int]


def seed_policies(seeds_dir: Path) -> tuple[list[Path], int | None]:
    """The checkpoints ``s<seed>/policy.npz`` of a multi-seed run (``python -m experiments.train
    --seeds …``), by seed, and the seed its shipping rule selected (``seeds.csv``);
    ``ValueError`` if it holds none."""
    paths = [p for p in seeds_dir.glob("s*/policy.npz") if p.parent.name[1:].isdigit()]
    paths.sort(key=lambda p: int(p.parent.name[1:]))
    if not paths:
        raise ValueError(f"{seeds_dir} holds no s<seed>/policy.npz: give a multi-seed training run directory")
    chosen = None
    if (seeds_dir / "seeds.csv").is_file():
        with open(seeds_dir / "seeds.csv") as f:
            picked = [r.get("seed") for r in csv.DictReader(f) if r.get("selected") == "1"]
        if picked and not (isinstance(picked[0], str) and picked[0].isdigit()):
            raise ValueError(f"{seeds_dir / 'seeds.csv'} names its selected seed as {picked[0]!r}: not a seed number")
        chosen = int(picked[0]) if picked else None
    return paths, chosen


def seed_groups(dirs: list[Path]) -> list[Group]:
    """One :class:`Group` per multi-seed run directory; ``ValueError`` if one holds no seeds or
    two share a name (each names its row)."""
    groups = [Group(d.name, *seed_policies(d)) for d in dirs]
    if len({g.name for g in groups}) < len(groups):
        raise ValueError("--seeds-dir: give directories of distinct names (each names its row)")
    return groups


def seeds_markdown(rows, named: list[str], groups: list[Group], distances_cm) -> str:
    """Each trained run's seeds as one row: the MLE μ's mean ± std [min–max] over its seeds per
    cell, beside the ``named`` methods, and the mean's ratio to each of them (per estimator)."""
    mu = {(r["method"], r["estimator"], r["scenario"], r["distance_cm"]): r["mu_cm"] for r in rows}
    scen = list(dict.fromkeys(r["scenario"] for r in rows))
    ests = list(dict.fromkeys(r.get("estimator", "nlls") for r in rows))
    head = "| D (cm) | method | " + " | ".join(scen) + " |"
    lines = [
        "## Trained runs over their seeds: MLE μ (cm), mean ± std [min–max] over the seeds",
        "",
        "Below each run, its mean over the seeds ÷ each named method's μ and ÷ each other run's mean "
        "(below 1: the run is better).",
    ]
    for e in ests:
        lines += ["", f"### Estimator: {e}", "", head, "|---|---|" + "---:|" * len(scen)]
        for d in distances_cm:
            for m in named:
                lines.append(f"| {d:g} | {m} | " + " | ".join(f"{mu[m, e, s, d]:.2f}" for s in scen) + " |")
            # each run's per-seed μ by scenario, (seeds,)
            runs = {g.name: {s: np.array([mu[str(p), e, s, d] for p in g.seeds]) for s in scen} for g in groups}
            for g in groups:
                v = runs[g.name]
                cells = [f"{x.mean():.2f} ± {x.std():.2f} [{x.min():.2f}–{x.max():.2f}]" for x in v.values()]
                lines.append(f"| {d:g} | {g.name} ({len(g.seeds)} seeds) | " + " | ".join(cells) + " |")
                for m in named:
                    ratio = [f"{v[s].mean() / mu[m, e, s, d]:.3f}" for s in scen]
                    lines.append(f"| {d:g} | … ÷ {m} | " + " | ".join(ratio) + " |")
                for o in groups:
                    if o is not g:
                        ratio = [f"{v[s].mean() / runs[o.name][s].mean():.3f}" for s in scen]
                        lines.append(f"| {d:g} | … ÷ {o.name}'s mean | " + " | ".join(ratio) + " |")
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


def run_cells(
    methods,
    distances_cm,
    n_realizations,
    seed=0,
    log=print,
    scenarios=SCENARIOS,
    noise="paper",
    robot=None,
    estimators=("nlls",),
):
    """All cells → list of row dicts (see COLUMNS), every method under ranging model ``noise``
    (on ``robot`` if given, see :func:`jaxuwb.assessment.evaluation.controller`), each estimated
    by every one of ``estimators`` on the very same runs."""
    for m in methods:
        evaluation.controller(m, noise, robot=robot)  # validate names up front
    rows = []
    total = len(methods) * len(scenarios)
    t0 = time.perf_counter()
    done = 0
    for m in methods:
        ctrl = evaluation.controller(m, noise, robot=robot)
        for name in scenarios:
            r = evaluation.rollout_cells(ctrl, [scenario(name, d / 100) for d in distances_cm], n_realizations, seed)
            for est in estimators:
                re = r if est == "nlls" else evaluation.reestimate(ctrl, r, est)
                labels = [
                    dict(method=m, estimator=est, scenario=name, distance_cm=d, n_realizations=n_realizations)
                    for d in distances_cm
                ]
                rows += evaluation.cell_rows(re, labels)
            done += 1
            el = time.perf_counter() - t0
            log(f"[{el:6.1f} s] {m:7s} {name:7s} done ({done}/{total}, ETA {el / done * (total - done):5.0f} s)")
    return rows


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
    lines = [f"## MLE μ (cm) by estimator: {arrow}", "", "| D (cm) | method | " + " | ".join(scen) + " |"]
    lines.append("|---|---|" + "---:|" * len(scen))
    for d in distances_cm:
        for m in methods:
            parts = [" → ".join(f"{cell[(m, e, s, d)]['mu_cm']:.1f}" for e in ests) for s in scen]
            lines.append(f"| {d:g} | {m} | " + " | ".join(parts) + " |")
    out = "\n".join(lines) + "\n"
    for e in ests:
        mine = [r for r in rows if r["estimator"] == e]
        body = _markdown(mine, methods, distances_cm, pairs).replace("\n## ", "\n### ").replace("## ", "### ", 1)
        out += f"\n## Estimator: {e}\n\n" + body
    return out


def _markdown(rows, methods, distances_cm, pairs: list[tuple[str, str]] | None = None) -> str:
    cell = {(r["method"], r["scenario"], r["distance_cm"]): r for r in rows}
    scen = list(dict.fromkeys(r["scenario"] for r in rows))  # the scenarios run, in order
    head = "| D (cm) | method | " + " | ".join(scen) + " |"
    lines = ["## MLE μ / σ (cm); best μ per distance and scenario in bold", "", head, "|---|---|" + "---:|" * len(scen)]
    for d in distances_cm:
        best = {s: min(cell[(m, s, d)]["mu_cm"] for m in methods) for s in scen}
        for m in methods:
            parts = []
            for s in scen:
                r = cell[(m, s, d)]
                txt = f"{r['mu_cm']:.1f} / {r['sigma_cm']:.1f}"
                parts.append(f"**{txt}**" if r["mu_cm"] == best[s] else txt)
            lines.append(f"| {d:g} | {m} | " + " | ".join(parts) + " |")
    lines += ["", "## Error median / 95th percentile (cm)", "", head, "|---|---|" + "---:|" * len(scen)]
    for d in distances_cm:
        for m in methods:
            parts = [f"{cell[(m, s, d)]['median_cm']:.1f} / {cell[(m, s, d)]['p95_cm']:.1f}" for s in scen]
            lines.append(f"| {d:g} | {m} | " + " | ".join(parts) + " |")
    pairs = twin_pairs(methods) if pairs is None else pairs
    if pairs:
        lines += [
            "",
            "## Error reduction of each active method over its static twin (%)",
            "",
            "| D (cm) | method | " + " | ".join(scen) + " |",
            "|---|---|" + "---:|" * len(scen),
        ]
        for d in distances_cm:
            for a, st in pairs:
                red = [100 * (1 - cell[(a, s, d)]["mu_cm"] / cell[(st, s, d)]["mu_cm"]) for s in scen]
                lines.append(f"| {d:g} | {a} vs {st} | " + " | ".join(f"{v:.0f}" for v in red) + " |")
    lines += [
        "",
        "## Fraction of steps in collision (‖p_t‖ < 35 cm), the largest over the distances run",
        "",
        "| method | " + " | ".join(scen) + " |",
        "|---|" + "---:|" * len(scen),
    ]
    for m in methods:
        worst = [max(cell[(m, s, d)]["collision_fraction"] for d in distances_cm) for s in scen]
        lines.append(f"| {m} | " + " | ".join(f"{v:.4f}" for v in worst) + " |")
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


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("campaign", __doc__)
    ap.add_argument("--realizations", type=int, default=1000, help="noisy realizations per cell (default: %(default)s)")
    _cli.add_output(ap, "campaign")
    ap.add_argument(
        "--methods",
        nargs="+",
        default=list(evaluation.METHODS),
        help="method names (any case) or policy checkpoints (default: %(default)s)",
    )
    ap.add_argument(
        "--distances",
        nargs="+",
        default=[str(d) for d in DISTANCES_CM],
        help="spawn distances in cm (default: %(default)s)",
    )
    ap.add_argument(
        "--scenarios",
        nargs="+",
        default=list(SCENARIOS),
        choices=list(SCENARIOS + HELDOUT_SCENARIOS),
        metavar="NAME",
        help="scenarios: the paper's and/or the held-out "
        + ", ".join(HELDOUT_SCENARIOS)
        + " (default: the paper's six)",
    )
    ap.add_argument(
        "--noise",
        type=str.lower,
        choices=list(NOISE_MODELS),
        default=None,
        help="ranging model every method is evaluated under (default: paper; with --robot, the robot's own)",
    )
    ap.add_argument(
        "--robot",
        type=Path,
        default=None,
        metavar="FILE.toml",
        help="evaluate on this robot (see robots/): the methods are SUL, GEO and checkpoints trained for it "
        "(default methods: SUL GEO)",
    )
    ap.add_argument("--seed", type=_cli.seed, default=0, help="noise seed (default: %(default)s)")
    ap.add_argument(
        "--estimators",
        nargs="+",
        default=["nlls", "ekf"],
        metavar="NAME",
        help="estimators, each on the same runs: nlls (the paper's metric), ekf (the tracking filter) "
        "(default: %(default)s)",
    )
    ap.add_argument(
        "--seeds-dir",
        type=Path,
        nargs="+",
        default=[],
        metavar="DIR",
        help="multi-seed training runs (python -m experiments.train --seeds … --out DIR): every seed is run, "
        "and seeds.md reports each run as mean ± std over its seeds against --methods",
    )
    ap.add_argument(
        "--no-figures",
        action="store_true",
        help="skip the rollout figures (seeds.png, drawn from the table, is still written)",
    )
    args = ap.parse_args(argv)
    if not 1 <= args.realizations <= evaluation.MAX_REALIZATIONS // 5:
        ap.error(f"--realizations must be in [1, {evaluation.MAX_REALIZATIONS // 5:,}], got {args.realizations}")
    args.robot_model = None
    try:
        if args.robot is not None:
            args.robot_model = robot_file.load(args.robot)
            if args.methods == list(evaluation.METHODS):
                args.methods = list(evaluation.ROBOT_METHODS)
        elif args.noise is None:
            args.noise = "paper"
        d_m_cm = 100 * (args.robot_model.d_m if args.robot_model is not None else 0.35)
        distances = parse_distances(args.distances, d_m_cm)
        methods = [evaluation.controller(m, args.noise, robot=args.robot_model).name for m in args.methods]
        args.groups = seed_groups(args.seeds_dir)
        for g in args.groups:
            for p in g.seeds:
                evaluation.controller(str(p), args.noise, robot=args.robot_model)
        args.estimators = list(dict.fromkeys(estimators.get(e)[0] for e in args.estimators))
    except (ValueError, OSError) as e:
        ap.error(str(e))
    try:
        with fileio.claim_dir(args.out, overwrite=args.overwrite):
            _campaign(methods, distances, args)
    except fileio.RunDirError as e:
        ap.error(str(e))
    return args.out


def _campaign(methods: list[str], distances: list[float], args) -> None:
    t0 = time.perf_counter()
    robot = args.robot_model
    named, groups = methods, args.groups
    methods = named + [str(p) for g in groups for p in g.seeds]
    rows = run_cells(
        methods,
        distances,
        args.realizations,
        args.seed,
        scenarios=args.scenarios,
        noise=args.noise,
        robot=robot,
        estimators=args.estimators,
    )
    table_s = time.perf_counter() - t0
    write_csv(rows, args.out / "results.csv")
    pairs = twin_pairs(methods, args.noise, robot)
    md = markdown(rows, methods, distances, pairs)
    noise = args.noise or f"the robot's own ({type(robot.noise).__name__})"
    md += (
        (f"\nRobot: {robot.name} ({args.robot}).\n" if robot is not None else "") + f"\nRanging model: {noise}.\n"
        f"\n{len(rows)} cells × {args.realizations} realizations in {table_s:.0f} s (wall-clock, compile included).\n"
    )
    fileio.write_text(args.out / "results.md", md)
    print("\n" + md)
    if groups:
        seeds_md = seeds_markdown(rows, named, groups, distances) + f"\nRanging model: {noise}.\n"
        fileio.write_text(args.out / "seeds.md", seeds_md)
        print(seeds_md)
        print(f"wrote {seeds_figure(rows, named, groups, distances, args.out / 'seeds.png')}")
    if not args.no_figures:
        first = [r for r in rows if r["estimator"] == args.estimators[0]]
        for p in figures(first, methods, distances, args.out, args.seed, args.noise, robot, pairs, args.estimators):
            print(f"wrote {p}")
    print(f"campaign done in {time.perf_counter() - t0:.0f} s → {args.out}")


if __name__ == "__main__":
    main()
