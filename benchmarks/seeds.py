"""Seeds per minute: several seeds side by side in one vmapped program vs one after another.

    python -m benchmarks.seeds [--seeds 5] [--steps 50000] [--preset default] [--order side-first|alone-first] [--rejax]

Both train the same preset, shortened to ``--steps`` env steps, for seeds 0 … S−1, in this one
process: ``jaxuwb.learning.seeds.train_seeds`` (every seed in one program, its seed axis sharded
over the local devices) and ``jaxuwb.learning.training.train`` (Brax's ``sac.train``) once per
seed. Wall-clock includes compilation; the loop of ``train`` compiles once and reuses its
programs for later seeds, as ``--seeds`` did before it ran side by side. Each seed's final
evaluation return is printed for both, so a reader sees that the two did the same work.
With ``--rejax`` (the ``[bench]`` extra) a third run trains the same seeds with rejax SAC the way
rejax runs seeds, ``jax.vmap`` over its whole jitted ``train``, at the race's settings for rejax
(``benchmarks.train_race.BEST``) on the same env and env steps, its final actors scored by the
race's scorer (the same 128-episode deterministic return). Run-to-run range: rerun it; this
CPU's speed drifts by up to 2× between days, so compare only numbers from one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import numpy as np

from benchmarks.train_race import BEST
from jaxuwb.learning.seeds import train_seeds
from jaxuwb.learning.training import TrainConfig, train


def rejax_side(cfg: TrainConfig, seeds: list[int]) -> tuple[float, list[float]]:
    """rejax's vmapped seeds: wall-clock (compile included) and each seed's final return."""
    from benchmarks.peers import rejax as peer
    from benchmarks.peers.scoring import FinishLine, Scorer

    settings = peer.SETTINGS[BEST["rejax"]]
    t = time.perf_counter()
    algo = peer.make(settings, cfg.env, cfg.num_timesteps, cfg.num_timesteps, lambda algo, ts, rng: ())
    keys = jax.numpy.stack([jax.random.PRNGKey(s) for s in seeds])
    ts, _ = jax.block_until_ready(jax.jit(jax.vmap(algo.train))(keys))
    seconds = time.perf_counter() - t
    scorer = Scorer(FinishLine("seeds", "aligned", cfg.num_timesteps), 0, settings["hidden"], env_config=cfg.env)
    actors = [jax.tree.map(lambda x, i=i: x[i], ts.actor_ts.params) for i in range(len(seeds))]
    return seconds, [scorer.score(peer.actor_params(a, len(settings["hidden"]))) for a in actors]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.seeds", description=__doc__)
    ap.add_argument("--seeds", type=int, default=5, help="how many seeds, 0 … S−1 (default: %(default)s)")
    ap.add_argument("--steps", type=int, default=50_000, help="env steps per seed (default: %(default)s)")
    ap.add_argument("--evals", type=int, default=5, help="evaluations per run (default: %(default)s)")
    ap.add_argument("--preset", choices=list(TrainConfig.PRESETS), default="default")
    ap.add_argument(
        "--order", choices=("side-first", "alone-first"), default="side-first", help="which trainer runs first"
    )
    ap.add_argument("--rejax", action="store_true", help="also rejax's vmapped seeds (the [bench] extra), run last")
    args = ap.parse_args(argv)
    if not 1 <= args.seeds <= 64 or args.steps < 1 or args.evals < 2:
        ap.error("--seeds must be in [1, 64], --steps >= 1 and --evals >= 2")
    cfg = TrainConfig.preset(args.preset, num_timesteps=args.steps, num_evals=args.evals)
    seeds = list(range(args.seeds))

    def side():
        t = time.perf_counter()
        res = train_seeds(cfg, seeds)
        return time.perf_counter() - t, [res[s].history[-1][2]["eval/episode_reward"] for s in seeds]

    def alone():
        t = time.perf_counter()
        finals = [train(dataclasses.replace(cfg, seed=s)).history[-1][2]["eval/episode_reward"] for s in seeds]
        return time.perf_counter() - t, finals

    runs = {}
    for name in ("side", "alone") if args.order == "side-first" else ("alone", "side"):
        print(f"training {args.seeds} seeds {'side by side' if name == 'side' else 'one after another'} …", flush=True)
        runs[name] = side() if name == "side" else alone()
    if args.rejax:
        print(f"training {args.seeds} seeds with rejax, vmapped …", flush=True)
        runs["rejax"] = rejax_side(cfg, seeds)
    print(f"\n{args.preset} preset, {args.steps:,} env steps per seed, {args.seeds} seeds, compile included\n")
    print("| trainer | wall-clock (s) | seeds per minute | final returns |")
    print("|---|---:|---:|---|")
    labels = {"alone": "one after another (`train`)", "side": "side by side (`train_seeds`)"}
    labels["rejax"] = f"rejax, `vmap` of its `train` ({BEST['rejax']})"
    for name in [n for n in ("alone", "side", "rejax") if n in runs]:
        sec, finals = runs[name]
        label = labels[name]
        print(f"| {label} | {sec:.1f} | {60 * args.seeds / sec:.2f} | {', '.join(f'{f:.1f}' for f in finals)} |")
    if "rejax" in runs:
        print(f"\nside by side: {runs['rejax'][0] / runs['side'][0]:.2f}× rejax's seeds per minute")
    ratio = runs["alone"][0] / runs["side"][0]
    print(f"\nside by side: {ratio:.2f}× the seeds per minute (mean final return {np.mean(runs['side'][1]):.1f} vs "
          f"{np.mean(runs['alone'][1]):.1f})")  # fmt: skip


if __name__ == "__main__":
    main()
