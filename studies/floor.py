"""The open-loop floor: how well any controller could do on each evaluation motion.

    python -m studies.floor [--noises paper realistic] [--scenarios line circle square]
                                [--distance 0.85] [--realizations 200] [--iterations 200]
                                [--starts METHOD …] [--out runs/floor] [--overwrite] [--smoke]

For every ranging model and motion, the AnchorBot's whole action sequence (30 s, 300 actions, open
loop, knowing the TagBot's path) is optimised by gradient through the simulator and the tracking
filter over 64 noise realizations (``jaxuwb.assessment.trajopt``), once from each ``--starts``
method's own actions (default: the weave, GEO-IS-tracking, and the shipped AUL-IS-robust), keeping
the best on those realizations. It is then scored with the filter on the evaluation's ``--realizations`` realizations,
beside the baselines on the very same ones. Writes ``results.csv`` (every cell: filtered MLE, its
spread, collisions, hold distance and bearing spread from 5 s on), ``results.md``, ``actions.npz``
(every kept sequence, ``<noise>/<scenario>``, and its objective per iteration,
``<noise>/<scenario>/objective``), ``objective.png`` and ``floor.png`` (the floor's and the weave's
paths on each motion).
"""

from __future__ import annotations

import dataclasses
import io
import time
from pathlib import Path

import numpy as np

from jaxuwb import fileio, tables
from jaxuwb.assessment import evaluation, plots, trajopt
from jaxuwb.commands import _cli
from jaxuwb.control.methods import controller
from jaxuwb.sim.scenarios import DYNAMIC_SCENARIOS, scenario

#: the methods every floor is set beside: the weave (the issue's reference), the strongest geometric
#: baseline and the shipped robust policy; the first is the one the floor is compared with
BASELINES = ("GEO-IS-tracking", "GEO-IS-weave", "AUL-IS-robust")
NOISES = ("paper", "realistic")
COLUMNS = (
    "noise",
    "scenario",
    "method",
    "n_realizations",
    "mu_cm",
    "sigma_cm",
    "p95_cm",
    "collision_fraction",
    "distance_m",
    "bearing_sd_deg",
    "seconds",
    "start",
)


def cell(noise: str, name: str, args, config: trajopt.FloorConfig):
    """One motion under one ranging model: the floor and the baselines, scored on the same realizations."""
    motion = scenario(name, args.distance, args.duration)
    env = controller(BASELINES[0], noise).env
    starts = {m: trajopt.start_actions(m, noise, motion, env, args.duration) for m in args.starts}
    print(f"{noise} ranging, {name}: optimising {args.duration / env.t_s:.0f} actions", flush=True)
    chosen, floors = trajopt.best_start(env, motion, starts, config)
    floor = floors[chosen]
    print(
        " ".join(f"{m}: objective {100 * f.history[f.best, 0]:.2f} cm;" for m, f in floors.items())
        + f" kept {chosen}'s"
    )
    rows, rollouts = [], {}
    entries = [("floor", trajopt.open_loop(env, floor.actions, "floor"), sum(f.seconds for f in floors.values()))]
    entries += [(m, controller(m, noise), 0.0) for m in BASELINES]
    for method, ctrl, seconds in entries:
        s = trajopt.score(
            ctrl, motion, args.realizations, duration=args.duration, hold_after=min(5.0, args.duration / 2)
        )
        rollouts[method] = s.rollout
        rows.append(
            dict(
                noise=noise,
                scenario=name,
                method=method,
                n_realizations=args.realizations,
                mu_cm=s.stats.mu_cm,
                sigma_cm=s.stats.sigma_cm,
                p95_cm=s.stats.p95_cm,
                collision_fraction=s.stats.collision_fraction,
                distance_m=s.distance_m,
                bearing_sd_deg=s.bearing_sd_deg,
                seconds=seconds,
                start=chosen if method == "floor" else "",
            )
        )
    return rows, floor, rollouts


def summarize(rows: list[dict], noises, scenarios) -> str:
    """Per ranging model: each method's filtered MLE (cm) with its hold distance and bearing spread,
    and the floor as a fraction of the weave's."""
    at = {(r["noise"], r["scenario"], r["method"]): r for r in rows}
    lines = [
        "Filtered MLE μ (cm) at the evaluation's realizations; in brackets the hold distance (m) and "
        "bearing spread (°) from 5 s on, and the fraction of steps in collision where it is not 0.",
        "",
    ]
    for noise in noises:
        table = []
        for method in ("floor",) + BASELINES:
            cells = []
            for s in scenarios:
                r = at[noise, s, method]
                col = f", collisions {r['collision_fraction']:.1g}" if r["collision_fraction"] > 0 else ""
                cells.append(f"{r['mu_cm']:.2f} ({r['distance_m']:.2f} m, {r['bearing_sd_deg']:.0f}°{col})")
            table.append([method, *cells])
        ratio = [at[noise, s, "floor"]["mu_cm"] / at[noise, s, BASELINES[0]]["mu_cm"] for s in scenarios]
        table.append([f"floor ÷ {BASELINES[0]}", *(f"{x:.2f}" for x in ratio)])
        table.append(["the floor's start", *(at[noise, s, "floor"]["start"] for s in scenarios)])
        lines += [f"## {noise} ranging", "", *tables.markdown(["method", *scenarios], table), ""]
    return "\n".join(lines)


def figures(floors: dict, rollouts: dict, out: Path) -> None:
    """``objective.png``: the kept search's objective per iteration, every cell; ``floor.png``: per
    cell, realization 0's paths under the floor and under the weave (:data:`BASELINES`' first)."""
    curves = {f"{noise}, {name}": f.history[:, 0] for (noise, name), f in floors.items()}
    plots.save(plots.objective_figure(curves), out / "objective.png")
    keep = ("floor", BASELINES[0])
    panels = [
        (f"{noise} ranging, {name}", {m: (r.pose[0], r.tag[0]) for m, r in rollouts[noise, name].items() if m in keep})
        for noise, name in floors
    ]
    plots.save(plots.paths_figure(panels), out / "floor.png")


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("studies.floor", __doc__)
    ap.add_argument("--noises", nargs="+", choices=NOISES, default=list(NOISES))
    ap.add_argument("--scenarios", nargs="+", choices=DYNAMIC_SCENARIOS, default=list(DYNAMIC_SCENARIOS))
    ap.add_argument(
        "--distance", type=float, default=0.85, help="the TagBot's spawn distance, m (default: %(default)s)"
    )
    ap.add_argument(
        "--realizations",
        type=_cli.count(1, 10_000),
        default=200,
        help="scoring realizations per cell (default: %(default)s)",
    )
    ap.add_argument("--iterations", type=_cli.count(1, 100_000), default=trajopt.FloorConfig.iterations)
    ap.add_argument(
        "--starts",
        nargs="+",
        default=[BASELINES[0], BASELINES[2]],
        help="the methods whose actions start a search each; the best on the optimisation realizations is kept "
        "(default: %(default)s)",
    )
    ap.add_argument("--smoke", action="store_true", help="a 3 s episode, 2 iterations, 4 realizations (CI)")
    _cli.add_output(ap, "runs/floor")
    args = ap.parse_args(argv)
    try:
        for m in args.starts:
            controller(m, "paper")
    except (ValueError, OSError) as e:
        ap.error(str(e))
    config = trajopt.FloorConfig(iterations=args.iterations)
    args.duration = evaluation.DURATION_S
    if args.smoke:
        config = dataclasses.replace(config, iterations=2, realizations=2, chunk=1)
        args.duration, args.realizations = 3.0, 4
    with _cli.claimed(ap, args) as out:
        rows, floors, rollouts, t0 = [], {}, {}, time.perf_counter()
        for noise in args.noises:
            for name in args.scenarios:
                got, floors[noise, name], rollouts[noise, name] = cell(noise, name, args, config)
                rows += got
        md = summarize(rows, args.noises, args.scenarios)
        _cli.write_tables(out, "results", rows, COLUMNS, md)
        buf = io.BytesIO()
        arrays = {f"{noise}/{name}": f.actions for (noise, name), f in floors.items()}
        arrays |= {f"{noise}/{name}/objective": f.history[:, 0] for (noise, name), f in floors.items()}
        np.savez(buf, **arrays)
        fileio.atomic_write(out / "actions.npz", lambda fh: fh.write(buf.getvalue()))
        figures(floors, rollouts, out)
        print(f"done in {time.perf_counter() - t0:.0f} s: {out}")
    return out


if __name__ == "__main__":
    main()
