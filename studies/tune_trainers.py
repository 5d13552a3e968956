"""The sweep behind PPO's and APG's presets: a small grid of each trainer's sizes, scored by the
final training-env evaluation return only (never the evaluation scenarios), with wall-clock.

    python -m studies.tune_trainers --algo ppo|apg [--preset default|robust|drive]
                                        [--reward aligned|paper|filter|blend] [--seed S] [--out DIR] [--smoke]

Every grid point trains one run with ``jaxuwb.learning.algorithms.train`` (no run directory)
and prints a row; ``DIR/sweep.csv`` and ``DIR/sweep.md`` hold them, the best return marked.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from pathlib import Path

from jaxuwb import fileio, tables
from jaxuwb.commands import _cli
from jaxuwb.learning import algorithms
from jaxuwb.sim.config import REWARDS, EnvConfig

#: the grid per trainer: field → values (every combination runs)
GRIDS = {
    "ppo": dict(num_timesteps=(409_600, 2_048_000, 5_017_600), learning_rate=(3e-4, 1e-3)),
    "apg": dict(num_timesteps=(399_360, 1_996_800), learning_rate=(1e-3, 3e-3), horizon_length=(32, 64)),
}
#: ``--smoke``: one tiny point
SMOKE_GRIDS = {
    "ppo": dict(num_timesteps=(400,), num_envs=(4,), batch_size=(4,), num_minibatches=(2,), unroll_length=(10,)),
    "apg": dict(num_timesteps=(400,), num_envs=(4,), horizon_length=(8,)),
}


def sweep(algo: str, preset: str, reward: str | None, seed: int, grid: dict, env: EnvConfig | None = None) -> list:
    """One row per grid point: its values, the final training-env evaluation return and the seconds."""
    cls = algorithms.config_class(algo)
    base = cls.preset(preset, reward=reward, seed=seed, **({} if env is None else {"env": env}))
    rows = []
    names = list(grid)
    for values in itertools.product(*grid.values()):
        cfg = dataclasses.replace(base, **dict(zip(names, values)), num_evals=min(base.num_evals, 3))
        t0 = time.perf_counter()
        result = algorithms.train(cfg)
        row = dict(zip(names, values))
        row.update(
            env_steps=algorithms.total_steps(cfg),
            final_eval_return=round(result.history[-1][2]["eval/episode_reward"], 2),
            seconds=round(time.perf_counter() - t0, 1),
        )
        rows.append(row)
        print("  ".join(f"{k} {v}" for k, v in row.items()), flush=True)
    return rows


def main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("studies.tune_trainers", __doc__)
    ap.add_argument("--algo", choices=list(GRIDS), required=True)
    ap.add_argument("--preset", choices=["default", "robust", "drive"], default="default")
    ap.add_argument("--reward", choices=list(REWARDS), default=None)
    ap.add_argument("--seed", type=_cli.seed, default=0)
    ap.add_argument("--out", type=Path, default=None, help="default runs/tune-<algo>-<preset>")
    ap.add_argument("--overwrite", action="store_true")
    ap.add_argument("--smoke", action="store_true", help="one tiny grid point (CI)")
    args = ap.parse_args(argv)
    out = args.out or Path("runs") / f"tune-{args.algo}-{args.preset}"
    grid = (SMOKE_GRIDS if args.smoke else GRIDS)[args.algo]
    env = dataclasses.replace(EnvConfig(), episode_steps=50) if args.smoke else None
    with fileio.claim_dir(out, overwrite=args.overwrite):
        rows = sweep(args.algo, args.preset, args.reward, args.seed, grid, env)
        best = max(rows, key=lambda r: r["final_eval_return"])
        fields = list(rows[0])
        fileio.write_text(out / "sweep.csv", fileio.csv_text(rows, fields))
        md = [
            f"# {args.algo.upper()} sweep, {args.preset} preset, seed {args.seed}: "
            "final training-env evaluation return",
            "",
            *tables.markdown(
                fields, [[f"**{r[k]}**" if r is best else r[k] for k in fields] for r in rows], "r" * len(fields)
            ),
        ]
        fileio.write_text(out / "sweep.md", "\n".join(md) + "\n")
    print("\n".join(md), flush=True)
    return out


if __name__ == "__main__":
    main()
