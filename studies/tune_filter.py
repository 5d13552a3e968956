"""Tune the tracking filter: one tuning per ranging kind, by a rule that never sees the
evaluation scenarios.

    python -m studies.tune_filter [--noise paper realistic miluv] [--episodes 256] [--out DIR]

For each ranging model, every candidate of a grid (motion model, process noise, range σ,
gating and a one-sided gate for ranges that read long, body-shadow model, offset states and
their drift, the ranges' known bias, restart rule and its check of each reading's own fix) runs
over the tracks of 256 training-distribution episodes (half the default training TagBot, half
the robust preset's) driven by SUL-IS, GEO-IS and AUL-IS-robust; the candidate with the lowest
mean MLE over the three is the tuning (``jaxuwb.assessment.tuning.tune_filter``), which
``jaxuwb.estimation.tracking.runner.TUNED`` holds. Writes ``tuning.csv`` (every trial) and ``tuning.md``
(the best ten per model, the choice). The shipped tunings come from two runs: ``--noise paper
realistic --out results/filter-tuning`` and ``--noise miluv --out results/filter-tuning-miluv``.
"""

from __future__ import annotations

import itertools
import time
from pathlib import Path

from jaxuwb import fileio, tables
from jaxuwb.assessment import tuning
from jaxuwb.commands import _cli
from jaxuwb.estimation.tracking import GATE2_99, GATE2_999, GATE_95, GATE_99, Tracker
from jaxuwb.sensing.noise import MILUV

#: the candidates per ranging kind: every combination of these values
GRIDS = {
    "paper": dict(
        motion=["cv", "ca", "imm", "ct", "imm-ct"],
        process_sigma=[0.005, 0.01, 0.02, 0.03, 0.05],
        maneuver_sigma=[0.1, 0.3],
        imm_stay=[0.95, 0.99],
        turn_sigma=[0.01, 0.05],
        gate=[0.0, GATE_99],
    ),
    "realistic": dict(
        motion=["cv", "imm", "imm-ct"],
        process_sigma=[0.01, 0.03],
        maneuver_sigma=[0.3],
        imm_stay=[0.95, 0.99],
        range_sigma=[0.08, 0.12],
        gate=[GATE_99],
        shadow_bias=[0.0, 0.1],
        shadow_sigma=[0.0, 0.15],
        offset_sigma=[0.0, 0.03, 0.05],
        turn_sigma=[0.01],
        reset_after=[5],
        fix_gate=[0.0, GATE2_99, GATE2_999],
    ),
    # the realistic grid's winners' neighbourhood, with what the fitted errors add: offsets that
    # drift (Gauss–Markov, correlation time τ), the known mean excess of uncalibrated ranges, and
    # a one-sided gate for the bursts' positive excess
    "miluv": dict(
        motion=["imm"],
        process_sigma=[0.03],
        maneuver_sigma=[0.3],
        imm_stay=[0.99],
        range_sigma=[0.12, 0.15, 0.20],
        gate=[GATE_95, GATE_99],
        gate_long=[0.0, 1.0, 2.0],
        offset_sigma=[0.0, 0.03, 0.06, 0.09],
        offset_tau=[0.0, 1.0, 3.0],
        range_bias=[0.0, MILUV.bias],
        reset_after=[5],
    ),
}
#: grid axes that only the IMMs read, and those that only the turning models read
IMM_ONLY = ("maneuver_sigma", "imm_stay")
TURN_ONLY = ("turn_sigma",)
#: grid axes that only a filter with offset states reads
OFFSET_ONLY = ("offset_tau",)


def candidates(kind: str) -> list[Tracker]:
    """The grid of ``kind`` as Trackers (the IMM's own axes vary only for the IMM); the shadow
    model's bias and σ vary together."""
    grid = GRIDS[kind]
    out = []
    for values in itertools.product(*grid.values()):
        fields = dict(zip(grid, values))
        tracker = Tracker(**fields)
        if tracker.models == 1 and any(fields[k] != grid[k][0] for k in IMM_ONLY if k in grid):
            continue
        if not tracker.turn and any(fields[k] != grid[k][0] for k in TURN_ONLY if k in grid):
            continue
        if "shadow_bias" in fields and (fields["shadow_bias"] > 0) != (fields["shadow_sigma"] > 0):
            continue
        if not tracker.offsets and any(fields[k] != grid[k][0] for k in OFFSET_ONLY if k in grid):
            continue
        out.append(tracker)
    return out


def _row(kind: str, trial: tuning.FilterTrial) -> dict:
    t = trial.tracker
    return dict(
        noise=kind,
        motion=t.motion,
        process_sigma=t.process_sigma,
        maneuver_sigma=t.maneuver_sigma if t.models > 1 else "",
        imm_stay=t.imm_stay if t.models > 1 else "",
        turn_sigma=t.turn_sigma if t.turn else "",
        offset_sigma=t.offset_sigma,
        offset_tau=t.offset_tau if t.offsets else "",
        gate_long=t.gate_long,
        range_bias=t.range_bias,
        range_sigma=t.range_sigma,
        gate=t.gate,
        shadow_bias=t.shadow_bias,
        shadow_sigma=t.shadow_sigma,
        reset_after=t.reset_after,
        fix_gate=t.fix_gate,
        **{f"mle_{m}_cm": v for m, v in zip(tuning.FILTER_TUNING_METHODS, trial.mle_cm)},
        mean_mle_cm=trial.mean_mle_cm,
        nees=trial.nees,
    )


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("studies.tune_filter", __doc__)
    ap.add_argument("--noise", nargs="+", default=list(GRIDS), choices=list(GRIDS), help="ranging kinds")
    ap.add_argument(
        "--episodes",
        type=_cli.count(2, 4096),
        default=256,
        help="tuning episodes per controller (default: %(default)s)",
    )
    _cli.add_output(ap, "filter-tuning")
    args = ap.parse_args(argv)
    try:
        with fileio.claim_dir(args.out, overwrite=args.overwrite):
            rows, md, t0 = (
                [],
                ["# The tracking filter's tuning, by the rule (training-distribution tracks only)", ""],
                time.perf_counter(),
            )
            for kind in args.noise:
                tracks = tuning.filter_tracks(kind, args.episodes)
                cands = candidates(kind)
                best, trials = tuning.tune_filter(cands, tracks)
                rows += [_row(kind, t) for t in trials]
                print(f"[{time.perf_counter() - t0:5.0f} s] {kind}: {len(cands)} candidates; chosen {best!r}")
                head = ["motion", "σ_q", "σ_man", "stay", "σ_ω", "σ_r", "gate", "long gate", "fix gate"]
                head += ["shadow bias / σ", "offset σ", "offset τ", "range bias"]
                head += [*(f"{m} (cm)" for m in tuning.FILTER_TUNING_METHODS), "mean (cm)", "NEES"]
                table = []
                for t in sorted(trials, key=lambda t: t.mean_mle_cm)[:10]:
                    r = _row(kind, t)
                    cells = [r["motion"], f"{r['process_sigma']:g}", r["maneuver_sigma"], r["imm_stay"]]
                    cells += [r["turn_sigma"], f"{r['range_sigma']:g}", f"{r['gate']:g}", f"{r['gate_long']:g}"]
                    cells += [f"{r['fix_gate']:g}", f"{r['shadow_bias']:g} / {r['shadow_sigma']:g}"]
                    cells += [f"{r['offset_sigma']:g}", r["offset_tau"], f"{r['range_bias']:g}"]
                    cells += [*(f"{v:.2f}" for v in t.mle_cm), f"**{t.mean_mle_cm:.2f}**", f"{t.nees:.2f}"]
                    table.append(cells)
                md += [
                    f"## {kind} ranging: chosen `{best!r}`",
                    "",
                    *tables.markdown(head, table, "lrrrrrlrrrrrr" + "r" * (len(tuning.FILTER_TUNING_METHODS) + 2)),
                ]
                md.append("")
            md.append(f"{args.episodes} episodes per controller; {time.perf_counter() - t0:.0f} s.")
            fileio.write_text(args.out / "tuning.csv", fileio.csv_text(rows, list(rows[0]), ".4f"))
            fileio.write_text(args.out / "tuning.md", "\n".join(md) + "\n")
            print("\n".join(md))
    except fileio.RunDirError as e:
        ap.error(str(e))
    return args.out


if __name__ == "__main__":
    main()
