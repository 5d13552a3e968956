"""Tune the collision monitor, and the barrier before it, by a rule that never sees the evaluation.

    python -m studies.tune_monitor --robot robots/anchorbot-tof.toml [--episodes 1024]
        [--kinds realistic miluv] [--methods AUL-IS-drive AUL-IS-robust GEO-IS] [--out DIR]

On the robot file's proximity ring (its body must be the paper's robot), for each ranging kind,
every candidate of a grid — the UWB barrier's margin (the kind's shipped barrier otherwise,
``jaxuwb.safety.barrier.TUNED``; with the monitor behind it the margin may come down), the monitor's
stop zone and its approach time — runs over training-distribution episodes and half as many random
fly-bys under that ranging and the realistic drive train at twice its lag, driven by AUL-IS-drive,
AUL-IS-robust and GEO-IS. The rule (``jaxuwb.safety.tuning.tune_monitor``) takes the
candidate with the fewest steps in collision, then false stops on at most 1 % of the steps, then
the lowest NLLS MLE. Writes ``tuning.csv`` (every trial) and ``tuning.md``.
"""

from __future__ import annotations

import dataclasses
import itertools
import time

from jaxuwb import tables
from jaxuwb.assessment import evaluation
from jaxuwb.commands import _cli
from jaxuwb.commands.safety import ring_of
from jaxuwb.safety import barrier
from jaxuwb.safety import tuning as safety_tuning
from jaxuwb.safety.monitor import CollisionMonitor
from jaxuwb.safety.tuning import SAFETY_TUNING_EPISODES, SAFETY_TUNING_METHODS

#: the grid: the barrier's margin (m) per kind, and the monitor's stop zone (m) and approach time (s)
MARGINS = {"paper": (0.0, 0.05, 0.15), "realistic": (0.0, 0.05, 0.15), "miluv": (0.05, 0.15, 0.25)}
STOPS = (0.03, 0.05, 0.10)
APPROACH_TIMES = (0.5, 1.0)
COLUMNS = ("method", "ranging", "margin", "stop", "approach_time", "collision_fraction",
           "flyby_collision_fraction", "false_stop_fraction", "stopped_fraction", "mle_cm")  # fmt: skip


def candidates(kind: str) -> list:
    """The grid for ranging of ``kind``: (barrier, monitor) pairs."""
    base = barrier.TUNED[kind]
    return [
        (dataclasses.replace(base, margin=m), CollisionMonitor(stop=s, approach_time=a))
        for m, s, a in itertools.product(MARGINS[kind], STOPS, APPROACH_TIMES)
    ]


def markdown(kind: str, best, own: dict, trials, episodes: int, seconds: float) -> str:
    names = list(own)
    lines = [
        f"## {kind} ranging",
        "",
        f"{episodes} training episodes and {episodes // 2} fly-bys per controller, the realistic drive train at "
        f"twice its lag; {seconds:.0f} s. Chosen: `{best[0]!r}` then `{best[1]!r}`.",
        "",
        *[
            f"- {m}'s own: margin {lay.margin:g} m, stop {mon.stop:g} m, approach {mon.approach_time:g} s"
            for m, (lay, mon) in own.items()
        ],
        "",
    ]
    head = ["margin (m)", "stop (m)", "approach (s)"]
    head += [f"{m}: collision (training / fly-bys) · false stops · stopped · MLE (cm)" for m in names] + [
        "mean MLE (cm)"
    ]
    table = []
    for t in trials:
        cells = [
            f"{c:.5f} / {f:.5f} · {fs:.4f} · {st:.4f} · {e:.2f}"
            for c, f, fs, st, e in zip(
                t.collision_fraction, t.flyby_collision_fraction, t.false_stop_fraction, t.stopped_fraction, t.mle_cm
            )
        ]
        mark = " **(chosen)**" if (t.layer, t.monitor) == best else ""
        mark += "".join(f" ({m}'s own)" for m, pair in own.items() if (t.layer, t.monitor) == pair)
        left = [f"{t.layer.margin:g}", f"{t.monitor.stop:g}", f"{t.monitor.approach_time:g}"]
        table.append([*left, *cells, f"{sum(t.mle_cm) / len(names):.2f}{mark}"])
    lines += tables.markdown(head, table, "rrr" + "l" * len(names) + "r")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None):
    ap = _cli.parser("studies.tune_monitor", __doc__)
    ap.add_argument("--robot", required=True, help="a robot file of the paper's body with a proximity ring")
    ap.add_argument(
        "--episodes",
        type=_cli.count(2, 4096),
        default=SAFETY_TUNING_EPISODES,
        help="tuning episodes (default: %(default)s)",
    )
    ap.add_argument("--kinds", nargs="+", choices=("realistic", "miluv"), default=["realistic", "miluv"])
    ap.add_argument("--methods", nargs="+", default=list(SAFETY_TUNING_METHODS), help="the tuning controllers")
    _cli.add_output(ap, "monitor-tuning")
    args = ap.parse_args(argv)
    try:
        ring = ring_of(args.robot)
        methods = tuple(evaluation.controller(m).name for m in dict.fromkeys(args.methods))
    except (ValueError, OSError) as e:
        ap.error(str(e))
    chosen, table, sections = {}, [], []
    with _cli.claimed(ap, args) as out:
        for kind in dict.fromkeys(args.kinds):
            t0 = time.perf_counter()

            def progress(done: int, total: int, kind=kind, t0=t0) -> None:
                el = time.perf_counter() - t0
                print(
                    f"[{el:5.0f} s] {kind}: {done}/{total} trials, ETA {el / done * (total - done):4.0f} s", flush=True
                )

            best, own, trials = safety_tuning.tune_monitor(
                ring, candidates(kind), args.episodes, methods=methods, kind=kind, progress=progress
            )
            chosen[kind] = best
            for t in trials:
                for i, m in enumerate(methods):
                    table.append(dict(method=m, ranging=kind, margin=t.layer.margin, stop=t.monitor.stop,
                                      approach_time=t.monitor.approach_time, collision_fraction=t.collision_fraction[i],
                                      flyby_collision_fraction=t.flyby_collision_fraction[i],
                                      false_stop_fraction=t.false_stop_fraction[i],
                                      stopped_fraction=t.stopped_fraction[i], mle_cm=t.mle_cm[i]))  # fmt: skip
            sections.append(markdown(kind, best, own, trials, args.episodes, time.perf_counter() - t0))
            print(f"{kind}: chosen {best[0]!r} then {best[1]!r}", flush=True)
        title = "# The collision monitor's tuning, by the rule (training-distribution episodes only)\n\n"
        _cli.write_tables(out, "tuning", table, COLUMNS, title + "\n".join(sections))
    return chosen


if __name__ == "__main__":
    main()
