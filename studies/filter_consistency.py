"""Is the tracking filter consistent? NEES and NIS over Monte-Carlo runs against their χ² bounds.

    python -m studies.filter_consistency [--noise paper realistic] [--runs 100] [--out DIR]

For each ranging model, each method (SUL-IS, GEO-IS, AUL-IS-robust) and each scenario at 85 cm
(the Table-I ones and the manoeuvring motions held out of every tuning),
``--runs`` realizations are filtered with the estimator's own tuning; at every step the position
NEES (n = 2) and the NIS per range used are averaged over the runs, and held to the two-sided
95 % bounds χ²_{N·n}(0.025)/N … χ²_{N·n}(0.975)/N (Bar-Shalom et al. §5.4). The first 5 s are
left out (the start from one NLLS fix). Also on the filter's tuning tracks (training-distribution
motions). Writes ``consistency.csv`` and ``consistency.md`` (the time-averaged NEES and NIS, and
the fraction of steps inside the bounds). With ``--sweep``, also ``sweep.csv`` / ``sweep.md``:
AUL-IS-robust's runs under the paper's ranging, filtered with each tuning of :data:`SWEEP`
(constant-velocity and IMM models from almost no process noise up), with the NEES and MLE per
cell — whether any one tuning puts every cell inside the bounds.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from jaxuwb import tables
from jaxuwb.assessment import consistency, evaluation, tuning
from jaxuwb.commands import _cli
from jaxuwb.estimation.tracking import Tracker, runner
from jaxuwb.sim.scenarios import HELDOUT_SCENARIOS, scenario

METHODS = ("SUL-IS", "GEO-IS", "AUL-IS-robust")
SCENARIOS = ("front", "line", "circle", "square")
#: the manoeuvring motions, held out of every tuning: turns, speed changes, a tag that comes close
MANOEUVRES = HELDOUT_SCENARIOS
#: steps left out at the start (the filter starts from one NLLS fix)
SKIP = 50
COLUMNS = ("noise", "method", "scenario", "runs", "nees", "nees_inside", "nees_low", "nees_high", "nis_per_range")
SWEEP_COLUMNS = ("tuning", "scenario", "runs", "nees", "nees_inside", "nees_low", "nees_high", "mle_cm")
#: ``--sweep``'s filter tunings (paper ranging, σ_r 5 cm): the shipped one, constant velocity from
#: almost no process noise (σ_q, m/s²/√s) to more than the moving tags need, and IMM pairs
#: (quiet σ_q, manoeuvre σ) with quieter quiet models than the shipped one
SWEEP: dict[str, Tracker | None] = {
    "shipped (IMM 0.02 / 0.1)": None,
    **{f"CV {q:g}": Tracker(motion="cv", process_sigma=q, range_sigma=0.05) for q in (1e-6, 0.003, 0.01, 0.02, 0.04)},
    **{
        f"IMM {q:g} / {m:g}": Tracker(motion="imm", process_sigma=q, maneuver_sigma=m, imm_stay=0.99, range_sigma=0.05)
        for q, m in ((1e-6, 0.1), (0.005, 0.05), (0.005, 0.1))
    },
}


def stats(r, ctrl, runs: int, tracker: Tracker | None = None) -> dict:
    """NEES (n = 2), NIS per range and MLE (cm) of a filter (default: the estimator's own tuning)
    over the rollout ``r`` (runs, T)."""
    sens = evaluation.sensing(ctrl.env)
    track = r.track(ctrl.env.t_s)
    run = runner.run(track, ctrl.env.anchor_array, runner.tuned(sens) if tracker is None else tracker, sens)
    err = np.asarray(run.mean[..., :2]) - np.asarray(r.tag)
    c = consistency.check(consistency.nees(err, np.asarray(run.cov[..., :2, :2])), 2, SKIP)
    used = np.asarray(run.used)[:, SKIP:]
    nis = float(np.asarray(run.nis)[:, SKIP:].sum() / max(used.sum(), 1))
    mle = 100 * float(np.linalg.norm(err, axis=-1).mean())
    return dict(
        runs=runs, nees=c.mean, nees_inside=c.inside, nees_low=c.low, nees_high=c.high, nis_per_range=nis, mle_cm=mle
    )


def sweep(runs: int, seed: int = 0) -> list[dict]:
    """AUL-IS-robust's runs (paper ranging: every scenario at 85 cm and the training motions),
    each filtered with every tuning of :data:`SWEEP` → rows (see :data:`SWEEP_COLUMNS`)."""
    ctrl = evaluation.controller("AUL-IS-robust", "paper")
    rolls = {s: evaluation.rollout(ctrl, scenario(s, 0.85), runs, seed) for s in SCENARIOS}
    ((rolls["training motions"], *_),) = tuning.filter_tracks("paper", runs, methods=("AUL-IS-robust",))
    rows = []
    for name, tracker in SWEEP.items():
        for s, r in rolls.items():
            st = stats(r, ctrl, runs, tracker)
            rows.append(dict(tuning=name, scenario=s, **{k: st[k] for k in SWEEP_COLUMNS[2:]}))
    return rows


def sweep_markdown(rows: list[dict]) -> str:
    lo, hi = rows[0]["nees_low"], rows[0]["nees_high"]
    cells = list(dict.fromkeys(r["scenario"] for r in rows))
    lines = [
        f"## AUL-IS-robust, paper ranging, 85 cm: position NEES (consistent: {lo:.2f}–{hi:.2f} for "
        f"{rows[0]['runs']} runs) · filtered MLE (cm), from 5 s on, for each filter tuning",
        "",
    ]
    table = []
    for name in dict.fromkeys(r["tuning"] for r in rows):
        mine = [r for r in rows if r["tuning"] == name]
        inside = sum(lo <= r["nees"] <= hi for r in mine)
        table.append([name, *(f"{r['nees']:.2f} · {r['mle_cm']:.2f}" for r in mine), f"{inside} of {len(mine)}"])
    lines += tables.markdown(["tuning", *cells, "cells inside"], table, align="l" * (len(cells) + 2))
    return "\n".join(lines) + "\n"


def run(noises: list[str], runs: int, seed: int = 0, log=print) -> list[dict]:
    rows, t0 = [], time.perf_counter()
    for noise in noises:
        for m in METHODS:
            ctrl = evaluation.controller(m, noise)
            for s in (*SCENARIOS, *MANOEUVRES):
                r = evaluation.rollout(ctrl, scenario(s, 0.85), runs, seed)
                rows.append(dict(noise=noise, method=m, scenario=s, **stats(r, ctrl, runs)))
        for (r, _, _, _), m in zip(tuning.filter_tracks(noise, runs), tuning.FILTER_TUNING_METHODS):
            rows.append(
                dict(
                    noise=noise,
                    method=m,
                    scenario="training motions",
                    **stats(r, evaluation.controller(m, noise), runs),
                )
            )
        log(f"[{time.perf_counter() - t0:5.0f} s] {noise} done")
    return rows


def markdown(rows: list[dict]) -> str:
    lo, hi = rows[0]["nees_low"], rows[0]["nees_high"]
    lines = [
        f"## Position NEES (n = 2; consistent: {lo:.2f}–{hi:.2f} for {rows[0]['runs']} runs) and NIS per range "
        "(consistent: 1), time-averaged from 5 s on; in parentheses the fraction of steps whose run-averaged NEES "
        "is inside the 95 % bounds",
        "",
    ]
    cell = {(r["noise"], r["method"], r["scenario"]): r for r in rows}
    held = [s for s in MANOEUVRES if any(r["scenario"] == s for r in rows)]
    for title, columns in (("", (*SCENARIOS, "training motions")), ("The manoeuvring motions", held)):
        if not columns:
            continue
        table = []
        for noise in dict.fromkeys(r["noise"] for r in rows):
            for m in METHODS:
                parts = []
                for s in columns:
                    c = cell[(noise, m, s)]
                    parts.append(f"{c['nees']:.2f} ({100 * c['nees_inside']:.0f} %) · NIS {c['nis_per_range']:.2f}")
                table.append([noise, m, *parts])
        lines += [f"### {title} (held out of every tuning), at 85 cm", ""] if title else []
        lines += [*tables.markdown(["noise", "method", *columns], table, align="l" * (len(columns) + 2)), ""]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("studies.filter_consistency", __doc__)
    _cli.add_noises(ap, ["paper", "realistic"], ["paper", "realistic", "miluv"], what="ranging models (miluv: fitted)")
    ap.add_argument(
        "--runs", type=_cli.count(2, 4096), default=100, help="Monte-Carlo runs per cell (default: %(default)s)"
    )
    ap.add_argument("--seed", type=_cli.seed, default=0, help="noise seed (default: %(default)s)")
    ap.add_argument("--sweep", action="store_true", help="also sweep.md: AUL-IS-robust under other filter tunings")
    _cli.add_output(ap, "filter-consistency")
    args = ap.parse_args(argv)
    with _cli.claimed(ap, args):
        t0 = time.perf_counter()
        rows = run(args.noise, args.runs, args.seed)
        _cli.write_tables(
            args.out, "consistency", rows, COLUMNS, markdown(rows) + f"\n{time.perf_counter() - t0:.0f} s.\n"
        )
        if args.sweep:
            t0 = time.perf_counter()
            rows = sweep(args.runs, args.seed)
            _cli.write_tables(
                args.out, "sweep", rows, SWEEP_COLUMNS, sweep_markdown(rows) + f"\n{time.perf_counter() - t0:.0f} s.\n"
            )
    return args.out


if __name__ == "__main__":
    main()
