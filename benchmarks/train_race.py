"""The training race: jaxuwb (Brax SAC on device) against Stable-Baselines3, SBX and rejax SAC.

    pip install -e ".[dev,bench]"   # the peers: stable-baselines3 + torch (CPU), sbx-rl, rejax + gymnax
    python -m benchmarks.train_race [--line early|converged] [--seeds 0,1,2,3,4] [--trainers jaxuwb,sb3,sbx,rejax]
    python -m benchmarks.train_race --sweep [--seeds 100]     # each peer's candidate settings

Every trainer trains on the same env (the default preset's ``EnvConfig``, with the line's reward)
with the asymmetric actor-critic (actor: the 30 ranges; critics: the privileged state), each run
in a fresh interpreter, so nothing compiled by an earlier run helps it; the clock starts before
anything is built and includes compilation. Two finish lines (:data:`benchmarks.peers.scoring.LINES`):

- ``early``: a deterministic evaluation return ≥ 270 on the paper reward (max ≈ 300), evaluated every
  1 000 env steps;
- ``converged``: MLE ≤ 9.5 cm on the 85 cm line (200 realizations, paper ranging) under the aligned
  reward, evaluated every 25 000 env steps.

jaxuwb's return is Brax's in-loop evaluation (its time is counted); the peers' is the race's scorer
on their actor as a jaxuwb checkpoint (its time is not counted), and every MLE is
:func:`jaxuwb.assessment.evaluation.evaluate` (not counted for anyone). Each peer runs the settings
its sweep chose (``BEST``: the fastest median to the early line on the sweep seeds, which are not
the race's); ``--settings sbx=2x256`` overrides. A run that has not crossed the line by
``--max-minutes`` is stopped, and its time is a lower bound (marked ``>``).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import json
import multiprocessing
import time
from pathlib import Path

import numpy as np

from benchmarks.peers import PEERS
from benchmarks.peers.scoring import LINES, FinishLine, Trace

TRAINERS = ("jaxuwb", *PEERS)
#: each peer's settings for the race: its sweep's winner (docs/benchmarks.md, "Training race")
BEST = {"sb3": "2x64", "sbx": "2x64-every8", "rejax": "2x64-1env"}
#: jaxuwb's run length per line (env steps): the default preset's 400 k for the converged line
JAXUWB_STEPS = {"early": 40_000, "converged": 400_000}


class _Crossed(Exception):
    """Raised from jaxuwb's evaluation callback to end a run at its finish line."""


def jaxuwb_run(settings: dict, line: FinishLine, seed: int, max_seconds: float) -> Trace:
    """The default preset (only its run length and evaluation interval set for the line)."""
    from benchmarks.peers.scoring import Clock, Scorer
    from jaxuwb.learning.presets import TrainConfig
    from jaxuwb.learning.training import train

    del settings
    steps = JAXUWB_STEPS[line.name]
    cfg = dataclasses.replace(
        TrainConfig.preset("default", reward=line.reward),
        num_timesteps=steps,
        num_evals=steps // line.eval_every + 1,
        seed=seed,
    )
    trace = Trace("jaxuwb", "default", seed, line.name)
    clock = Clock(trace, line, Scorer(line, seed, cfg.policy_hidden))
    latest: dict = {}

    def checkpoint(step, params):
        latest["params"] = params

    def progress(step, seconds, m):
        if step == 0:
            return
        if clock.evaluate(step, latest["params"], ret=m["eval/episode_reward"]) or clock.seconds() > max_seconds:
            raise _Crossed

    try:
        train(cfg, progress, checkpoint)
    except _Crossed:
        pass
    return clock.finish()


def _runner(trainer: str):
    if trainer == "jaxuwb":
        return jaxuwb_run
    from importlib import import_module

    return import_module(f"benchmarks.peers.{trainer}").run


def _settings(trainer: str, name: str) -> dict:
    if trainer == "jaxuwb":
        return {}
    from importlib import import_module

    table = import_module(f"benchmarks.peers.{trainer}").SETTINGS
    if name not in table:
        raise ValueError(f"unknown {trainer} settings {name!r}; valid: {', '.join(table)}")
    return table[name]


def _one(trainer: str, settings_name: str, line_name: str, seed: int, max_seconds: float) -> Trace:
    return _runner(trainer)(_settings(trainer, settings_name), LINES[line_name], seed, max_seconds)


def fresh_run(trainer: str, settings_name: str, line_name: str, seed: int, max_seconds: float) -> Trace:
    """One run in a new (spawned) Python process."""
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=ctx) as pool:
        return pool.submit(_one, trainer, settings_name, line_name, seed, max_seconds).result()


def seconds(trace: Trace) -> tuple[float, bool]:
    """(time to the line, whether it was reached); unreached: the run's whole time, a lower bound."""
    return (trace.hit[1], True) if trace.hit else (trace.total_seconds, False)


def _cell(trace: Trace) -> str:
    s, reached = seconds(trace)
    return f"{s:7.1f}" if reached else f"> {s:5.0f}"


def table(traces: list[Trace], seeds: list[int], trainers: list[str]) -> list[str]:
    """Seconds to the line, per seed and trainer, with each peer's median ratio to jaxuwb."""
    by = {(t.trainer.lower(), t.seed): t for t in traces}
    lines = [f"{'seed':>6}" + "".join(f"{t:>12}" for t in trainers)]
    for seed in seeds:
        lines.append(f"{seed:>6}" + "".join(f"{_cell(by[t, seed]):>12}" for t in trainers))
    med = {t: float(np.median([seconds(by[t, s])[0] for s in seeds])) for t in trainers}
    lines.append(f"{'median':>6}" + "".join(f"{med[t]:>12.1f}" for t in trainers))
    if "jaxuwb" in trainers:
        ratio = {t: [seconds(by[t, s])[0] / seconds(by["jaxuwb", s])[0] for s in seeds] for t in trainers}
        lines.append(f"{'×':>6}" + "".join(f"{med[t] / med['jaxuwb']:>11.1f}×" for t in trainers))
        lines.append(
            "per-seed ratios to jaxuwb (a peer that did not reach the line: a lower bound): "
            + "; ".join(f"{t} {', '.join(f'{r:.1f}' for r in ratio[t])}" for t in trainers if t != "jaxuwb")
        )
    return lines


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--line", choices=sorted(LINES), default="early", help="the finish line")
    ap.add_argument("--seeds", help="comma-separated seeds (default 0,1,2,3,4; --sweep: 100)")
    ap.add_argument("--trainers", default=",".join(TRAINERS), help=f"comma-separated, of {', '.join(TRAINERS)}")
    ap.add_argument("--settings", default="", help="peer=name,… overriding BEST (names: each peer's SETTINGS)")
    ap.add_argument("--max-minutes", type=float, default=20.0, help="cap on one run's wall-clock")
    ap.add_argument("--sweep", action="store_true", help="run every peer's every candidate setting, early line")
    ap.add_argument("--json", type=Path, help="write every run's trace here")
    args = ap.parse_args(argv)
    trainers = [t.strip().lower() for t in args.trainers.split(",") if t.strip()]
    for t in trainers:
        if t not in TRAINERS:
            raise SystemExit(f"unknown trainer {t!r}; valid: {', '.join(TRAINERS)}")
    chosen = dict(BEST)
    for item in filter(None, args.settings.split(",")):
        peer, _, name = item.partition("=")
        _settings(peer, name)  # a clear error for an unknown peer or name
        chosen[peer] = name
    line = LINES["early" if args.sweep else args.line]
    seeds = [int(s) for s in (args.seeds or ("100" if args.sweep else "0,1,2,3,4")).split(",")]
    print(f"finish line: {line.describe()}; seeds {seeds}; cap {args.max_minutes:g} min per run", flush=True)
    runs = []
    if args.sweep:
        from importlib import import_module

        for peer in [t for t in trainers if t != "jaxuwb"]:
            runs += [(peer, name) for name in import_module(f"benchmarks.peers.{peer}").SETTINGS]
    else:
        runs = [(t, chosen.get(t, "default")) for t in trainers]
    traces = []
    t_all = time.perf_counter()
    for seed in seeds:
        for trainer, name in runs:
            print(f"seed {seed}: {trainer} ({name})", flush=True)
            traces.append(fresh_run(trainer, name, line.name, seed, 60 * args.max_minutes))
            s, reached = seconds(traces[-1])
            print(f"  → {'reached' if reached else 'not reached'} in {s:.1f} s", flush=True)
    print(f"\nseconds to {line.describe()} (compile included; {time.perf_counter() - t_all:.0f} s in all)")
    if args.sweep:
        for trainer, name in runs:
            mine = [seconds(t)[0] for t in traces if t.trainer.lower() == trainer and t.settings == name]
            print(f"  {trainer:>6} {name:<14} median {np.median(mine):7.1f} s  ({', '.join(f'{x:.1f}' for x in mine)})")
    else:
        for row in table(traces, seeds, trainers):
            print(row)
    if args.json:
        args.json.write_text(json.dumps([dataclasses.asdict(t) for t in traces], indent=1))
    return {"traces": traces}


if __name__ == "__main__":
    main()
