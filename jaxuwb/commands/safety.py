"""The safety table: how often each method collides, with and without the safety layer.

    python -m experiments.safety [--realizations 1000] [--methods …] [--miluv] [--out DIR]
    python -m experiments.safety --robot robots/anchorbot-tof.toml [--seeds 0 1 2 3]
        [--fault none|dropout|dead|latency] [--out DIR]

Every method (default: the shipped policies and GEO-IS), without and with the safety layer (the
tuning for the condition's ranging kind: each tuned controller's own,
``jaxuwb.safety.barrier.TUNED_FOR``, the others ``TUNED``; chosen by ``studies.tune_safety``'s
rule), on every Table-I
scenario at every campaign distance and every held-out motion at 85 and 150 cm, under four
conditions: the paper's ranging with the ideal drive train, realistic ranging with the ideal one,
with the realistic one, and with the realistic one at twice its lag (``--miluv``: the model
fitted to real ranges with those three drive trains instead). Each cell is
``--realizations`` noisy realizations of 30 s. Writes ``results.csv`` (every cell: steps in
collision, collision fraction, NLLS MLE), ``results.md`` (per method and condition: cells with any step in collision,
the largest fraction, the MLE) and ``shielding.png``.

``--robot FILE``: a robot file of the paper's body (its anchors, limits and collision distance)
with a proximity ring (``[proximity]``); every method then runs on that body with the ring, under
realistic and ``miluv`` ranging with the realistic drive train and twice its lag, at each of
``--seeds``, in three states: no safety layer, the UWB barrier alone, and the barrier followed by
the collision monitor on the ring (``jaxuwb.safety.monitor``). Each cell also reports the monitor's
**false stops** (steps it stopped the robot while the tag was more than :data:`FALSE_STOP_M` away)
and the fraction of steps it held the robot stopped. ``--fault`` degrades the ring: ``dropout`` (1 %
of its readings lost), ``dead`` (its forward sensor dead) or ``latency`` (its readings a period
later than the file says, or twice as late).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator

import numpy as np

from jaxuwb import tables
from jaxuwb.assessment import evaluation
from jaxuwb.commands import _cli
from jaxuwb.commands.campaign import DISTANCES_CM
from jaxuwb.deploy.checkpoint import SHIPPED
from jaxuwb.safety import shielding
from jaxuwb.safety.tuning import FALSE_STOP_M, SAFETY_TUNING_ACTUATION, stop_steps
from jaxuwb.sim import robot as robot_file
from jaxuwb.sim.config import EnvConfig
from jaxuwb.sim.scenarios import HELDOUT_SCENARIOS, SCENARIOS, scenario

#: condition → (ranging model, drive train)
CONDITIONS = {
    "paper ranging, ideal drive": ("paper", "ideal"),
    "realistic ranging, ideal drive": ("realistic", "ideal"),
    "realistic ranging, realistic drive": ("realistic", "realistic"),
    "realistic ranging, realistic drive at 2× lag": ("realistic", SAFETY_TUNING_ACTUATION),
}
#: the conditions under the ranging fitted to real DW1000 ranges (``--miluv``): the realistic
#: ranging's three drive trains
MILUV_CONDITIONS = {
    cond.replace("realistic ranging", "miluv ranging"): ("miluv", drive)
    for cond, (noise, drive) in CONDITIONS.items()
    if noise == "realistic"
}
#: the conditions of the table on a robot with a proximity ring (``--robot``): realistic and
#: fitted ranging, the realistic drive train and twice its lag
RING_CONDITIONS = {
    cond: spec for cond, spec in {**CONDITIONS, **MILUV_CONDITIONS}.items() if spec[0] != "paper" and spec[1] != "ideal"
}
#: the faults of the ring ``--fault`` applies (see the module docstring)
FAULTS = ("none", "dropout", "dead", "latency")
HELDOUT_DISTANCES_CM = (85, 150)
COLUMNS = (
    "condition",
    "method",
    "shield",
    "seed",
    "fault",
    "scenario",
    "distance_cm",
    "n_realizations",
    "collision_steps",
    "collision_fraction",
    "mu_cm",
    "false_stop_steps",
    "false_stop_fraction",
    "stopped_fraction",
)


def cells() -> list[tuple[str, tuple[float, ...]]]:
    """(scenario, distances cm): the Table-I scenarios at the campaign's distances, the held-out ones at 85 and 150."""
    return [(s, DISTANCES_CM) for s in SCENARIOS] + [(s, HELDOUT_DISTANCES_CM) for s in HELDOUT_SCENARIOS]


def cell_runs(ctrl, n_realizations: int, seed: int = 0) -> Iterator[tuple]:
    """(scenario, distance cm, collision (runs, steps) bool, error (runs, steps) m, and where the
    monitor ran its zone and the tag's distance (runs, steps), else ``None, None``) of the controller
    ``ctrl`` on every cell of :func:`cells`, with the table's noise keys for ``seed``."""
    for name, distances in cells():
        ((_, c),) = evaluation.runs(ctrl, [scenario(name, d / 100) for d in distances], n_realizations, seed).items()
        for i, d in enumerate(distances):
            zone, dist = (None, None) if c.zone is None else (c.zone[i], c.distance[i])
            yield name, d, c.collision[i], c.error[i], zone, dist


def cell_metrics(name: str, d: float, col: np.ndarray, err: np.ndarray, zone=None, dist=None) -> dict:
    """One cell's entry of a row (see :data:`COLUMNS`) from :func:`cell_runs`: its steps in
    collision, their fraction and the NLLS MLE (cm); with the monitor, its false stops (their count
    and fraction of the steps) and the fraction of steps it held the robot stopped (0 without it)."""
    stopped, false = (np.zeros(col.shape, bool),) * 2 if zone is None else stop_steps(zone, dist)
    return dict(
        scenario=name,
        distance_cm=d,
        collision_steps=int(col.sum()),
        collision_fraction=float(col.mean()),
        mu_cm=100 * float(err.mean()),
        false_stop_steps=int(false.sum()),
        false_stop_fraction=float(false.mean()),
        stopped_fraction=float(stopped.mean()),
    )


def faulty(ring, fault: str):
    """``ring`` with ``fault`` (:data:`FAULTS`): 1 % of readings lost, the forward sensor dead, or
    its latency doubled (one period where it has none)."""
    if fault not in FAULTS:
        raise ValueError(f"unknown fault {fault!r}; valid: {', '.join(FAULTS)}")
    if fault == "dropout":
        return dataclasses.replace(ring, dropout_prob=max(ring.dropout_prob, 0.01))
    if fault == "dead":
        return dataclasses.replace(ring, dead=tuple(sorted({*ring.dead, 0})))
    if fault == "latency":
        return dataclasses.replace(ring, latency_steps=max(1, 2 * ring.latency_steps))
    return ring


def states(plain, ring) -> list[tuple[str, object]]:
    """The safety states a table row runs ``plain`` in: without a ring, off and on (the barrier);
    with ``ring``, off, the barrier alone, and the barrier followed by the collision monitor."""
    if ring is None:
        return [("off", plain), ("on", shielding.shielded(plain))]
    ringed = plain._replace(env=dataclasses.replace(plain.env, proximity=ring))
    return [("off", ringed), ("barrier", shielding.shielded(plain)), ("barrier+monitor", shielding.shielded(ringed))]


def run(
    methods: list[str],
    n_realizations: int,
    seed: int = 0,
    log=print,
    conditions: dict = CONDITIONS,
    ring=None,
    seeds: tuple[int, ...] | None = None,
    fault: str = "none",
) -> list[dict]:
    """Every condition of ``conditions`` × method × safety state (:func:`states`; ``ring``: the
    proximity ring every method's robot carries, with ``fault``) × seed (``seeds``, default
    ``(seed,)``) × cell → rows (see :data:`COLUMNS`)."""
    seeds = (seed,) if seeds is None else tuple(seeds)
    ring = None if ring is None else faulty(ring, fault)
    rows, t0, done = [], time.perf_counter(), 0
    total = len(conditions) * len(methods) * (2 if ring is None else 3) * len(seeds)
    for cond, (noise, drive) in conditions.items():
        for m in methods:
            plain = evaluation.controller(m, noise, drive)
            for shield, ctrl in states(plain, ring):
                for s in seeds:
                    for cell in cell_runs(ctrl, n_realizations, s):
                        rows.append(
                            dict(
                                condition=cond,
                                method=plain.name,
                                shield=shield,
                                seed=s,
                                fault=fault,
                                n_realizations=n_realizations,
                                **cell_metrics(*cell),
                            )
                        )
                    done += 1
                    el = time.perf_counter() - t0
                    eta = el / done * (total - done)
                    log(f"[{el:6.0f} s] {cond}: {m}, safety {shield}, seed {s} ({done}/{total}, ETA {eta:5.0f} s)")
    return rows


def summary(rows: list[dict]) -> tuple[int, float, float]:
    """Of a set of cells' rows: how many have any step in collision, the largest collision
    fraction, and the mean NLLS MLE (cm) of the Table-I cells at 70 and 85 cm among them."""
    hits = sum(r["collision_fraction"] > 0 for r in rows)
    worst = max((r["collision_fraction"] for r in rows), default=0.0)
    mle = float(np.mean([r["mu_cm"] for r in rows if r["scenario"] in SCENARIOS and r["distance_cm"] in (70, 85)]))
    return hits, worst, mle


def stops(rows: list[dict]) -> tuple[float, float]:
    """Of a set of cells' rows: the monitor's false stops and its stopped time, each as a fraction
    of the Table-I cells' steps (0 where no monitor ran)."""
    sel = [r for r in rows if r["scenario"] in SCENARIOS]
    return tuple(float(np.mean([r.get(k, 0.0) for r in sel])) for k in ("false_stop_fraction", "stopped_fraction"))


def markdown(rows: list[dict], methods: list[str]) -> str:
    n_cells = sum(len(d) for _, d in cells())
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    shields = list(dict.fromkeys(r["shield"] for r in rows))
    seeds = sorted({r.get("seed", 0) for r in rows})
    ring = "barrier+monitor" in shields
    lines = [
        "# The safety table",
        "",
        f"Per method, condition and safety layer: the cells (of {n_cells}: Table-I at "
        f"{'/'.join(map(str, DISTANCES_CM))} cm, held-out at {'/'.join(map(str, HELDOUT_DISTANCES_CM))} cm"
        + (
            f"; at each of the noise seeds {', '.join(map(str, seeds))}, so of {n_cells * len(seeds)}"
            if len(seeds) > 1
            else ""
        )
        + ") with any step in collision, the largest collision fraction, and the NLLS MLE (cm) on the Table-I "
        "cells at 70 and 85 cm"
        + (
            f"; then the monitor's false stops (stops with the tag beyond {FALSE_STOP_M} m) and its stopped time, "
            "as fractions of the Table-I cells' steps"
            if ring
            else ""
        )
        + f"; {rows[0]['n_realizations']} realizations per cell"
        + (f"; ring fault: {rows[0]['fault']}" if rows[0].get("fault", "none") != "none" else "")
        + ".",
        "",
    ]
    table = []
    for m in dict.fromkeys(r["method"] for r in rows):
        for shield in shields:
            out = []
            for cond in conditions:
                sel = [r for r in rows if r["method"] == m and r["shield"] == shield and r["condition"] == cond]
                hits, worst, mle = summary(sel)
                cell = f"{hits} · {worst:.4f} · {mle:.1f}"
                if ring:
                    false, stopped = stops(sel)
                    cell += f" · {false:.4f} · {stopped:.4f}"
                out.append(cell)
            table.append([m, shield, *out])
    lines += tables.markdown(["method", "safety layer", *conditions], table, "l" * (len(conditions) + 2))
    last = shields[-1]
    lines += ["", f"Cells with a collision, with the layer on ({last}):", ""]
    hits = [r for r in rows if r["shield"] == last and r["collision_fraction"] > 0]
    for r in sorted(hits, key=lambda r: -r["collision_fraction"])[:30]:
        lines.append(
            f"- {r['method']}, {r['condition']}: {r['scenario']} at {r['distance_cm']:g} cm"
            + (f", seed {r['seed']}" if len(seeds) > 1 else "")
            + f", {r['collision_fraction']:.4f}"
        )
    if not hits:
        lines.append("- none")
    return "\n".join(lines) + "\n"


def figure(rows: list[dict], path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [s for s, _ in cells()]
    methods = list(dict.fromkeys(r["method"] for r in rows))
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    fig, axes = plt.subplots(1, len(conditions), figsize=(4.2 * len(conditions), 4.2), sharey=True)
    for ax, cond in zip(axes, conditions):
        for k, m in enumerate(methods):
            for shield, style in zip(dict.fromkeys(r["shield"] for r in rows), ("o--", "s-", "^-")):
                y = [
                    max(
                        r["collision_fraction"]
                        for r in rows
                        if (r["condition"], r["method"], r["shield"], r["scenario"]) == (cond, m, shield, s)
                    )
                    for s in names
                ]
                ax.plot(
                    range(len(names)),
                    np.maximum(y, 1e-6),
                    style,
                    color=f"C{k}",
                    label=f"{m} (safety {shield})",
                )
        ax.set_yscale("log")
        ax.set_ylim(5e-7, 0.5)
        ax.set_xticks(range(len(names)), names, rotation=60)
        ax.set_title(cond, fontsize=9)
        ax.axhline(1e-6, color="k", lw=0.5)
    axes[0].set_ylabel("largest collision fraction over distances (1e-6: none)")
    axes[-1].legend(fontsize=6, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def add_cell_arguments(ap, realizations: int) -> None:
    """``--realizations`` (default ``realizations``) and ``--seed`` of the table's cells."""
    ap.add_argument(
        "--realizations",
        type=_cli.count(1, evaluation.MAX_REALIZATIONS // 5),
        default=realizations,
        help="noisy realizations per cell (default: %(default)s)",
    )
    ap.add_argument("--seed", type=_cli.seed, default=0, help="noise seed (default: %(default)s)")


def check_cell_arguments(ap, args) -> None:
    """A usage error for a number of realizations the cells cannot hold (five distances share a batch)."""


def ring_of(robot_path) -> object:
    """The proximity ring of the robot file at ``robot_path``, whose body must be the paper's (the
    methods' own: IS anchors, limits, collision distance, period); ``ValueError`` otherwise."""
    robot = robot_file.load(robot_path)
    if robot.proximity is None:
        raise ValueError(f"{robot_path} has no [proximity] table: the table with --robot is about the ring")
    env, paper = robot.env_config(), EnvConfig()
    same = np.allclose(env.anchor_array, paper.anchor_array) and all(
        getattr(env, k) == getattr(paper, k) for k in ("d_m", "v_max", "omega_max", "t_s")
    )
    if not same:
        raise ValueError(
            f"{robot_path}'s body is not the paper's robot (IS anchors, d_m, v_max, omega_max, t_s): the table "
            "runs the shipped policies, which were trained for that body"
        )
    return robot.proximity


def main(argv: list[str] | None = None):
    ap = _cli.parser("safety", __doc__)
    ap.add_argument("--methods", nargs="+", default=None, help="methods (default: the shipped policies and GEO-IS, "
                    "or with --robot GEO-IS-tracking)")  # fmt: skip
    ap.add_argument(
        "--miluv",
        action="store_true",
        help="the conditions under the ranging fitted to real ranges (miluv) with the three drive trains instead",
    )
    ap.add_argument("--robot", type=str, default=None, help="a robot file of the paper's body with a proximity ring")
    ap.add_argument("--seeds", type=_cli.seed, nargs="+", default=None, help="noise seeds (default: --seed)")
    ap.add_argument("--fault", choices=FAULTS, default="none", help="a fault of the ring (with --robot)")
    add_cell_arguments(ap, 1000)
    _cli.add_output(ap, "safety")
    args = ap.parse_args(argv)
    check_cell_arguments(ap, args)
    if args.robot is None and args.fault != "none":
        ap.error("--fault is a fault of the proximity ring: give --robot")
    if args.robot is not None and args.miluv:
        ap.error("--robot runs realistic and miluv ranging both; leave out --miluv")
    names = args.methods or [*SHIPPED, "GEO-IS-tracking" if args.robot else "GEO-IS"]
    try:
        ring = None if args.robot is None else ring_of(args.robot)
        methods = [evaluation.controller(m).name for m in names]
    except (ValueError, OSError) as e:
        ap.error(str(e))
    conditions = RING_CONDITIONS if ring is not None else MILUV_CONDITIONS if args.miluv else CONDITIONS
    with _cli.claimed(ap, args) as out:
        rows = run(methods, args.realizations, args.seed, conditions=conditions, ring=ring, seeds=args.seeds,
                   fault=args.fault)  # fmt: skip
        _cli.write_tables(out, "results", rows, COLUMNS, markdown(rows, methods))
        figure(rows, out / "shielding.png")
    return out


if __name__ == "__main__":
    main()
