"""Design an anchor layout by gradient descent, and compare it with the hand-drawn ones.

    python -m experiments.layout [--anchors 3|4] [--objective static|active]
        [--noise paper|realistic|miluv] [--robot FILE.toml] [--form analytic|monte_carlo]
        [--reduction mean|worst] [--placement outline|inside] [--out DIR]

Optimises the layout of ``--anchors`` anchors on the robot's footprint (the paper's robot, or
``--robot``'s) for the objective (:mod:`jaxuwb.estimation.layout_objectives`): ``static``, the
error all around the robot at 0.7–2 m; ``active``, the error where a controller holds the tag
(from the hold distance to 10 cm beyond, ±15° ahead). It runs the analytic form from many
random starts (:func:`jaxuwb.geometry.layout_design.optimise`); with ``--form monte_carlo`` (the
default for ``active``) it also scores the Monte-Carlo NLLS form on every layout of a ``--grid`` grid of the mount and
polishes the best few by its gradient (the analytic form cannot see the NLLS's ghost fixes in the
near field: docs/layout.md). **The rule that picks the layout it ships**: among those
candidates (the robot's own layout among them, where it fits the mount), the lowest Monte-Carlo
value on draws that none of them was chosen on.

Prints and writes to ``--out``: ``layout.toml`` (a robot file with the optimised layout, for
``--robot``), ``layout.md`` / ``layout.csv`` (every objective's value for every layout: the
optimised one, IS, EQ, RT — SQ with 4 anchors — and the robot's own), ``layout.json`` (the
design and its settings) and ``layout.png`` (the GDOP and ℓ maps side by side).
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import jaxuwb as ju
from jaxuwb import fileio, tables
from jaxuwb.assessment import plots
from jaxuwb.commands import _cli
from jaxuwb.estimation import layout_objectives as objectives
from jaxuwb.geometry import layout_design
from jaxuwb.sim import robot as robot_file
from jaxuwb.sim.config import ALIGNED_HOLD_DISTANCE

COLUMNS = ("noise", "layout", "fits", "objective", "form", "value_cm", "mean_cm", "worst_cm", "mle_cm", "mle_worst_cm")
#: Monte-Carlo draws per point when scoring (the descent itself uses --samples)
SCORE_SAMPLES = 1024
#: how many of the grid's best layouts the Monte-Carlo gradient polishes
MC_STARTS = 4
#: mounting precision: the shipped layout is rounded to it (m)
PRECISION = 1e-4


def _baselines(n_anchors: int, robot) -> dict[str, np.ndarray]:
    names = ("IS", "EQ", "RT") if n_anchors == 3 else ("SQ",)
    out = {n: np.asarray(ju.anchors.get(n)) for n in names}
    own = robot.env_config().anchor_array
    if own.shape[0] == n_anchors and not any(np.allclose(own, a) for a in out.values()):
        out["robot"] = own
    return out


def design(args, robot, log=print) -> dict:
    """The optimised layout and how it was found: a dict with ``anchors`` (N, 2) m, the
    ``candidates`` and their fresh Monte-Carlo values (cm), the optimiser's ``curve``, ``seconds``."""
    mount = layout_design.Mount(robot.footprint, placement=args.placement, min_spacing=args.min_spacing)
    common = dict(use=args.objective, noise=args.noise, reduction=args.reduction, hold_distance=args.hold_distance)
    analytic = objectives.LayoutObjective(**common)
    mc = objectives.LayoutObjective(**common, form="monte_carlo", n_samples=args.samples)
    key = jax.random.key(args.seed)
    t0 = time.perf_counter()
    found = layout_design.optimise(
        objectives.objective_fn(analytic, robot.footprint),
        mount,
        key=key,
        n_anchors=args.anchors,
        n_starts=args.starts,
        steps=args.steps,
    )
    log(
        f"[{time.perf_counter() - t0:5.1f} s] analytic form, {args.starts} starts × {args.steps} steps: "
        f"{100 * found.value:.2f} cm"
    )
    candidates = {"analytic optimum": found.anchors}
    curve = found.curve
    if args.form == "monte_carlo":
        f_mc = objectives.objective_fn(mc, robot.footprint, key=jax.random.fold_in(key, 1), n_anchors=args.anchors)
        grid = layout_design.grid_layouts(mount, args.anchors, args.grid)
        values = layout_design.scan(f_mc, grid)
        order = np.argsort(values)[:MC_STARTS]
        log(
            f"[{time.perf_counter() - t0:5.1f} s] Monte-Carlo form on every layout of a {100 * args.grid:g} cm grid "
            f"({len(grid):,}): best {100 * values[order[0]]:.2f} cm"
        )
        polished = layout_design.optimise(
            f_mc, mount, key=key, init=jnp.asarray(grid[order]), steps=max(args.steps // 3, 1), learning_rate=0.002
        )
        for i, a in enumerate(polished.layouts):
            if mount.violation(a) <= 1e-3:
                candidates[f"grid best {i + 1}, polished"] = a
            candidates[f"grid best {i + 1}"] = grid[order[i]]
        curve = polished.curve
        log(
            f"[{time.perf_counter() - t0:5.1f} s] gradient polish of the {len(order)} best: "
            f"{100 * polished.value:.2f} cm"
        )
    own = robot.env_config().anchor_array
    if own.shape[0] == args.anchors and mount.violation(own) <= 1e-3:
        candidates["robot's own layout"] = own  # nothing is shipped that does not beat it
    for name in [n for n, a in candidates.items() if not bool(ju.anchors.nondegenerate(jnp.asarray(a)))]:
        log(f"left out the {name}: its anchors are collinear or coincide")  # no 2-D fix: nothing to score
        del candidates[name]
    judge = dataclasses.replace(mc, n_samples=SCORE_SAMPLES)
    fresh = jax.random.fold_in(key, 2)
    scores = {n: objectives.score(judge, a, robot.footprint, key=fresh)["value"] for n, a in candidates.items()}
    pick = min(scores, key=scores.get)
    chosen = np.round(np.asarray(candidates[pick], np.float64) / PRECISION) * PRECISION + 0.0
    log(f"[{time.perf_counter() - t0:5.1f} s] picked the {pick} (fresh Monte-Carlo {scores[pick]:.2f} cm)")
    return dict(
        anchors=chosen,
        picked=pick,
        candidates={
            n: dict(anchors=np.asarray(a).round(5).tolist(), mc_cm=round(scores[n], 3)) for n, a in candidates.items()
        },
        curve=np.asarray(curve),
        seconds=time.perf_counter() - t0,
        mount=mount,
    )


def score_rows(layouts: dict, args, robot, mount) -> list[dict]:
    """Every objective (use × form) under the paper's model and ``--noise`` for every layout."""
    rows = []
    key = jax.random.fold_in(jax.random.key(args.seed), 2)
    for noise in dict.fromkeys(("paper", args.noise)):
        for use in objectives.USES:
            for form in objectives.FORMS:
                ob = objectives.LayoutObjective(
                    use=use,
                    noise=noise,
                    form=form,
                    reduction=args.reduction,
                    hold_distance=args.hold_distance,
                    n_samples=SCORE_SAMPLES if use == "active" else SCORE_SAMPLES // 8,
                )
                for name, a in layouts.items():
                    s = objectives.score(ob, a, robot.footprint, key=key)
                    rows.append(
                        dict(
                            noise=noise,
                            layout=name,
                            fits="yes" if mount.violation(a) <= 1e-3 else "no",
                            objective=use,
                            form=form,
                            value_cm=s["value"],
                            mean_cm=s["mean"],
                            worst_cm=s["worst"],
                            mle_cm=s["mle"],
                            mle_worst_cm=s["mle_worst"],
                        )
                    )
    return rows


def markdown(rows: list[dict], layouts: dict, args, found: dict) -> str:
    names = list(layouts)
    lines = [
        f"## Layout design: {args.anchors} anchors, {args.objective} objective ({args.reduction}), "
        f"designed under the {args.noise} ranging model",
        "",
    ]
    table = [
        [
            n,
            ", ".join(f"({x:+.3f}, {y:+.3f})" for x, y in np.asarray(layouts[n])),
            next(r["fits"] for r in rows if r["layout"] == n),
        ]
        for n in names
    ]
    lines += tables.markdown(["layout", "anchors (m)", "on the footprint"], table, "lll")
    lines += [
        "",
        f"Objective values (cm, the {'largest' if args.reduction == 'worst' else 'mean'} over the region): "
        "analytic, the linearised NLLS RMSE (σ·GDOP under the paper's model); MC, the NLLS's Monte-Carlo "
        "RMSE and MLE (the paper's metric, what the Monte-Carlo form minimises).",
        "",
    ]
    for noise in dict.fromkeys(("paper", args.noise)):
        head = [f"{u} {f}" for u in objectives.USES for f in ("analytic", "MC RMSE", "MC MLE")]
        table = []
        for n in names:
            cells = []
            for u in objectives.USES:
                a = next(
                    r for r in rows if (r["noise"], r["layout"], r["objective"], r["form"]) == (noise, n, u, "analytic")
                )
                m = next(
                    r
                    for r in rows
                    if (r["noise"], r["layout"], r["objective"], r["form"]) == (noise, n, u, "monte_carlo")
                )
                if args.reduction == "worst":
                    cells += [f"{a['worst_cm']:.2f}", f"{m['worst_cm']:.2f}", f"{m['mle_worst_cm']:.2f}"]
                else:
                    cells += [f"{a['mean_cm']:.2f}", f"{m['mean_cm']:.2f}", f"{m['mle_cm']:.2f}"]
            table.append([n, *cells])
        lines += [f"**{noise} ranging**", "", *tables.markdown(["layout", *head], table), ""]
    lines.append(
        f"Picked: the {found['picked']} (the lowest Monte-Carlo value on fresh draws among "
        + ", ".join(f"{k}: {v['mc_cm']:.2f} cm" for k, v in found["candidates"].items())
        + f"). Optimisation: {found['seconds']:.1f} s."
    )
    return "\n".join(lines) + "\n"


def figure(layouts: dict, args, robot):
    xs = np.arange(-2.0, 2.0 + 1e-9, 0.02)
    grid = np.stack(np.meshgrid(xs, xs, indexing="ij"), -1)
    panels = {n: (a, np.asarray(ju.gdop(grid, a)), np.asarray(ju.loss(grid, a))) for n, a in layouts.items()}
    region = objectives.LayoutObjective(use=args.objective, hold_distance=args.hold_distance).region()
    return plots.layouts_figure(
        panels, xs, xs, robot.footprint, region.points, f"{args.objective} objective: its region in orange"
    )


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("layout", __doc__)
    ap.add_argument("--anchors", type=int, default=3, choices=(3, 4), help="anchors to place (default: %(default)s)")
    ap.add_argument("--objective", choices=objectives.USES, default="active", help="(default: %(default)s)")
    ap.add_argument(
        "--noise",
        type=str.lower,
        choices=objectives.DESIGN_NOISES,
        default="paper",
        help="(default: %(default)s; any case)",
    )
    ap.add_argument(
        "--robot",
        type=Path,
        default=None,
        metavar="FILE.toml",
        help="the robot whose footprint to use (default: the paper's)",
    )
    ap.add_argument(
        "--form",
        choices=objectives.FORMS,
        default=None,
        help="the form to optimise (default: monte_carlo for active, whose near field the analytic form "
        "misjudges; analytic for static)",
    )
    ap.add_argument("--reduction", choices=layout_design.REDUCTIONS, default="mean", help="(default: %(default)s)")
    ap.add_argument("--placement", choices=layout_design.PLACEMENTS, default="outline", help="(default: %(default)s)")
    ap.add_argument(
        "--min-spacing", type=float, default=0.10, help="metres between any two anchors (default: %(default)s)"
    )
    ap.add_argument(
        "--hold-distance", type=float, default=ALIGNED_HOLD_DISTANCE, help="active objective, m (default: %(default)s)"
    )
    ap.add_argument("--starts", type=int, default=64, help="random starts (default: %(default)s)")
    ap.add_argument("--steps", type=int, default=300, help="steps per start (default: %(default)s)")
    ap.add_argument(
        "--samples", type=int, default=256, help="Monte-Carlo draws per point while descending (default: %(default)s)"
    )
    ap.add_argument("--grid", type=float, default=0.035, help="Monte-Carlo search grid step, m (default: %(default)s)")
    ap.add_argument("--seed", type=_cli.seed, default=0, help="(default: %(default)s)")
    ap.add_argument("--no-figures", action="store_true", help="write the tables only")
    _cli.add_output(ap, "layout")
    args = ap.parse_args(argv)
    if args.form is None:
        args.form = "monte_carlo" if args.objective == "active" else "analytic"
    if not (1 <= args.starts <= 4096 and 1 <= args.steps <= 100_000 and 2 <= args.samples <= 100_000):
        ap.error("--starts must be in [1, 4096], --steps in [1, 100000], --samples in [2, 100000]")
    if not (np.isfinite(args.grid) and 0.005 <= args.grid <= 1.0):
        ap.error(f"--grid must be in [0.005, 1] m, got {args.grid}")
    if not (np.isfinite(args.min_spacing) and 0 <= args.min_spacing < 10):
        ap.error(f"--min-spacing must be in [0, 10) m, got {args.min_spacing}")
    try:
        robot = robot_file.load(args.robot) if args.robot else robot_file.Robot(name="gopigo3-dwm1001-isosceles")
        objectives.LayoutObjective(hold_distance=args.hold_distance)
        mount = layout_design.Mount(robot.footprint, placement=args.placement, min_spacing=args.min_spacing)
        layout_design.check_design(mount, args.anchors, args.grid if args.form == "monte_carlo" else None)
    except (FileNotFoundError, ValueError) as e:
        ap.error(str(e))
    reach = 0.5 * float(np.hypot(*robot.footprint))
    if not reach < robot.d_m:  # a layout on the footprint could put an anchor outside the body
        ap.error(
            f"{robot.name}: its footprint reaches {reach:.3f} m from the centre, beyond its collision distance "
            f"d_m = {robot.d_m} m, so an anchor on it would lie outside the body; give the robot a d_m past its corners"
        )
    with _cli.claimed(ap, args):
        found = design(args, robot)
        layouts = {"optimised": found["anchors"], **_baselines(args.anchors, robot)}
        rows = score_rows(layouts, args, robot, found["mount"])
        md = markdown(rows, layouts, args, found)
        _cli.write_tables(args.out, "layout", rows, COLUMNS, md)
        try:
            new = dataclasses.replace(
                robot,
                name=f"{robot.name}-{args.objective}-{args.noise}",
                anchors=tuple(map(tuple, found["anchors"].tolist())),
            )
        except ValueError as e:
            raise ValueError(f"the optimised layout is not a valid robot: {e}") from None
        fileio.write_text(
            args.out / "layout.toml",
            robot_file.to_toml(
                new,
                f"{robot.name} with anchors placed by python -m experiments.layout\n"
                f"(--anchors {args.anchors} --objective {args.objective} --noise {args.noise} --form {args.form})",
            ),
        )
        record = dict(
            anchors=np.round(found["anchors"], 6).tolist(),
            picked=found["picked"],
            candidates=found["candidates"],
            seconds=round(found["seconds"], 2),
            settings={k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
        )
        fileio.write_text(args.out / "layout.json", json.dumps(record, indent=2) + "\n")
        if not args.no_figures:
            plots.save(figure(layouts, args, robot), args.out / "layout.png", dpi=100)
        print(
            f"wrote {args.out}/layout.toml, layout.md, layout.csv, layout.json"
            + ("" if args.no_figures else ", layout.png")
        )
    return args.out


if __name__ == "__main__":
    main()
