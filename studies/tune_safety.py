"""Tune the safety layer by a rule that never sees the evaluation scenarios.

    python -m studies.tune_safety [--episodes 1024] [--kinds paper realistic miluv] [--out DIR]

For each ranging kind (the robot's ranging hardware: ``paper``, white ranges, ``realistic``, or
``miluv``, realistic ranges whose errors drift and burst; its margins go wider: ``GRIDS``),
every candidate of a grid (the estimate it reads, the drive train's reaction time, the margin, how
many σ the margin grows by, the barrier's rate) runs over 1024 training-distribution episodes
(half the default training TagBot, half the robust preset's) and 512 random fly-bys of the tag
past the robot under that ranging and the realistic drive train with twice its lag, driven
by AUL-IS-drive, AUL-IS-robust and GEO-IS (``SAFETY_TUNING_METHODS``); the rule
(``jaxuwb.safety.tuning.tune_safety``) takes the candidate with the fewest steps in collision,
then one that keeps 5 cm clear of the collision distance over every episode, then the lowest NLLS
MLE on the training episodes — for each controller on its own runs (its tuning,
``jaxuwb.safety.barrier.TUNED_FOR``) and over all of them (the tuning for any other controller,
``jaxuwb.safety.barrier.TUNED``), per kind. Writes ``tuning.csv`` (every trial) and ``tuning.md``.
"""

from __future__ import annotations

import itertools
import time

from jaxuwb import tables
from jaxuwb.commands import _cli
from jaxuwb.safety import tuning as safety_tuning
from jaxuwb.safety.barrier import ESTIMATES, KINDS, SafetyLayer
from jaxuwb.safety.tuning import SAFETY_TUNING_EPISODES

#: the candidates: every combination of these values
GRID = dict(
    estimate=list(ESTIMATES), reaction=[0.0, 0.2, 0.4], margin=[0.0, 0.05, 0.15], sigmas=[1.0, 2.0], rate=[1.0, 2.0]
)
#: per ranging kind where it differs: ranges whose errors drift (``miluv``) read 20–40 cm off for
#: seconds at a time, so the margins go wider
GRIDS = {"miluv": {**GRID, "margin": [0.15, 0.25, 0.35]}}
FIELDS = ("estimate", "reaction", "decel", "margin", "sigmas", "rate", "lookahead")
COLUMNS = ("ranging", *FIELDS, "collision_fraction", "flyby_collision_fraction", "closest_m", "mle_cm")


def candidates(kind: str = "realistic") -> list[SafetyLayer]:
    """The grid for ranging of ``kind`` as safety layers."""
    grid = GRIDS.get(kind, GRID)
    return [SafetyLayer(**dict(zip(grid, values))) for values in itertools.product(*grid.values())]


def rows(kind: str, trials: list[safety_tuning.SafetyTrial]) -> list[dict]:
    """One row per trial and tuning controller, for ranging of ``kind``."""
    out = []
    for t in trials:
        layer = {k: getattr(t.layer, k) if t.layer else "" for k in FIELDS}
        for i, m in enumerate(safety_tuning.SAFETY_TUNING_METHODS):
            out.append(
                dict(
                    method=m,
                    ranging=kind,
                    **layer,
                    collision_fraction=t.collision_fraction[i],
                    flyby_collision_fraction=t.flyby_collision_fraction[i],
                    closest_m=t.closest_m[i],
                    mle_cm=t.mle_cm[i],
                )
            )
    return out


def markdown(
    kind: str,
    best: SafetyLayer,
    own: dict[str, SafetyLayer],
    trials: list[safety_tuning.SafetyTrial],
    episodes: int,
    seconds: float,
) -> str:
    """The section of ``tuning.md`` for ranging of ``kind``: the choices, then every trial."""
    names = safety_tuning.SAFETY_TUNING_METHODS
    lines = [
        f"## {kind} ranging",
        "",
        f"{kind.capitalize()} ranging, the realistic drive train with twice its lag; {episodes} training episodes "
        f"and {episodes // 2} fly-bys per controller; {seconds:.0f} s. Chosen: `{best!r}`.",
        "",
        *[f"- {m}'s own: `{layer!r}`" for m, layer in own.items()],
        "",
    ]
    head = ["estimate", "reaction (s)", "margin (m)", "σ", "rate (1/s)"]
    head += [f"{m}: collision (training / fly-bys) · closest (m) · MLE (cm)" for m in names] + ["mean MLE (cm)"]
    table = []
    for t in trials:
        lay = t.layer
        left = (
            ["none", "", "", "", ""]
            if lay is None
            else [lay.estimate, *(f"{v:g}" for v in (lay.reaction, lay.margin, lay.sigmas, lay.rate))]
        )
        cells = [
            f"{c:.5f} / {f:.5f} · {d:.3f} · {e:.2f}"
            for c, f, d, e in zip(t.collision_fraction, t.flyby_collision_fraction, t.closest_m, t.mle_cm)
        ]
        mark = " **(chosen)**" if t.layer == best else ""
        mark += "".join(f" ({m}'s own)" for m, layer in own.items() if t.layer == layer)
        table.append([*left, *cells, f"{sum(t.mle_cm) / len(names):.2f}{mark}"])
    lines += tables.markdown(head, table, "lrrrr" + "l" * len(names) + "r")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> dict[str, SafetyLayer]:
    ap = _cli.parser("studies.tune_safety", __doc__)
    ap.add_argument(
        "--episodes",
        type=_cli.count(2, 4096),
        default=SAFETY_TUNING_EPISODES,
        help="tuning episodes per controller (default: %(default)s)",
    )
    ap.add_argument(
        "--kinds", nargs="+", choices=KINDS, default=list(KINDS), help="ranging kinds to tune for (default: all)"
    )
    _cli.add_output(ap, "safety-tuning")
    args = ap.parse_args(argv)
    kinds = list(dict.fromkeys(args.kinds))
    with _cli.claimed(ap, args) as out:
        chosen, table, sections = {}, [], []
        for kind in kinds:
            t0 = time.perf_counter()

            def progress(done: int, total: int, kind=kind, t0=t0) -> None:
                if done % 12 == 0 or done == total:
                    el = time.perf_counter() - t0
                    eta = el / done * (total - done)
                    print(f"[{el:5.0f} s] {kind}: {done}/{total} trials, ETA {eta:4.0f} s", flush=True)

            best, own, trials = safety_tuning.tune_safety(candidates(kind), args.episodes, kind=kind, progress=progress)
            chosen[kind] = best
            table += rows(kind, trials)
            sections.append(markdown(kind, best, own, trials, args.episodes, time.perf_counter() - t0))
            print(f"{kind}: chosen {best!r}", flush=True)
        title = "# The safety layer's tuning, by the rule (training-distribution episodes only)\n\n"
        _cli.write_tables(out, "tuning", table, ("method",) + COLUMNS, title + "\n".join(sections))
    return chosen


if __name__ == "__main__":
    main()
