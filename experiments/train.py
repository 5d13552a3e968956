"""Train the active localization policy (AUL) with Brax SAC — the project's main job.

    python -m experiments.train [--anchors IS|EQ] [--preset default|paper] [--steps N] [--seed S] [--out DIR]

Prints live progress (env steps, evaluation return, steps/s, ETA) and writes a run directory:
``config.json``, ``policy.npz`` (load with ``jaxuwb.policy.load``), ``metrics.jsonl`` and
``metrics.csv`` (one row per evaluation), ``training_curve.png`` and ``summary.md`` — the
policy's MLE on the 85 cm scenarios next to the static baseline.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from jaxuwb import evaluation, plots, policy
from jaxuwb.dynamics import EnvConfig
from jaxuwb.scenarios import SCENARIOS
from jaxuwb.training import TrainConfig, train


#: ``--smoke``: the smallest run that exercises every stage.
SMOKE = dict(num_timesteps=600, num_envs=4, batch_size=16, min_replay_size=64, max_replay_size=2000, grad_updates_per_step=2, num_evals=2, num_eval_envs=4)


def _jsonable(obj):
    if dataclasses.is_dataclass(obj):
        return {"type": type(obj).__name__, **{f.name: _jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}}
    if isinstance(obj, (tuple, list)):
        return [_jsonable(v) for v in obj]
    return obj


def fmt_time(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    return f"{seconds // 60}:{seconds % 60:02d}"


def summarize(checkpoint: Path, anchors: str, distance: float = 0.85, n_realizations: int = 200) -> list[dict]:
    """MLE (cm) of the trained policy and of the static twin on every scenario at ``distance``."""
    rows = []
    for name in SCENARIOS:
        ours = evaluation.evaluate(checkpoint, name, distance, n_realizations)
        static = evaluation.evaluate(f"SUL-{anchors}", name, distance, n_realizations)
        rows.append({"scenario": name, "policy_mu_cm": ours.mu_cm, "policy_sigma_cm": ours.sigma_cm, "static_mu_cm": static.mu_cm, "static_sigma_cm": static.sigma_cm, "policy_collision_fraction": ours.collision_fraction})
    return rows


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--anchors", choices=["IS", "EQ"], default="IS")
    ap.add_argument("--preset", choices=list(TrainConfig.PRESETS), default="default")
    ap.add_argument("--steps", type=int, default=None, help="env steps (default: the preset's)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--evals", type=int, default=None, help="evaluations during training (progress lines)")
    ap.add_argument("--out", type=Path, default=None, help="run directory (default runs/<anchors>-<preset>-s<seed>)")
    ap.add_argument("--summary-realizations", type=int, default=200)
    ap.add_argument("--smoke", action="store_true", help="tiny envs/batches/episodes: checks the pipeline end to end in seconds (CI)")
    args = ap.parse_args(argv)

    overrides = dict(env=EnvConfig(anchors=args.anchors), seed=args.seed)
    if args.smoke:
        overrides.update(SMOKE, env=EnvConfig(anchors=args.anchors, episode_steps=50))
    if args.steps is not None:
        overrides["num_timesteps"] = args.steps
    if args.evals is not None:
        overrides["num_evals"] = args.evals
    cfg = TrainConfig.preset(args.preset, **overrides)
    out = args.out or Path("runs") / f"{args.anchors}-{args.preset}-s{args.seed}"
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps({"preset": args.preset, "train": _jsonable(cfg)}, indent=2))
    print(f"training AUL-{args.anchors} ({args.preset} preset): {cfg.num_timesteps:,} env steps, {cfg.num_envs} envs, "
          f"networks {cfg.policy_hidden}/{cfg.q_hidden}, {cfg.grad_updates_per_step} updates per env step → {out}", flush=True)

    rows: list[dict] = []
    last = {"step": 0, "t": 0.0}

    def progress(step: int, seconds: float, m: dict) -> None:
        rate = (step - last["step"]) / max(seconds - last["t"], 1e-9) if step else 0.0
        eta = (cfg.num_timesteps - step) / rate if rate > 0 else float("nan")
        last.update(step=step, t=seconds)
        row = {"step": step, "seconds": round(seconds, 2), "eval_return": m.get("eval/episode_reward"), "eval_return_std": m.get("eval/episode_reward_std"), "eval_episode_length": m.get("eval/avg_episode_length"), "steps_per_s": rate}
        rows.append(row)
        eta_s = fmt_time(eta) if np.isfinite(eta) else "compiling"
        print(f"[{fmt_time(seconds)}] step {step:>9,}/{cfg.num_timesteps:,}  eval return {row['eval_return']:7.1f} ± {row['eval_return_std'] or 0:5.1f}  "
              f"{rate:8,.0f} steps/s  ETA {eta_s}", flush=True)

    result = train(cfg, progress)
    ckpt = policy.save(out / "policy.npz", policy.PolicySpec.from_env(cfg.env, cfg.policy_hidden), result.params[1], extra={"train_seconds": result.seconds, "steps": cfg.num_timesteps, "seed": cfg.seed, "preset": args.preset})
    with open(out / "metrics.jsonl", "w") as f:
        for r in rows:
            f.write(json.dumps(r) + "\n")
    with open(out / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    fig = plots.training_curve([r["step"] for r in rows], [r["eval_return"] for r in rows], [r["eval_return_std"] or 0 for r in rows], [r["seconds"] for r in rows], title=f"AUL-{args.anchors}, {args.preset} preset")
    fig.savefig(out / "training_curve.png", dpi=120)
    plots.plt.close(fig)
    print(f"trained in {fmt_time(result.seconds)} (compile included); checkpoint {ckpt}", flush=True)

    summary = summarize(ckpt, args.anchors, n_realizations=args.summary_realizations)
    lines = [f"# AUL-{args.anchors} ({args.preset}, seed {args.seed}): MLE at 85 cm, {args.summary_realizations} realizations", "",
             f"| scenario | AUL-{args.anchors} μ ± σ (cm) | SUL-{args.anchors} μ ± σ (cm) | reduction |", "|---|---:|---:|---:|"]
    for r in summary:
        red = 100 * (1 - r["policy_mu_cm"] / r["static_mu_cm"])
        lines.append(f"| {r['scenario']} | {r['policy_mu_cm']:.1f} ± {r['policy_sigma_cm']:.1f} | {r['static_mu_cm']:.1f} ± {r['static_sigma_cm']:.1f} | {red:.0f} % |")
    text = "\n".join(lines) + f"\n\ntraining time {fmt_time(result.seconds)} (compile included)\n"
    (out / "summary.md").write_text(text)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print("\n" + text, flush=True)
    return out


if __name__ == "__main__":
    main()
