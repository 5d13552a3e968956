"""Several seeds of one recipe: train them (side by side where the trainer allows it), gather
each seed's record, and write the report with the seed the shipping rule selects.

:func:`select_seed` is that rule: the seed of the median final training-env evaluation return,
which never looks at the evaluation scenarios. ``DIR/seeds.csv`` and ``DIR/seeds.md`` give each
seed's MLE on the six 85 cm scenarios with mean ± std and min–max over seeds.
"""

from __future__ import annotations

import time
from pathlib import Path

import jax
import numpy as np

from jaxuwb import fileio, hosts, tables
from jaxuwb.assessment import plots
from jaxuwb.commands.run_dir import (
    RunWriter,
    fmt_time,
    run,
)
from jaxuwb.learning import algorithms
from jaxuwb.learning.seeds import held_seeds, train_seeds
from jaxuwb.learning.training import TrainConfig
from jaxuwb.sim.scenarios import SCENARIOS


def select_seed(records: list[dict]) -> int:
    """The shipping rule: the seed whose final training-env evaluation return is the median
    (the lower median for an even count). It never looks at the evaluation scenarios."""
    ranked = sorted(records, key=lambda r: (r["final_eval_return"], r["seed"]))
    return ranked[(len(ranked) - 1) // 2]["seed"]


def seeds_report(records: list[dict], label: str, wall_seconds: float, side_by_side: bool = True) -> tuple[str, str]:
    """``seeds.csv`` and ``seeds.md`` texts for the per-seed records of :func:`run` (``side_by_side``:
    the seeds trained in one program, else one after another)."""
    cols = [f"{s}_cm" for s in SCENARIOS]
    chosen = select_seed(records)
    md = [
        f"# {label}: {_seeds(len(records))}, MLE (cm) at 85 cm",
        "",
    ]
    table = []
    for r in records:
        mark = " (selected)" if r["seed"] == chosen else ""
        table.append([f"{r['seed']}{mark}", f"{r['final_eval_return']:.1f}", *(f"{r[c]:.2f}" for c in cols)])
        table[-1] += [f"{r['max_collision_fraction']:.4f}", fmt_time(r["train_seconds"])]
    vals = np.array([[r[c] for c in cols] for r in records])
    table.append(["**mean ± std**", "", *(f"**{m:.2f} ± {s:.2f}**" for m, s in zip(vals.mean(0), vals.std(0))), "", ""])
    table.append(["min – max", "", *(f"{lo:.2f} – {hi:.2f}" for lo, hi in zip(vals.min(0), vals.max(0))), "", ""])
    table.append(["spread (max − min)", "", *(f"{hi - lo:.2f}" for lo, hi in zip(vals.min(0), vals.max(0))), "", ""])
    head = ["seed", "final eval return", *SCENARIOS, "max collision fraction", "train time"]
    md += tables.markdown(head, table, "r" * len(head))
    md += [
        "",
        f"Selected for shipping: seed {chosen} — the median final training-env evaluation return "
        "(a rule that never looks at the evaluation scenarios).",
        f"Wall-clock for {'all ' if len(records) > 1 else ''}{_seeds(len(records))}: {fmt_time(wall_seconds)} "
        "(training, compile and the 85 cm "
        + (
            f"summaries); training alone, all seeds side by side in one vmapped program: "
            f"{fmt_time(max(r['train_seconds'] for r in records))}."
            if side_by_side
            else f"summaries); training alone, one seed after another: "
            f"{fmt_time(sum(r['train_seconds'] for r in records))}."
        ),
    ]
    summary_rows = [
        dict(seed=name, **{c: float(v) for c, v in zip(cols, stat(vals, axis=0))})
        for name, stat in (("mean", np.mean), ("std", np.std), ("min", np.min), ("max", np.max))
    ]
    fields = ["seed", "final_eval_return", "train_seconds", *cols, "max_collision_fraction", "selected"]
    csv_rows = [r | {"selected": int(r["seed"] == chosen)} for r in records] + summary_rows
    return fileio.csv_text(csv_rows, fields, ".4f"), "\n".join(md) + "\n"


def _run_seeds(configs: list, out: Path, label: str, args, name: str, robot) -> None:
    """Every SAC seed of ``configs`` in one vmapped program (:func:`jaxuwb.learning.seeds.train_seeds`),
    PPO and APG seeds one after another, each into ``out/s<seed>/``; then ``seeds.csv``,
    ``seeds.md`` and the curves. With several processes (:mod:`jaxuwb.hosts`, SAC) each writes
    the seeds it trained, and process 0 gathers the records and writes the seed report."""
    t0 = time.perf_counter()
    seeds = [cfg.seed for cfg in configs]
    if not isinstance(configs[0], TrainConfig):
        print(
            f"{len(seeds)} seeds ({', '.join(map(str, seeds))}) train one after another: Brax's "
            f"{algorithms.name_of(configs[0]).upper()} loop holds its state in Python, so it does not vmap over seeds",
            flush=True,
        )
        records = []
        for cfg in configs:
            sub = out / f"s{cfg.seed}"
            sub.mkdir()
            records.append(run(cfg, sub, label, args.summary_realizations, robot, tag=f"s{cfg.seed} "))
        _seeds_files(records, out, label, name, time.perf_counter() - t0, side_by_side=False)
        return
    held = held_seeds(seeds)
    writers = {}
    for cfg in configs:
        if cfg.seed in held:
            sub = out / f"s{cfg.seed}"
            sub.mkdir()
            writers[cfg.seed] = RunWriter(cfg, sub, label, robot, tag=f"s{cfg.seed} ")
    if hosts.is_main():
        writers[seeds[0]].announce()
        where = f"over {hosts.count()} processes, " if hosts.count() > 1 else ""
        print(
            (
                f"all {len(seeds)} seeds ({', '.join(map(str, seeds))}) train side by side"
                if len(seeds) > 1
                else f"seed {seeds[0]} trains"
            )
            + " in one vmapped program "
            f"({where}{len(jax.devices())} device{'s' if len(jax.devices()) > 1 else ''})",
            flush=True,
        )
    try:
        results = train_seeds(
            configs[0],
            seeds,
            progress=lambda seed, *a: writers[seed].progress(*a),
            checkpoint=lambda seed, *a: writers[seed].checkpoint(*a),
            on_state=lambda seed, st: writers[seed].on_state(st),
        )
    except KeyboardInterrupt:
        for w in writers.values():
            w.interrupted()
        raise
    mine = {s: writers[s].finish(results[s], args.summary_realizations) for s in held}
    records = gather_records(mine, seeds)
    if not hosts.is_main():
        return
    _seeds_files(records, out, label, name, time.perf_counter() - t0)


def _seeds(n: int) -> str:
    return f"{n} seed{'s' if n != 1 else ''}"


def _seeds_files(records: list[dict], out: Path, label: str, name: str, wall: float, side_by_side: bool = True) -> None:
    """``seeds.csv``, ``seeds.md`` and ``training_curves.png`` of a multi-seed run's records."""
    csv_text, md = seeds_report(records, f"AUL-{name} ({label})", wall, side_by_side)
    fileio.write_text(out / "seeds.csv", csv_text)
    fileio.write_text(out / "seeds.md", md)
    steps = records[0]["curve"][0]
    fig = plots.seeds_training_curve(steps, {r["seed"]: r["curve"][1] for r in records}, title=f"AUL-{name}, {label}")
    plots.save(fig, out / "training_curves.png")
    print("\n" + md, flush=True)


#: the numbers of a seed's record (besides its seed and curve), as :func:`gather_records` sends them
RECORD_FIELDS = ("train_seconds", "final_eval_return", *(f"{s}_cm" for s in SCENARIOS), "max_collision_fraction")


def gather_records(mine: dict[int, dict], seeds: list[int]) -> list[dict]:
    """Every process's records (``mine``: seed → :meth:`RunWriter.finish`'s record, for the seeds
    this process trained) in the order of ``seeds``, in every process (one process: ``mine``).
    The training curves' steps are the same for every seed of a run."""
    if hosts.count() == 1:
        return [mine[s] for s in seeds]
    steps = next(iter(mine.values()))["curve"][0] if mine else []
    n = hosts.stack(np.array([len(steps)]))
    width = 1 + len(RECORD_FIELDS) + int(n.max())
    table = np.zeros((len(seeds), width))
    for i, s in enumerate(seeds):
        if s in mine:
            r = mine[s]
            table[i] = [1.0, *(r[f] for f in RECORD_FIELDS), *r["curve"][1]]
    every = hosts.stack(table)  # (processes, seeds, width)
    held_by = every[:, :, 0].argmax(0)
    if steps == [] and hosts.is_main():
        raise RuntimeError("process 0 trained no seed")
    out = []
    for i, s in enumerate(seeds):
        row = every[held_by[i], i]
        rec = {"seed": s, **{f: float(v) for f, v in zip(RECORD_FIELDS, row[1:])}}
        rec["curve"] = (steps, [float(v) for v in row[1 + len(RECORD_FIELDS) :]])
        out.append(rec)
    return out
