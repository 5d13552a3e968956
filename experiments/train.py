"""Train the active localization policy (AUL) with Brax SAC, PPO or APG — the project's main job.

    python -m experiments.train [--algo sac|ppo|apg] [--anchors IS|EQ|RT|SQ | --robot FILE.toml]
                                [--preset default|paper|robust|drive|massive] [--reward aligned|paper|filter|blend]
                                [--command-history K] [--actor-sees ranges|filter] [--phase-steps P]
                                [--exploration-correlation BETA]
                                [--steps N] [--horizon H]
                                [--seeds S [S ...]] [--out DIR] [--resume DIR]
                                [--coordinator HOST:PORT --num-processes N --process-id I]

Prints live progress (env steps, evaluation return, steps/s, ETA) and writes a run directory:
``config.json``, ``policy.npz`` (load with ``jaxuwb.control.policy.load``), ``metrics.jsonl`` and
``metrics.csv`` (one row per evaluation), ``training_curve.png`` and ``summary.md`` — the
policy's MLE on the 85 cm scenarios next to the static baseline.

``--algo`` picks the trainer (:mod:`jaxuwb.learning.algorithms`): SAC (the default), or Brax's
PPO or APG (analytic policy gradients through the smooth surrogate of the step), each with its
own presets (SAC: default, paper, robust, drive, massive; PPO and APG: default, robust, drive)
and the same run directory.

With several ``--seeds`` every SAC seed trains side by side in one vmapped program
(:func:`jaxuwb.learning.seeds.train_seeds`, the seed axis sharded over every device), PPO and
APG seeds one after another (Brax's loops hold their state), each into ``DIR/s<seed>/``, and
``DIR/seeds.csv`` / ``DIR/seeds.md`` give each seed's MLE on the six 85 cm scenarios with
mean ± std and min–max over seeds, plus the seed selected by :func:`select_seed` — the median
final training-env evaluation return, a rule that never looks at the evaluation scenarios.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import signal
import time
from pathlib import Path

import jax
import numpy as np

from experiments import _cli
from jaxuwb import configio, fileio, hosts
from jaxuwb.assessment import evaluation, plots
from jaxuwb.control import policy
from jaxuwb.estimation import belief
from jaxuwb.geometry import anchors as anchor_layouts
from jaxuwb.learning import algorithms, training
from jaxuwb.learning.seeds import held_seeds, train_seeds
from jaxuwb.learning.training import TrainConfig, train
from jaxuwb.sim import robot as robot_file
from jaxuwb.sim.config import ACTOR_SEES, REWARDS, EnvConfig
from jaxuwb.sim.scenarios import SCENARIOS


class Diverged(RuntimeError):
    """Training produced non-finite parameters; the run directory keeps the last finite state."""


#: the longest run the CLI takes, env steps (the aligned preset's converged run is 400 000)
MAX_STEPS = 10**9

#: ``--smoke``: the smallest run that exercises every stage.
SMOKE = dict(
    num_timesteps=600,
    num_envs=4,
    batch_size=16,
    min_replay_size=64,
    max_replay_size=2000,
    grad_updates_per_step=2,
    num_evals=2,
    num_eval_envs=4,
)
#: ``--smoke`` for each trainer
SMOKES = {
    "sac": SMOKE,
    "ppo": dict(
        num_timesteps=400, num_envs=4, batch_size=4, num_minibatches=2, unroll_length=10, num_evals=2, num_eval_envs=4
    ),
    "apg": dict(num_timesteps=400, num_envs=4, horizon_length=8, num_evals=2, num_eval_envs=4),
}


def fmt_time(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    return f"{seconds // 60}:{seconds % 60:02d}"


def summarize(
    checkpoint: Path, anchors: str, distance: float = 0.85, n_realizations: int = 200, noise="paper", robot=None
) -> list[dict]:
    """MLE (cm) of the trained policy and of the static twin (``SUL-<anchors>``, or ``SUL`` on
    ``robot``) on every scenario at ``distance``, both under ranging model ``noise`` (the
    paper's by default, whatever the policy trained on, so every run's summary is comparable;
    ``None`` with a robot: the robot's own)."""
    rows = []
    static_method = "SUL" if robot is not None else f"SUL-{anchors}"
    for name in SCENARIOS:
        ours = evaluation.evaluate(checkpoint, name, distance, n_realizations, noise=noise, robot=robot)
        static = evaluation.evaluate(static_method, name, distance, n_realizations, noise=noise, robot=robot)
        rows.append(
            {
                "scenario": name,
                "policy_mu_cm": ours.mu_cm,
                "policy_sigma_cm": ours.sigma_cm,
                "static_mu_cm": static.mu_cm,
                "static_sigma_cm": static.sigma_cm,
                "policy_collision_fraction": ours.collision_fraction,
            }
        )
    return rows


class RunWriter:
    """One seed's run directory, written as its training goes: the callbacks of
    :func:`jaxuwb.learning.training.train` (and, with the seed first, of
    :func:`jaxuwb.learning.seeds.train_seeds`, or of PPO's and APG's ``train``), then :meth:`finish`.

    At each evaluation the directory gets, each atomically and in this order: ``policy.npz``,
    ``metrics.jsonl``/``.csv``, ``status.json`` and ``sac_state.npz`` (the whole learner, see
    :class:`jaxuwb.learning.training.SACState`); on Ctrl-C or SIGTERM ``sac_state.npz`` is
    rewritten with the replay buffer too (when the trainer captured it; SAC only: PPO's and APG's
    runs keep no learner state). ``resume``: continue the
    run ``out`` holds from its ``sac_state.npz`` (:attr:`saved`). ``tag``: a prefix for the
    progress lines (the seed, when several train at once)."""

    def __init__(self, cfg, out: Path, label: str, robot=None, resume: bool = False, tag: str = ""):
        self.cfg, self.out, self.label, self.robot, self.tag = cfg, out, label, robot, tag
        self.name = (
            robot.name if robot is not None else (cfg.env.anchors if isinstance(cfg.env.anchors, str) else "custom")
        )
        self.state_path = out / "sac_state.npz"
        self.rows: list[dict] = []
        self.saved = None
        self.identity = training.identity(_config_record(cfg, label, robot))
        if resume:
            self.saved = training.load_state(self.state_path)
            self.rows = [r for r in read_rows(out / "metrics.jsonl") if r["step"] <= self.saved.step]
        else:
            fileio.write_text(out / "config.json", json.dumps(_config_record(cfg, label, robot), indent=2))
        self.total = algorithms.total_steps(cfg)
        # a resumed run's clock goes on from where it stopped
        self.offset = self.rows[-1]["seconds"] if self.rows else 0.0
        self.last = {"step": self.rows[-1]["step"] if self.rows else 0, "t": self.offset, "calls": 0}
        # the first training interval of a process also compiles the training programs: its rate would
        # inflate the ETA (a fresh run's first call is the evaluation at step 0, before any interval)
        self.first_timed_call = 1 if resume else 2
        self.spec = policy.PolicySpec.from_env(cfg.env, cfg.policy_hidden)
        self.t0 = time.perf_counter()
        self.latest: dict = {}  # the policy params and learner state of the latest evaluation
        if not resume:
            fileio.write_text(out / "status.json", json.dumps({"state": "starting", "step": 0}))

    def announce(self) -> None:
        """Print what this run is about to do."""
        cfg, saved = self.cfg, self.saved
        rounded = (
            f" (asked {cfg.num_timesteps:,}, rounded up to whole evaluation intervals)"
            if self.total != cfg.num_timesteps
            else ""
        )
        how = (
            f"{cfg.num_envs} envs, networks {cfg.policy_hidden}/{cfg.q_hidden}, {cfg.grad_updates_per_step} gradient "
            f"updates per {cfg.num_envs} env steps ({cfg.grad_updates_per_step / cfg.num_envs:g} per env step)"
            if isinstance(cfg, TrainConfig)
            else cfg.describe()
        )
        print(
            f"{'resuming' if saved else 'training'} AUL-{self.name} ({self.label}, seed {cfg.seed}): "
            f"{self.total:,} env steps{rounded}, {how} → {self.out}"
            + (
                f"; from step {saved.step:,} ({saved.epochs} of {max(cfg.num_evals - 1, 1)} epochs done, replay "
                f"buffer {'restored' if saved.buffer_rows else 'refilled'})"
                if saved
                else ""
            ),
            flush=True,
        )

    def progress(self, step: int, seconds: float, m: dict) -> None:
        """Record and print one evaluation, then write the run directory (the trainer's ``progress``)."""
        seconds += self.offset
        last = self.last
        rate = (step - last["step"]) / max(seconds - last["t"], 1e-9) if step > last["step"] else 0.0
        eta = (self.total - step) / rate if rate > 0 and last["calls"] >= self.first_timed_call else float("nan")
        last.update(step=step, t=seconds, calls=last["calls"] + 1)
        row = {
            "step": step,
            "seconds": round(seconds, 2),
            "eval_return": m.get("eval/episode_reward"),
            "eval_return_std": m.get("eval/episode_reward_std"),
            "eval_episode_length": m.get("eval/avg_episode_length"),
            "steps_per_s": rate,
        }
        self.rows.append(row)
        eta_s = fmt_time(max(eta, 0.0)) if np.isfinite(eta) else ("compiling" if step == 0 else "measuring")
        print(
            f"{self.tag}[{fmt_time(seconds)}] step {step:>9,}/{self.total:,}  eval return {row['eval_return']:7.1f} ± "
            f"{row['eval_return_std'] or 0:5.1f}  "
            f"{rate:8,.0f} steps/s  ETA {eta_s}",
            flush=True,
        )
        self.write_state(step, self.latest["params"], "running")

    def checkpoint(self, step: int, params) -> None:
        """The trainer's ``checkpoint``: keep the policy just evaluated."""
        self.latest.update(params=params)

    def on_state(self, state) -> None:
        """The trainer's ``on_state``: keep the learner just captured."""
        self.latest.update(sac=state)

    def write_state(self, step: int, params, state: str) -> Path:
        """The policy just evaluated, the metrics up to it, the run's state and the learner, each
        atomically: an interrupt at any point leaves a consistent run directory (a resume reads
        the learner and drops any metrics row past it)."""
        out, rows = self.out, self.rows
        extra = {
            "train_seconds": self.offset + time.perf_counter() - self.t0,
            "steps": step,
            "seed": self.cfg.seed,
            "preset": self.label,
            "state": state,
        }
        if self.robot is not None:
            extra["robot"] = self.robot.name
        if not policy.finite(params):
            fileio.write_text(out / "status.json", json.dumps({"state": "diverged", "step": step}))
            raise Diverged(
                f"training diverged at step {step:,}: the policy's parameters are NaN or inf. {out} keeps the last "
                "finite policy, metrics and learner state (status 'diverged'); lower the learning rate or start again"
            )
        ckpt = policy.save(out / "policy.npz", self.spec, params, extra=extra)
        fileio.write_text(out / "metrics.jsonl", "".join(json.dumps(r) + "\n" for r in rows))
        if rows:
            fileio.write_text(out / "metrics.csv", fileio.csv_text(rows, rows[0]))
        fileio.write_text(
            out / "status.json",
            json.dumps(
                {"state": state, "step": step, "seconds": round(self.offset + time.perf_counter() - self.t0, 2)}
            ),
        )
        if "sac" in self.latest:
            keep_buffer = state == "interrupted"  # the buffer is large: written when a run stops early only
            sac = self.latest["sac"] if keep_buffer else self.latest["sac"].without_buffer()
            training.save_state(self.state_path, dataclasses.replace(sac, identity=self.identity))
        return ckpt

    def interrupted(self) -> None:
        """Ctrl-C or SIGTERM: keep the last evaluation's policy, metrics and learner."""
        step = self.rows[-1]["step"] if self.rows else 0
        if "params" in self.latest:
            self.write_state(step, self.latest["params"], "interrupted")
        print(
            f"interrupted: {self.out} holds the policy, metrics and learner of the last evaluation "
            f"(step {step:,}); continue with python -m experiments.train --resume {self.out}",
            flush=True,
        )

    def finish(self, result, summary_realizations: int) -> dict:
        """The trained policy, its training curve and its 85 cm summary; returns the run's record
        (seed, return, MLE per scenario)."""
        cfg, out, rows, name, robot = self.cfg, self.out, self.rows, self.name, self.robot
        seconds = self.offset + result.seconds
        ckpt = self.write_state(rows[-1]["step"], result.params[1], "trained")
        fig = plots.training_curve(
            [r["step"] for r in rows],
            [r["eval_return"] for r in rows],
            [r["eval_return_std"] or 0 for r in rows],
            [r["seconds"] for r in rows],
            title=f"AUL-{name}, {self.label}, seed {cfg.seed}",
        )
        plots.save(fig, out / "training_curve.png")
        print(f"{self.tag}trained in {fmt_time(seconds)} (compile included); checkpoint {ckpt}", flush=True)

        anchors = cfg.env.anchors if cfg.env.anchors in anchor_layouts.LAYOUTS else "IS"
        noise_label = "the paper's ranging model" if robot is None else f"{robot.name}'s own ranging model"
        summary = summarize(
            ckpt, anchors, n_realizations=summary_realizations, noise="paper" if robot is None else None, robot=robot
        )
        lines = [
            f"# AUL-{name} ({self.label}, seed {cfg.seed}): MLE at 85 cm under {noise_label}, {summary_realizations} "
            "realizations",
            "",
            f"| scenario | AUL-{name} μ ± σ (cm) | SUL static twin μ ± σ (cm) | reduction |",
            "|---|---:|---:|---:|",
        ]
        for r in summary:
            red = 100 * (1 - r["policy_mu_cm"] / r["static_mu_cm"])
            lines.append(
                f"| {r['scenario']} | {r['policy_mu_cm']:.1f} ± {r['policy_sigma_cm']:.1f} | {r['static_mu_cm']:.1f} ± "
                f"{r['static_sigma_cm']:.1f} | {red:.0f} % |"
            )
        text = "\n".join(lines) + f"\n\ntraining time {fmt_time(seconds)} (compile included)\n"
        fileio.write_text(out / "summary.md", text)
        fileio.write_text(out / "summary.json", json.dumps(summary, indent=2))
        fileio.write_text(
            out / "status.json",
            json.dumps({"state": "complete", "step": rows[-1]["step"], "seconds": round(seconds, 2)}),
        )
        print("\n" + text, flush=True)
        record = {
            "seed": cfg.seed,
            "train_seconds": round(seconds, 1),
            "final_eval_return": rows[-1]["eval_return"],
            "curve": ([r["step"] for r in rows], [r["eval_return"] for r in rows]),
        }
        record.update({f"{r['scenario']}_cm": r["policy_mu_cm"] for r in summary})
        record["max_collision_fraction"] = max(r["policy_collision_fraction"] for r in summary)
        return record


def run(cfg, out: Path, label: str, summary_realizations: int, robot=None, resume: bool = False, tag: str = "") -> dict:
    """Train ``cfg`` (any trainer's config) into run directory ``out`` (see :class:`RunWriter`);
    returns the run's record (seed, return, MLE per scenario). ``resume``: continue the SAC run
    ``out`` holds."""
    w = RunWriter(cfg, out, label, robot, resume, tag=tag)
    w.announce()
    try:
        if isinstance(cfg, TrainConfig):
            result = train(cfg, w.progress, w.checkpoint, resume=w.saved, on_state=w.on_state)
        else:
            result = algorithms.train(cfg, w.progress, w.checkpoint)
    except KeyboardInterrupt:
        w.interrupted()
        raise
    return w.finish(result, summary_realizations)


def _config_record(cfg, label: str, robot) -> dict:
    record = {"preset": label, "train": configio.to_dict(cfg)}
    if robot is not None:
        record["robot"] = configio.to_dict(robot)
    return record


def read_rows(path: Path) -> list[dict]:
    """A run's ``metrics.jsonl``: one JSON object a line, each with a finite ``step`` and
    ``seconds``, steps increasing. ``ValueError`` naming the first bad line (a run's files are
    written atomically, so a bad line is damage, not an interrupted write); no file: no rows."""
    if not path.exists():
        return []
    rows = []
    for i, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            ok = isinstance(row, dict) and all(
                isinstance(row.get(k), (int, float)) and not isinstance(row.get(k), bool) and math.isfinite(row[k])
                for k in ("step", "seconds")
            )
        except (ValueError, RecursionError):
            ok = False
        if not ok or (rows and row["step"] <= rows[-1]["step"]):
            raise ValueError(f"{path} line {i} is not a metrics row (a JSON object with increasing step and seconds)")
        rows.append(row)
    return rows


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
        "| seed | final eval return | " + " | ".join(SCENARIOS) + " | max collision fraction | train time |",
        "|---:|---:|" + "---:|" * len(SCENARIOS) + "---:|---:|",
    ]
    for r in records:
        mark = " (selected)" if r["seed"] == chosen else ""
        md.append(
            f"| {r['seed']}{mark} | {r['final_eval_return']:.1f} | "
            + " | ".join(f"{r[c]:.2f}" for c in cols)
            + f" | {r['max_collision_fraction']:.4f} | {fmt_time(r['train_seconds'])} |"
        )
    vals = np.array([[r[c] for c in cols] for r in records])
    md.append(
        "| **mean ± std** | | "
        + " | ".join(f"**{m:.2f} ± {s:.2f}**" for m, s in zip(vals.mean(0), vals.std(0)))
        + " | | |"
    )
    md.append(
        "| min – max | | " + " | ".join(f"{lo:.2f} – {hi:.2f}" for lo, hi in zip(vals.min(0), vals.max(0))) + " | | |"
    )
    md.append(
        "| spread (max − min) | | "
        + " | ".join(f"{hi - lo:.2f}" for lo, hi in zip(vals.min(0), vals.max(0)))
        + " | | |"
    )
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


def main(argv: list[str] | None = None) -> Path:
    """The CLI (see the module docstring); a run that diverges ends with exit 1 and one line, not a traceback."""
    try:
        return _main(argv)
    except Diverged as e:
        raise SystemExit(f"python -m experiments.train: {e}") from None


def _main(argv: list[str] | None = None) -> Path:
    ap = _cli.parser("train", __doc__)
    ap.add_argument("--algo", choices=list(algorithms.ALGORITHMS), default="sac", help="trainer (default: %(default)s)")
    ap.add_argument("--anchors", default=None, help="anchor layout: IS, EQ, RT or SQ, any case (default: IS)")
    ap.add_argument(
        "--robot",
        type=Path,
        default=None,
        metavar="FILE.toml",
        help="robot description (anchors, footprint, d_m, limits, t_s, noise; see robots/) instead of --anchors",
    )
    ap.add_argument(
        "--preset",
        choices=sorted({p for cls, _ in algorithms.ALGORITHMS.values() for p in cls.PRESETS}),
        default=None,
        help="training preset (default: default; SAC has all, PPO and APG default, robust and drive)",
    )
    ap.add_argument(
        "--reward",
        choices=list(REWARDS),
        default=None,
        help="reward objective (default: the preset's — aligned for default and robust, paper for paper)",
    )
    ap.add_argument(
        "--command-history",
        type=int,
        default=None,
        metavar="K",
        help="the actor also sees its last K commands (default: the preset's — 3 for drive, 0 otherwise)",
    )
    ap.add_argument(
        "--actor-sees",
        choices=list(ACTOR_SEES),
        default=None,
        help="what the actor observes: its ranges (and commands), or also the onboard filter's belief — estimate, "
        "covariance, offset uncertainties (default: ranges)",
    )
    ap.add_argument(
        "--phase-steps",
        type=int,
        default=None,
        metavar="P",
        help="the actor also sees a phase clock, (sin, cos) of 2π·step/P (default: none)",
    )
    ap.add_argument(
        "--exploration-correlation",
        type=float,
        default=None,
        metavar="BETA",
        help="SAC only: the acting noise is AR(1) per env with this per-step correlation in [0, 1), persisting "
        "≈ 1/(1 − BETA) steps; trains in the side-by-side seeds loop, even for one seed (default: 0, white noise)",
    )
    ap.add_argument("--steps", type=int, default=None, help="env steps (default: the preset's)")
    ap.add_argument(
        "--horizon",
        type=int,
        default=None,
        metavar="H",
        help="APG only: steps the gradient runs back through the simulator per update (default: the preset's 32)",
    )
    ap.add_argument("--seed", type=_cli.seed, default=None, help="one seed (default: 0)")
    ap.add_argument(
        "--seeds",
        type=_cli.seed,
        nargs="+",
        default=None,
        help="several seeds: SAC's side by side in one vmapped program (sharded over every device), PPO's and APG's "
        "one after another",
    )
    ap.add_argument("--evals", type=int, default=None, help="evaluations during training (progress lines)")
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="run directory (default runs/<anchors or robot>-<preset>[-<reward>]-s<seed>, or …-seeds)",
    )
    ap.add_argument(
        "--resume",
        type=Path,
        default=None,
        metavar="DIR",
        help="continue the interrupted run in DIR with its own config (no other option but --summary-realizations)",
    )
    ap.add_argument(
        "--summary-realizations",
        type=int,
        default=200,
        help="realizations per 85 cm scenario in the summary (default: %(default)s)",
    )
    ap.add_argument("--overwrite", action="store_true", help="replace the results already in --out (default: refuse)")
    ap.add_argument(
        "--smoke",
        action="store_true",
        help="tiny envs/batches/episodes: checks the pipeline end to end in seconds (CI)",
    )
    _cli.add_hosts(ap)
    args = ap.parse_args(argv)
    _cli.join_hosts(ap, args)
    if hosts.count() > 1 and (args.resume is not None or args.seeds is None or args.algo != "sac"):
        ap.error(
            "several processes train SAC --seeds side by side (one seed, --resume, or PPO and APG run in one process)"
        )
    if not 1 <= args.summary_realizations <= evaluation.MAX_REALIZATIONS:
        ap.error(f"--summary-realizations must be in [1, {evaluation.MAX_REALIZATIONS:,}]")
    if args.steps is not None and not 1 <= args.steps <= MAX_STEPS:
        ap.error(f"--steps must be in [1, {MAX_STEPS:,}] env steps")
    if args.evals is not None and not 1 <= args.evals <= 10_000:
        ap.error("--evals must be in [1, 10000]")
    if args.command_history is not None and not 0 <= args.command_history <= 100:
        ap.error("--command-history must be in [0, 100] commands")
    if args.phase_steps is not None and not 1 <= args.phase_steps <= belief.MAX_PHASE_STEPS:
        ap.error(f"--phase-steps must be in [1, {belief.MAX_PHASE_STEPS}] steps")
    if args.resume is not None:
        if args.algo != "sac":
            ap.error("--resume continues a SAC run (drop --algo): Brax's PPO and APG trainers keep no resumable state")
        return _resume(ap, args)
    if args.seed is not None and args.seeds is not None:
        ap.error("give --seed or --seeds, not both")
    if args.robot is not None and args.anchors is not None:
        ap.error("give --anchors or --robot, not both (a robot file names its anchors)")
    seeds = args.seeds if args.seeds is not None else [0 if args.seed is None else args.seed]
    if len(set(seeds)) != len(seeds) or any(not 0 <= s < 2**32 for s in seeds):
        ap.error("seeds must be distinct integers in [0, 2**32)")
    preset = args.preset or "default"
    config_class = algorithms.config_class(args.algo)
    if preset not in config_class.PRESETS:
        ap.error(f"--algo {args.algo} has the presets {', '.join(config_class.PRESETS)}, not {preset!r}")
    robot = None
    try:
        if args.robot is not None:
            robot = robot_file.load(args.robot)
            base = robot.env_config()
        else:
            base = EnvConfig(anchors=anchor_layouts.canonical_name(args.anchors or "IS"))
    except (ValueError, OSError) as e:
        ap.error(str(e))
    name = fileio.safe_name(robot.name) if robot is not None else base.anchors
    if args.actor_sees == "filter":
        base = dataclasses.replace(base, onboard_filter=True, actor_sees="filter")
    if args.phase_steps is not None:
        base = dataclasses.replace(base, phase_steps=args.phase_steps)

    overrides: dict = dict(env=base)
    if args.smoke:
        overrides.update(SMOKES[args.algo], env=dataclasses.replace(base, episode_steps=50))
    if args.steps is not None:
        overrides["num_timesteps"] = args.steps
    if args.horizon is not None:
        if args.algo != "apg":
            ap.error("--horizon is APG's (the gradient's horizon through the simulator); give --algo apg")
        if not 1 <= args.horizon <= 10_000:
            ap.error("--horizon must be in [1, 10000] steps")
        overrides["horizon_length"] = args.horizon
    if args.evals is not None:
        overrides["num_evals"] = args.evals
    if args.exploration_correlation is not None:
        if args.algo != "sac":
            ap.error("--exploration-correlation is SAC's (Brax's PPO and APG draw their own noise)")
        if not 0 <= args.exploration_correlation < 1:
            ap.error("--exploration-correlation must be in [0, 1)")
        overrides["exploration_correlation"] = args.exploration_correlation
    try:
        configs = [
            config_class.preset(preset, reward=args.reward, command_history=args.command_history, seed=s, **overrides)
            for s in seeds
        ]
    except ValueError as e:
        ap.error(str(e))
    for cfg in configs[:1]:
        problem = run_length_problem(cfg)
        if problem:
            ap.error(problem)
    reward = args.reward or config_class.PRESET_REWARDS[preset]
    own_reward = reward == config_class.PRESET_REWARDS[preset]
    label = preset if own_reward else f"{preset} preset, {reward} reward"
    stem = f"{name}-{preset}" + ("" if own_reward else f"-{reward}")
    if args.algo != "sac":
        label, stem = f"{args.algo.upper()} {label}", f"{name}-{args.algo}-{stem[len(name) + 1 :]}"
    if args.command_history is not None:
        label += f", K = {args.command_history}"
        stem += f"-k{args.command_history}"
    if args.horizon is not None:
        label += f", horizon {args.horizon}"
        stem += f"-h{args.horizon}"
    if args.actor_sees == "filter":
        label += ", actor sees the filter"
        stem += "-sees-filter"
    if args.phase_steps is not None:
        label += f", phase clock {args.phase_steps} steps"
        stem += f"-p{args.phase_steps}"
    if args.exploration_correlation:
        label += f", exploration correlated at {args.exploration_correlation:g}"
        stem += f"-x{args.exploration_correlation:g}"
    out = args.out or Path("runs") / (f"{stem}-s{seeds[0]}" if len(seeds) == 1 else f"{stem}-seeds")
    with _sigterm_as_interrupt():
        try:
            with _claimed_by_main(out, args.overwrite):
                if len(seeds) == 1 and hosts.count() == 1 and not getattr(configs[0], "exploration_correlation", 0):
                    run(configs[0], out, label, args.summary_realizations, robot)
                else:
                    _run_seeds(configs, out, label, args, name, robot)
        except fileio.RunDirError as e:
            ap.error(str(e))
    return out


@contextlib.contextmanager
def _claimed_by_main(out: Path, overwrite: bool):
    """``out`` claimed (:func:`jaxuwb.fileio.claim_dir`) by process 0; the other processes of a
    multi-process run wait for the claim, then write their seeds' directories into it (a
    shared file system) or into a directory of that name of their own."""
    if hosts.is_main():
        with fileio.claim_dir(out, overwrite=overwrite):
            hosts.barrier("jaxuwb-train-claimed")
            yield out
    else:
        hosts.barrier("jaxuwb-train-claimed")
        out.mkdir(parents=True, exist_ok=True)
        yield out


def _resume(ap: argparse.ArgumentParser, args) -> Path:
    """``--resume DIR``: check that DIR holds an unfinished single-seed run, then continue it."""
    others = [
        f"--{k.replace('_', '-')}"
        for k in (
            "anchors",
            "robot",
            "preset",
            "reward",
            "command_history",
            "steps",
            "horizon",
            "actor_sees",
            "phase_steps",
            "exploration_correlation",
            "seed",
            "seeds",
            "evals",
            "out",
        )
        if getattr(args, k) is not None
    ]
    others += [f"--{k}" for k in ("overwrite", "smoke") if getattr(args, k)]
    if others:
        ap.error(f"--resume continues a run with its own config; drop {', '.join(others)}")
    out = args.resume
    if (out / "seeds.csv").exists() or (not (out / "config.json").exists() and any(out.glob("s*/config.json"))):
        ap.error(f"{out} is a multi-seed run; resume one seed's directory, e.g. {next(out.glob('s*'), out / 's0')}")
    try:
        record = json.loads((out / "config.json").read_text())
        status = json.loads((out / "status.json").read_text())
        cfg = configio.from_dict(record["train"], expect="TrainConfig")
        robot = configio.from_dict(record["robot"], expect="Robot") if isinstance(record.get("robot"), dict) else None
    except (OSError, ValueError, KeyError, TypeError) as e:
        ap.error(f"{out} is not a resumable run directory: {e}")
    state = status.get("state") if isinstance(status, dict) else None
    if state in ("trained", "complete"):
        ap.error(f"{out} already finished training (state {state!r}); nothing to resume")
    if state not in ("running", "interrupted") or not (out / "sac_state.npz").exists():
        ap.error(
            f"{out} has no learner state to resume from (state {state!r}): no evaluation had finished; start it again"
        )
    try:
        saved = training.load_state(out / "sac_state.npz")
        rows = read_rows(out / "metrics.jsonl")
    except ValueError as e:
        ap.error(str(e))
    want = training.identity(record)
    if saved.identity is not None and saved.identity != want:
        ap.error(
            f"{out}/sac_state.npz belongs to another run (seed {saved.identity.get('seed')}, config "
            f"{str(saved.identity.get('config_sha256'))[:12]}…) than its config.json (seed {want['seed']}, config "
            f"{want['config_sha256'][:12]}…): the state or the config was copied or edited; start a new run"
        )
    if saved.step != status.get("step") or not any(r["step"] == saved.step for r in rows):
        ap.error(
            f"{out}: the learner state is at step {saved.step:,} but status.json says {status.get('step')!r} "
            "and metrics.jsonl has no row for it: the state is from another run or another point of this one"
        )
    with _sigterm_as_interrupt():
        try:
            with fileio.claim_dir(out, resume=True):
                run(cfg, out, record.get("preset", "resumed"), args.summary_realizations, robot, resume=True)
        except fileio.RunDirError as e:
            ap.error(str(e))
        except ValueError as e:  # a corrupt or mismatched sac_state.npz
            ap.error(str(e))
    return out


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM ends a run as Ctrl-C does (a consistent directory, exit status 130)."""
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    except KeyboardInterrupt:
        raise SystemExit(130) from None
    finally:
        signal.signal(signal.SIGTERM, previous)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run_length_problem(cfg) -> str | None:
    """Why the trainer would not run ``cfg`` as asked (``None`` if it would): SAC's warm-up must
    fit in the run, and evaluations must not stretch any trainer's run (Brax rounds each
    evaluation interval up to whole batch steps or updates)."""
    if not isinstance(cfg, TrainConfig):
        actual = cfg.total_steps()
        if actual > 1.1 * cfg.num_timesteps:
            return (
                f"--evals {cfg.num_evals} is too many for --steps {cfg.num_timesteps:,}: every evaluation interval "
                f"needs at least one {algorithms.name_of(cfg).upper()} step of {cfg.step_size:,} env steps, so Brax "
                f"would run {actual:,} steps; use fewer --evals or more --steps"
            )
        return None
    prefill = training.prefill_steps(cfg)
    if cfg.num_timesteps <= prefill:
        return (
            f"--steps {cfg.num_timesteps:,} must exceed the replay warm-up of {prefill:,} env steps "
            f"(min_replay_size {cfg.min_replay_size:,} rounded up to {cfg.num_envs} envs)"
        )
    actual = training.total_steps(cfg)
    if actual > 1.1 * cfg.num_timesteps:
        most = max(1, (cfg.num_timesteps - prefill) // cfg.num_envs) + 1
        return (
            f"--evals {cfg.num_evals} is too many for --steps {cfg.num_timesteps:,}: every evaluation interval needs "
            f"at least one batch step of {cfg.num_envs} envs, so Brax would run {actual:,} steps; use --evals <= {most}"
        )
    return None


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


if __name__ == "__main__":
    main()
