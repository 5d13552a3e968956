"""Probe: the shipped safety layer with a wider (or narrower) margin, on the safety table's cells.

    PYTHONPATH=. python studies/safety_margins.py --methods AUL-IS-robust AUL-IS-drive \
        --margins 0 0.05 0.15 0.25 0.35 --seeds 0 1 > results/safety-margins/margins.jsonl

A measurement, not a tuning: each controller keeps its shipped realistic-ranging layer
(``jaxuwb.safety.barrier.tuned``) with only its margin replaced, and runs the 40 cells of
``python -m experiments.safety`` (Table-I at 70–200 cm, held-out at 85 and 150 cm) under realistic
ranging with the realistic drive train and with twice its lag, ``--realizations`` per cell, with
the table's noise keys for each ``--seeds`` entry. One JSON line per (seed, method, drive train,
margin): the cells with any step in collision (and which), the runs and steps in collision over
all cells, and the NLLS MLE (cm) over the Table-I cells at 70 and 85 cm, the table's accuracy
column. Nothing here is used by the library.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

from jaxuwb.assessment import evaluation
from jaxuwb.commands.safety import cell_metrics, cell_runs, summary
from jaxuwb.safety import barrier, shielding
from jaxuwb.safety.tuning import SAFETY_TUNING_ACTUATION

DRIVES = {"realistic": "realistic", "2x lag": SAFETY_TUNING_ACTUATION}


def measure(method: str, drive: str, margin: float, n: int, seed: int) -> dict:
    """One controller with its shipped layer at ``margin`` (m) over the 40 cells."""
    plain = evaluation.controller(method, "realistic", DRIVES[drive])
    ctrl = shielding.shielded(plain, dataclasses.replace(barrier.tuned(plain.name, "realistic"), margin=margin))
    rows, runs = [], 0
    for cell in cell_runs(ctrl, n, seed):
        rows.append(cell_metrics(*cell))
        runs += int(cell[2].any(-1).sum())  # realizations with any step in collision
    hits, _, mle = summary(rows)
    return dict(
        seed=seed,
        method=method,
        drive=drive,
        margin=margin,
        cells=hits,
        runs=runs,
        steps=sum(r["collision_steps"] for r in rows),
        mle_cm=round(mle, 2),
        where=[f"{r['scenario']} {r['distance_cm']:g}" for r in rows if r["collision_fraction"] > 0],
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", nargs="+", default=["AUL-IS-robust", "AUL-IS-drive"])
    ap.add_argument("--margins", nargs="+", type=float, default=[0.0, 0.05, 0.15, 0.25, 0.35])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    ap.add_argument("--realizations", type=int, default=1000)
    a = ap.parse_args()
    t0, total, done = time.perf_counter(), len(a.seeds) * len(a.methods) * len(DRIVES) * len(a.margins), 0
    for seed in a.seeds:
        for method in a.methods:
            for drive in DRIVES:
                for margin in a.margins:
                    print(json.dumps(measure(method, drive, margin, a.realizations, seed)), flush=True)
                    done += 1
                    el = time.perf_counter() - t0
                    eta = el / done * (total - done)
                    print(f"[{el:5.0f} s] {done}/{total}, ETA {eta:5.0f} s", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
