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

import numpy as np

from jaxuwb import fileio
from jaxuwb.assessment import evaluation
from jaxuwb.commands import _cli
from jaxuwb.commands.campaign_report import (  # noqa: F401
    COLUMNS,
    Group,
    _markdown,
    figures,
    filter_trajectory,
    markdown,
    seeds_figure,
    seeds_markdown,
    twin_pairs,
    write_csv,
)
from jaxuwb.estimation import estimators
from jaxuwb.sensing.noise import NOISE_MODELS
from jaxuwb.sim import robot as robot_file
from jaxuwb.sim.scenarios import HELDOUT_SCENARIOS, MAX_DISTANCE, SCENARIOS, scenario

DISTANCES_CM = tuple(round(100 * d) for d in evaluation.DISTANCES_M)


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
            motions = [scenario(name, d / 100) for d in distances_cm]
            labels = [
                dict(method=m, estimator=None, scenario=name, distance_cm=d, n_realizations=n_realizations)
                for d in distances_cm
            ]
            rows += evaluation.score(ctrl, motions, labels, n_realizations, seed, tuple(estimators))
            done += 1
            el = time.perf_counter() - t0
            log(f"[{el:6.1f} s] {m:7s} {name:7s} done ({done}/{total}, ETA {el / done * (total - done):5.0f} s)")
    return rows


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("campaign", __doc__)
    ap.add_argument(
        "--realizations",
        type=_cli.count(1, evaluation.MAX_REALIZATIONS // 5),
        default=1000,
        help="noisy realizations per cell (default: %(default)s)",
    )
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
